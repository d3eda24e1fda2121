"""The CLI under careless use: every mistake is one clear line on stderr and a non-zero exit,
and the checks that need no loading come before any loading."""

from __future__ import annotations

import os
import signal
import socket
import stat
import subprocess
from pathlib import Path

import pytest
from _kill_harness import TINY_TOML
from _proc import Lines, child_env, popen, stop

from hyperguider import browser
from hyperguider.cli import main


def _run_cli(argv, capsys) -> tuple[int, str, str]:
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def _one_error_line(err: str, *needles: str) -> None:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert "error" in lines[0] and all(n in lines[0] for n in needles), lines[0]


@pytest.mark.parametrize(
    ("argv", "needles"),
    [
        (["serve", "--port", "99999"], ("port", "99999")),
        (["serve", "--port", "-1"], ("port", "-1")),
        (["serve", "--port", "http"], ("port", "integer")),
        (["plan", "--voxel-size", "0"], ("voxel size", "0")),
        (["plan", "--voxel-size", "nan"], ("voxel size",)),
        (["plan", "--max-iterations", "0"], ("max iterations",)),
        (["render", "--out", "x.xyz"], ("x.xyz", ".png")),
        (["render", "--out", "shot.png", "--width", "5"], ("width",)),
        (["render", "--out", "shot.png", "--session", "missing.hgsession"], ("missing",)),
        (["render", "--out", "shot.png", "--view", "fisheye"], ("view", "fisheye")),
        (["render", "--out", "shot.png", "--camera", "1,2"], ("camera", "X,Y,Z")),
        (["render", "--out", "shot.png", "--camera", "1,2,3"], ("--camera", "--look-at")),
        (["render", "--out", "shot.png", "--cut-above", "high"], ("cut", "high")),
        (["plan", "--json", "run.txt"], ("run.txt", ".json")),
    ],
)
def test_bad_arguments_are_one_line_errors(argv, needles, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = _run_cli(argv, capsys)
    assert code == 2 and out == ""
    _one_error_line(err, *needles)


def test_render_into_a_folder_is_refused_before_rendering(tmp_path, capsys):
    code, _, err = _run_cli(["render", "--out", str(tmp_path)], capsys)
    assert code == 2
    _one_error_line(err, "is a folder")


def test_an_explicit_busy_port_is_an_error(capsys):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        code, out, err = _run_cli(["serve", "--port", str(port)], capsys)
    assert code == 2 and "http://" not in out
    _one_error_line(err, str(port), "in use")


def test_serve_session_in_a_missing_folder_is_an_error(tmp_path, capsys):
    code, _, err = _run_cli(["serve", "--session", str(tmp_path / "no" / "s.hgsession")], capsys)
    assert code == 2
    _one_error_line(err, "does not exist")


@pytest.mark.parametrize(("flag", "value"), [("--scene", "no-such-scene"), ("--robot", "nobot")])
def test_serve_with_an_unknown_scene_or_robot_fails_before_any_url(flag, value, capsys):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    code, out, err = _run_cli(["serve", flag, value, "--port", str(port)], capsys)
    assert code == 2 and "http" not in out and "viser" not in out
    _one_error_line(err, value)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("hello, not xml", "not XML"),
        ("<html><body/></html>", "<html>"),
        ("<robot><link name='a'/></robot>", "no name"),
    ],
)
def test_a_non_urdf_robot_file_gives_our_error_and_no_cpp_noise(text, needle, tmp_path, capfd):
    bad = tmp_path / "bad.urdf"
    bad.write_text(text)
    code = main(["plan", "--robot", str(bad), "--global-only"])
    out, err = capfd.readouterr()  # file-descriptor level: urdfdom writes there directly
    assert code == 2
    _one_error_line(err, "bad.urdf", needle)


# ------------------------------------------------------------------ finding a browser
def _exe(path: Path) -> Path:
    path.write_text("#!/bin/sh\n")
    path.chmod(path.stat().st_mode | stat.S_IXUSR)
    return path


def test_browser_search_order(tmp_path, monkeypatch):
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    monkeypatch.setenv("PATH", str(bin_dir))
    monkeypatch.setenv("PLAYWRIGHT_BROWSERS_PATH", str(tmp_path / "pw"))
    monkeypatch.delenv(browser.ENV_VAR, raising=False)
    with pytest.raises(browser.BrowserNotFound) as info:
        browser.find_chromium()
    message = str(info.value)
    for name in (browser.ENV_VAR, "playwright install", str(tmp_path / "pw"), *browser.ON_PATH):
        assert name in message
    chrome = _exe(bin_dir / "google-chrome")
    assert browser.find_chromium() == str(chrome)
    chromium = _exe(bin_dir / "chromium")
    assert browser.find_chromium() == str(chromium)  # chromium before google-chrome
    own = tmp_path / "pw" / "chromium-1200" / "chrome-linux64"
    own.mkdir(parents=True)
    own = _exe(own / "chrome")
    assert browser.find_chromium() == str(own)  # Playwright's own before PATH
    mine = _exe(tmp_path / "my-chrome")
    monkeypatch.setenv(browser.ENV_VAR, str(mine))
    assert browser.find_chromium() == str(mine)  # the variable first
    monkeypatch.setenv(browser.ENV_VAR, str(tmp_path / "nothing"))
    with pytest.raises(browser.BrowserNotFound, match=browser.ENV_VAR):
        browser.find_chromium()


def test_render_without_a_browser_says_so_before_any_work(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.setenv("PLAYWRIGHT_BROWSERS_PATH", str(tmp_path / "pw"))
    monkeypatch.delenv(browser.ENV_VAR, raising=False)
    code, _, err = _run_cli(["render", "--out", str(tmp_path / "s.png")], capsys)
    assert code == 2
    _one_error_line(err, "no Chromium")
    assert not (tmp_path / "s.png").exists()


# ------------------------------------------------------------------ serve, for real
def _serve_until_ready(argv: list[str], cwd: Path, env: dict) -> tuple[int, str]:
    """Start `hyperguider serve`, read until it said where it saves, then Ctrl-C it."""
    proc = popen(
        ["-m", "hyperguider.cli", "serve", *argv],
        cwd=cwd,
        env=child_env(env),
        stderr=subprocess.STDOUT,
    )
    out = Lines(proc.stdout)
    try:
        out.until(lambda line: "save" in line, 120)
    finally:
        # Generous: on CI's 2 loaded cores the first plan and the final save can take a minute
        # (one run in two was killed at 60 s); what is checked here is where serve saves.
        code = stop(proc, signal.SIGINT, 150)
        out.rest(30)
    return code, "\n".join(out.seen)


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_serve_autosaves_into_the_user_data_folder_or_the_named_session(tmp_path):
    env = dict(os.environ, XDG_DATA_HOME=str(tmp_path / "data"))
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = str(s.getsockname()[1])
    # A small scene (solo12, a few cells): what is checked is where serve saves.
    scene = tmp_path / "scenes" / "tiny.toml"
    scene.parent.mkdir()
    scene.write_text(TINY_TOML)
    code, out = _serve_until_ready(["--scene", str(scene), "--port", port], tmp_path, env)
    target = tmp_path / "data" / "hyperguider" / "autosave" / "tiny.hgsession"
    assert code == 0 and f"autosaving the session to {target}" in out, out
    assert f"http://127.0.0.1:{port}" in out
    assert target.is_file() and list(tmp_path.glob("*.hgsession")) == []  # not into the cwd
    code, out = _serve_until_ready(
        ["--scene", str(scene), "--port", port, "--session", "mine.hgsession"], tmp_path, env
    )
    assert code == 0 and "new session, will save to mine.hgsession" in out, out
    assert (tmp_path / "mine.hgsession").is_file()


def test_without_a_port_serve_moves_past_a_busy_one():
    from hyperguider.preflight import pick_port

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        busy = s.getsockname()[1]
        assert pick_port("127.0.0.1", busy) > busy
