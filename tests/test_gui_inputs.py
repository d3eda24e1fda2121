"""A raw websocket client cannot choose what the GUI did not offer: an out-of-options scene
name, an out-of-range voxel size, a NaN vector, a rewrite of a dropdown's options and a 5 MB
value are all refused (one short log line each), the widgets keep their values, and the
session does not change."""

from __future__ import annotations

import asyncio
import logging

from _app_scenes import tiny_scene
from _ws_client import ViserWsClient

from hyperguider.app import OperatorApp, free_port
from hyperguider.session import Session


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


def test_raw_client_cannot_pick_what_was_not_offered(tmp_path, caplog, capfd):
    app = OperatorApp(session=Session(tiny_scene()), port=free_port(), export_dir=tmp_path)
    try:
        assert app.wait_drawn(300)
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
    finally:
        app.close()
    out, err = capfd.readouterr()
    assert len(out) + len(err) < 20_000  # nothing echoes the 5 MB value
    assert sum(len(r.getMessage()) for r in caplog.records) < 20_000
    lines = [r.getMessage() for r in caplog.records if r.name == "hyperguider.app._inputs"]
    assert 1 <= len(lines) <= 6, lines  # 5 per client per window, then silence
    assert all(len(line) < 400 and "\n" not in line for line in lines)
    assert any("dropdown 'scene'" in line for line in lines)
