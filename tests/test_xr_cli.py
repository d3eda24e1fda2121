"""`hyperguider serve` runs the XR bridge beside the desktop app and prints its URL on its own
line; off loopback both ports take the one token printed in the URLs; `hyperguider cert`
writes a self-signed pair."""

from __future__ import annotations

import asyncio
import json
import signal
import subprocess
import urllib.error
import urllib.request
from urllib.parse import parse_qs, urlsplit

import pytest
import websockets
from _kill_harness import TINY_TOML
from _proc import Lines, popen, stop
from _ws_client import SUBPROTOCOL, ViserWsClient
from websockets.sync.client import connect

from hyperguider.app import free_port
from hyperguider.cli import main


def test_serve_prints_the_xr_url_next_to_the_desktop_url(tmp_path):
    port = free_port()
    (tmp_path / "tiny.toml").write_text(TINY_TOML)
    proc = popen(
        [
            "-m",
            "hyperguider.cli",
            "serve",
            "--scene",
            str(tmp_path / "tiny.toml"),
            "--port",
            str(port),
            "--xr-port",
            str(port + 1),
            "--export-dir",
            str(tmp_path),
            "--token",
            "xr-cli-test-token",
            "--session",
            str(tmp_path / "s.hgsession"),
        ],
        stderr=subprocess.STDOUT,
    )
    try:
        out = Lines(proc.stdout)
        out.until(lambda x: x.startswith("XR: "), 120)
        lines = out.seen
        desktop = next(x for x in lines if x.startswith("HyperGuider: "))
        # loopback too: the gate wants the token, which both URLs carry
        assert desktop.endswith(f"http://127.0.0.1:{port}/?token=xr-cli-test-token")
        xr = next(x for x in lines if x.startswith("XR: "))
        assert xr == f"XR: http://127.0.0.1:{port + 1}/xr/?token=xr-cli-test-token"
        assert lines.index(xr) == lines.index(desktop) + 1
        with urllib.request.urlopen(xr[4:], timeout=10) as r:
            assert b"hgxr.js" in r.read()
    finally:
        stop(proc, signal.SIGINT)


def test_serve_refuses_half_a_tls_pair(capsys):
    assert main(["serve", "--tls-cert", "x.pem"]) == 2
    assert "--tls-cert and --tls-key go together" in capsys.readouterr().err


def test_cert_writes_a_pair(tmp_path, capsys):
    assert main(["cert", "--out-dir", str(tmp_path), "--host", "hg.local"]) == 0
    out = capsys.readouterr().out
    assert (tmp_path / "cert.pem").read_text().startswith("-----BEGIN CERTIFICATE-----")
    assert (tmp_path / "key.pem").exists() and "hg.local" in out and "--tls-cert" in out


def _status(url: str) -> int:
    try:
        with urllib.request.urlopen(url, timeout=30) as r:
            r.read()
            return r.status
    except urllib.error.HTTPError as exc:
        return exc.code


def _token_of(url: str) -> str:
    return parse_qs(urlsplit(url).query)["token"][0]


async def _desktop_websockets(port: int, token: str) -> tuple[list, list]:
    refused = []
    for query in ("", "?token=wrong-token-xyz"):
        with pytest.raises(websockets.exceptions.InvalidStatus) as e:
            await websockets.asyncio.client.connect(
                f"ws://127.0.0.1:{port}/{query}",
                subprotocols=[websockets.Subprotocol(SUBPROTOCOL)],
                open_timeout=20,
            )
        refused.append(e.value.response.status_code)
    client = await ViserWsClient.connect(f"http://127.0.0.1:{port}/?token={token}")
    try:  # the session's start and goal gizmos reach it (once the app has drawn them)
        await client.wait_for(lambda: len(client.gizmos) >= 2, 120)
        return refused, sorted(client.gizmos)
    finally:
        await client.close()


@pytest.mark.slow
def test_serve_off_loopback_gates_both_ports_with_the_printed_token(tmp_path):
    """`serve --host 0.0.0.0` end to end: the desktop URL and the XR URL carry the same
    token; without it (or with a wrong one) the desktop port refuses its page and websocket
    and the XR port its websocket; with it both serve the page and a websocket that gets the
    session."""
    (tmp_path / "tiny.toml").write_text(TINY_TOML)
    port, xr_port = free_port(), free_port()
    proc = popen(
        [
            "-m",
            "hyperguider.cli",
            "serve",
            "--host",
            "0.0.0.0",
            "--scene",
            str(tmp_path / "tiny.toml"),
            "--port",
            str(port),
            "--xr-port",
            str(xr_port),
            "--export-dir",
            str(tmp_path),
            "--session",
            str(tmp_path / "s.hgsession"),
        ],
        stderr=subprocess.STDOUT,
    )
    try:
        out = Lines(proc.stdout)
        xr_url = out.until(lambda x: x.startswith("XR: "), 180)[4:]
        desktop_url = next(x for x in out.seen if x.startswith("HyperGuider: ")).split()[-1]
        token = _token_of(desktop_url)
        assert len(token) >= 8 and _token_of(xr_url) == token  # one token for both ports
        assert urlsplit(desktop_url).port == port and urlsplit(xr_url).port == xr_port
        # The desktop port: the page and the websocket, each without and with the token.
        desktop = f"http://127.0.0.1:{port}/"
        assert _status(desktop) == 403 and _status(desktop + "?token=wrong-token-xyz") == 403
        assert _status(f"{desktop}?token={token}") == 200
        refused, gizmos = asyncio.run(_desktop_websockets(port, token))
        assert refused == [403, 403] and gizmos == ["/edit/goal", "/edit/start"]
        # The XR port: its page is the static client (no session in it); the websocket that
        # carries the session takes the same token.
        assert _status(f"http://127.0.0.1:{xr_port}{urlsplit(xr_url).path}?token={token}") == 200
        ws = f"ws://127.0.0.1:{xr_port}/xr/ws"
        for query in ("", "?token=wrong-token-xyz"):
            with pytest.raises(websockets.exceptions.InvalidStatus) as e:
                connect(ws + query, open_timeout=20).close()
            assert e.value.response.status_code == 403
        with connect(f"{ws}?token={token}", open_timeout=20) as c:
            assert json.loads(c.recv(timeout=60))["type"] == "hello"
    finally:
        assert stop(proc, signal.SIGINT, 60) == 0
