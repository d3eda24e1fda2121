"""`hyperguider serve` runs the XR bridge beside the desktop app and prints its URL on its own
line; `hyperguider cert` writes a self-signed pair."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
import urllib.request

from hyperguider.app import free_port
from hyperguider.cli import main


def test_serve_prints_the_xr_url_next_to_the_desktop_url(tmp_path):
    port = free_port()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "hyperguider.cli",
            "serve",
            "--scene",
            "stairs10",
            "--port",
            str(port),
            "--xr-port",
            str(port + 1),
            "--export-dir",
            str(tmp_path),
            "--token",
            "xr-cli-test-token",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        lines = []
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not any(x.startswith("XR: ") for x in lines):
            line = proc.stdout.readline()
            if not line:
                break
            lines.append(line.rstrip("\n"))
        desktop = next(x for x in lines if x.startswith("HyperGuider: "))
        # loopback too: the gate wants the token, which both URLs carry
        assert desktop.endswith(f"http://127.0.0.1:{port}/?token=xr-cli-test-token")
        xr = next(x for x in lines if x.startswith("XR: "))
        assert xr == f"XR: http://127.0.0.1:{port + 1}/xr/?token=xr-cli-test-token"
        assert lines.index(xr) == lines.index(desktop) + 1
        with urllib.request.urlopen(xr[4:], timeout=10) as r:
            assert b"hgxr.js" in r.read()
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()


def test_serve_refuses_half_a_tls_pair(capsys):
    assert main(["serve", "--tls-cert", "x.pem"]) == 2
    assert "--tls-cert and --tls-key go together" in capsys.readouterr().err


def test_cert_writes_a_pair(tmp_path, capsys):
    assert main(["cert", "--out-dir", str(tmp_path), "--host", "hg.local"]) == 0
    out = capsys.readouterr().out
    assert (tmp_path / "cert.pem").read_text().startswith("-----BEGIN CERTIFICATE-----")
    assert (tmp_path / "key.pem").exists() and "hg.local" in out and "--tls-cert" in out
