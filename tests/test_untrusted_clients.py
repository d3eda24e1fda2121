"""Clients are untrusted: a raw websocket client cannot choose what the GUI did not offer (an
out-of-options scene name, an out-of-range voxel size, a NaN vector, a rewrite of a dropdown's
options, a 5 MB value: refused with one short log line each, widgets and session unchanged),
and the gate in front of viser lets nobody in without the token, on loopback too (403 without
it, with a wrong one, from a foreign Origin or for a foreign Host; the page and a working
websocket with it), while viser's inner port closes every websocket that skipped the gate."""

from __future__ import annotations

import asyncio
import logging
import urllib.error
import urllib.request

import pytest
import websockets
from _app_scenes import tiny_scene
from _ws_client import SUBPROTOCOL, ViserWsClient

from hyperguider.app import GateError, OperatorApp
from hyperguider.app._gate import COOKIE, TokenGate
from hyperguider.session import Session

TOKEN = "s3cret-token-for-tests"


@pytest.fixture(scope="module")
def app(tmp_path_factory):
    app = OperatorApp(
        session=Session(tiny_scene()), port=0, export_dir=tmp_path_factory.mktemp("x"), token=TOKEN
    )
    try:
        assert app.wait_drawn(300)
        yield app
    finally:
        app.close()


async def _attack(app: OperatorApp) -> None:
    c = app.controls
    client = await ViserWsClient.connect(app.url)
    try:

        async def send(handle, updates) -> None:
            uuid = handle._impl.uuid
            await client.send({"type": "GuiUpdateMessage", "uuid": uuid, "updates": updates})

        await send(c.scene_pick, {"value": "/etc/hyperguider-evil.toml"})
        await send(c.scene_pick, {"options": ["/tmp/evil.toml"], "value": "/tmp/evil.toml"})
        await send(c.voxel, {"value": 5.0})
        await send(c.voxel, {"value": float("nan")})
        await send(c.box_size, {"value": [float("nan"), 0.3, 0.3]})
        await send(c.max_iter, {"value": 1e9})
        await send(c.toggles["voxels"], {"value": "yes"})
        await send(c.load_pick, {"value": "x" * 5_000_000})  # the 5 MB message
        await send(c.voxel, {"value": 0.1})  # a good one still goes through
        await client.wait_for(lambda: False, 1.0)
        await client.click("Load scene / robot / voxel size")
        await client.wait_for(lambda: False, 1.0)
    finally:
        await client.close()


def test_raw_client_cannot_pick_what_was_not_offered(app, caplog, capfd):
    oid = app.session.add_obstacle((0.9, 0.0, 0.5), (0.2, 0.2, 0.2))
    app.controls.show_selected(oid)
    assert app.wait_drawn(300)
    before = app.session
    state, size = before.state, app.controls.box_size.value
    with caplog.at_level(logging.INFO, logger="hyperguider.app._inputs"):
        asyncio.run(_attack(app))
    for _ in range(600):  # the Load click rebuilds the session in the background
        if app.session is not before and not app.notes()[1]:
            break
        app.redraws.wait_change(0.05)
    assert app.wait_drawn(300)
    c = app.controls
    assert c.inputs.refused == 8
    assert c.scene_pick.value == "tiny" and "/tmp/evil.toml" not in c.scene_pick.options
    assert c.box_size.value == size and c.max_iter.value == 10
    assert c.toggles["voxels"].value is False
    # Load used what the server holds: the same scene, the one good voxel size.
    assert app.session.scene.name == "tiny"
    assert app.session.world.voxel_size == 0.1
    assert before.state == state  # the NaN resize never reached the old session
    out, err = capfd.readouterr()
    assert len(out) + len(err) < 20_000  # nothing echoes the 5 MB value
    assert sum(len(r.getMessage()) for r in caplog.records) < 20_000
    lines = [r.getMessage() for r in caplog.records if r.name == "hyperguider.app._inputs"]
    assert 1 <= len(lines) <= 6, lines  # 5 per client per window, then silence
    assert all(len(line) < 400 and "\n" not in line for line in lines)
    assert any("dropdown 'scene'" in line for line in lines)


def _get(url: str, headers: dict | None = None, context=None) -> tuple[int, bytes, str]:
    req = urllib.request.Request(url, headers=headers or {})
    try:
        with urllib.request.urlopen(req, timeout=30, context=context) as r:
            return r.status, r.read(), r.headers.get("Set-Cookie", "")
    except urllib.error.HTTPError as exc:
        return exc.code, exc.read(), ""


async def _websockets(base: str, port: int) -> list:
    ws = base.replace("http://", "ws://")
    results = []
    for url, headers in (
        (ws + "/", {}),
        (ws + "/?token=wrong-token-xyz", {}),
        (ws + f"/?token={TOKEN}", {"Origin": "http://evil.example"}),
        # a hostile name re-bound to 127.0.0.1 (DNS rebinding): same-origin to the browser
        (ws + f"/?token={TOKEN}", {"Origin": f"http://evil.example:{port}"}),
    ):
        try:
            conn = await websockets.asyncio.client.connect(
                url,
                subprotocols=[websockets.Subprotocol(SUBPROTOCOL)],
                additional_headers=headers,
                open_timeout=20,
            )
            await conn.close()
            results.append("open")
        except websockets.exceptions.InvalidStatus as exc:
            results.append(exc.response.status_code)
    client = await ViserWsClient.connect(base + f"/?token={TOKEN}")  # replays the scene
    results.append(sorted(client.gizmos))
    await client.close()
    return results


def test_token_gate(app):
    """On loopback, as plain `hyperguider serve` runs: the token is required, the cookie
    carries it for the page's own websocket, and a foreign Origin or Host is refused."""
    gate = app.gate
    assert gate.host == "127.0.0.1" and app.url == f"http://127.0.0.1:{gate.port}/?token={TOKEN}"
    base = f"http://127.0.0.1:{gate.port}"
    assert app.wait_drawn(300)
    refused = gate.refused
    assert _get(base + "/")[0] == 403
    assert _get(base + "/?token=nope-nope-nope")[0] == 403
    status, body, cookie = _get(base + f"/?token={TOKEN}")
    assert status == 200 and b"<html" in body.lower()
    assert cookie.startswith(f"{COOKIE}_{gate.port}={TOKEN}") and "HttpOnly" in cookie
    assert "SameSite=Strict" in cookie
    assert _get(base + "/", {"Cookie": f"{gate.cookie}={TOKEN}"})[0] == 200
    assert _get(base + "/", {"Cookie": f"{COOKIE}_1={TOKEN}"})[0] == 403  # another port's
    # Page requests: another site's Origin, or a Host that is not the loopback, get nothing.
    assert _get(base + f"/?token={TOKEN}", {"Origin": "http://evil.example"})[0] == 403
    assert _get(base + f"/?token={TOKEN}", {"Host": f"evil.example:{gate.port}"})[0] == 403
    assert _get(base + f"/?token={TOKEN}", {"Origin": f"http://localhost:{gate.port}"})[0] == 200
    results = asyncio.run(_websockets(base, gate.port))
    assert results[:4] == [403, 403, 403, 403]
    assert results[4] == ["/edit/goal", "/edit/start"]
    assert gate.refused - refused == 9
    with pytest.raises(GateError, match="at least 8"):
        TokenGate("127.0.0.1", 0, 1, "short", secret="x")
    with pytest.raises(GateError, match="required off loopback"):
        TokenGate("0.0.0.0", 0, 1, None, secret="x")


async def _direct(port: int) -> tuple[int, int | None]:
    """A client that found viser's inner port: (messages it got, close code)."""
    conn = await websockets.asyncio.client.connect(
        f"ws://127.0.0.1:{port}/",
        subprotocols=[websockets.Subprotocol(SUBPROTOCOL)],
        additional_headers={"X-HyperGuider-Gate": "a-guess"},
        open_timeout=20,
    )
    got = 0
    try:
        async for _ in conn:
            got += 1
    except websockets.exceptions.ConnectionClosed:
        pass
    return got, conn.close_code


def test_inner_port_refuses_who_skipped_the_gate(app):
    """viser's own port is on 127.0.0.1 where every local process reaches it: a websocket
    without the gate's per-start secret is closed (1008) before a single message, and the
    app keeps serving through the gate."""
    assert app.server.get_port() != app.gate.port
    assert asyncio.run(_direct(app.server.get_port())) == (0, 1008)
    assert app.server.get_clients() == {}  # never counted as a viser client

    async def through_gate() -> list:
        client = await ViserWsClient.connect(app.url)
        try:
            return sorted(client.gizmos)
        finally:
            await client.close()

    assert asyncio.run(through_gate()) == ["/edit/goal", "/edit/start"]


def test_no_token_is_loopback_only_and_still_checks_origin(tmp_path):
    with OperatorApp(
        session=Session(tiny_scene()), port=0, export_dir=tmp_path, no_token=True
    ) as app:
        base = f"http://127.0.0.1:{app.gate.port}"
        assert app.url == base + "/"
        assert _get(base + "/")[0] == 200
        assert _get(base + "/", {"Origin": "http://evil.example"})[0] == 403

        async def ws(origin: str) -> object:
            try:
                conn = await websockets.asyncio.client.connect(
                    base.replace("http", "ws") + "/",
                    subprotocols=[websockets.Subprotocol(SUBPROTOCOL)],
                    additional_headers={"Origin": origin},
                    open_timeout=20,
                )
            except websockets.exceptions.InvalidStatus as exc:
                return exc.response.status_code
            await conn.close()
            return "open"

        assert asyncio.run(ws("http://evil.example")) == 403
        assert asyncio.run(ws(base)) == "open"


def test_token_gate_over_tls(tmp_path):
    """With a certificate the gate serves HTTPS and WSS: the token is still required, its
    cookie is Secure (never sent over plain HTTP), and a plain-HTTP request gets nowhere."""
    import ssl

    from hyperguider.xr.cert import make_self_signed, server_tls

    cert, key, _ = make_self_signed(tmp_path)
    app = OperatorApp(
        session=Session(tiny_scene()),
        port=0,
        export_dir=tmp_path,
        token=TOKEN,
        tls=server_tls(cert, key),
    )
    trust = ssl.create_default_context(cafile=str(cert))
    base = f"https://127.0.0.1:{app.gate.port}"
    try:
        assert app.url == base + f"/?token={TOKEN}"
        assert _get(base + "/", context=trust)[0] == 403
        status, body, cookie = _get(base + f"/?token={TOKEN}", context=trust)
        assert status == 200 and b"<html" in body.lower()
        assert "HttpOnly" in cookie and "Secure" in cookie
        with pytest.raises((urllib.error.URLError, ConnectionError)):
            _get(f"http://127.0.0.1:{app.gate.port}/?token={TOKEN}")

        async def wss() -> list:
            client = await ViserWsClient.connect(base + f"/?token={TOKEN}", ssl=trust)
            try:
                return sorted(client.gizmos)
            finally:
                await client.close()

        assert app.wait_drawn(300)
        assert asyncio.run(wss()) == ["/edit/goal", "/edit/start"]
    finally:
        app.close()
    with pytest.raises(Exception, match="cannot load TLS"):
        server_tls(key, key)
