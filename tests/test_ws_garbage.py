"""A raw websocket client sending garbage is dropped with one log line, and the server keeps
serving the other clients."""

from __future__ import annotations

import asyncio
import logging

import websockets
from _app_scenes import tiny_scene
from _ws_client import SUBPROTOCOL, ViserWsClient, yaw_quaternion

from hyperguider.app import OperatorApp, free_port
from hyperguider.session import Session


async def _garbage_then_edit(app: OperatorApp) -> bool:
    url = app.url.replace("http://", "ws://")
    good = await ViserWsClient.connect(app.url)
    try:
        for payload in (b"\x00\xffnot msgpack at all", "a text frame", b"\x81\xa4type\xa3Nope"):
            raw = await websockets.asyncio.client.connect(
                url, subprotocols=[websockets.Subprotocol(SUBPROTOCOL)], open_timeout=20
            )
            await raw.send(payload)
            try:
                await asyncio.wait_for(raw.wait_closed(), 20)  # the server drops it ...
            finally:
                await raw.close()
        # ... and the well-behaved client is still served: its drag becomes an edit.
        v0 = app.session.state.version
        await good.drag_to("/edit/goal", (1.3, 0.25, 0.28), yaw_quaternion(0.0))
        for _ in range(400):
            if app.session.state.version > v0:
                return good.closed_reason is None
            await asyncio.sleep(0.05)
        return False
    finally:
        await good.close()


def test_garbage_client_is_dropped_with_one_line_and_others_keep_working(tmp_path, caplog):
    app = OperatorApp(session=Session(tiny_scene()), port=free_port(), export_dir=tmp_path)
    try:
        assert app.wait_drawn(300)
        with caplog.at_level(logging.WARNING, logger="websockets.server"):
            assert asyncio.run(_garbage_then_edit(app))
        assert app.wait_drawn(300)
        assert abs(app.session.state.goal.position[1] - 0.25) < 1e-9
    finally:
        app.close()
    records = [r for r in caplog.records if r.name == "websockets.server"]
    dropped = [r for r in records if "dropped websocket client 127.0.0.1:" in r.getMessage()]
    assert len(dropped) == 3, [r.getMessage() for r in records]
    assert all(r.exc_info is None and "\n" not in r.getMessage() for r in dropped)
    assert not [r for r in records if r.getMessage() == "connection handler failed"]
