"""The live Foxglove view, seen by a WebSocket client that speaks the Foxglove protocol the way
the app does: it connects with the SDK server's subprotocol, reads the advertised channels,
subscribes, and decodes the binary message frames with the advertised protobuf schemas."""

from __future__ import annotations

import base64
import json
import struct
import time

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hyperguider import Session
from hyperguider.errors import ExportError
from hyperguider.export import FRAME
from hyperguider.export.foxglove_live import FoxgloveLive, check_live_host

SUBPROTOCOL = "foxglove.sdk.v1"
"""What foxglove-sdk 0.30's server accepts (it answers 400 to 'foxglove.websocket.v1')."""
WAIT_S = 240.0
"""A hang guard, not a speed budget: loading go1's meshes alone takes seconds here."""


class Client:
    """A minimal Foxglove WebSocket client: subscribe to every channel, decode messages."""

    def __init__(self, url: str) -> None:
        from websockets.sync.client import connect

        self.ws = connect(url, subprotocols=[SUBPROTOCOL], max_size=None)
        assert self.ws.subprotocol == SUBPROTOCOL
        self.channels: dict[int, dict] = {}
        self.info: dict = {}
        self.got: dict[str, list] = {}
        self._subs: dict[int, int] = {}
        self._decoders: dict[int, object] = {}
        self.wait(lambda: len(self.channels) >= 10)
        self.ws.send(
            json.dumps(
                {
                    "op": "subscribe",
                    "subscriptions": [
                        {"id": k, "channelId": c} for k, c in enumerate(self.channels)
                    ],
                }
            )
        )
        self._subs = dict(enumerate(self.channels))

    def _decode(self, channel_id: int, payload: bytes):
        ch = self.channels[channel_id]
        if ch["encoding"] == "json":
            return json.loads(payload)
        if channel_id not in self._decoders:
            from mcap.records import Schema
            from mcap_protobuf.decoder import DecoderFactory

            schema = Schema(
                id=channel_id,
                name=ch["schemaName"],
                encoding="protobuf",
                data=base64.b64decode(ch["schema"]),
            )
            self._decoders[channel_id] = DecoderFactory().decoder_for("protobuf", schema)
        return self._decoders[channel_id](payload)

    def wait(self, done, timeout: float = WAIT_S) -> None:
        """Read frames until `done()` holds."""
        end = time.monotonic() + timeout
        while not done():
            left = end - time.monotonic()
            assert left > 0, f"gave up waiting; got {sorted(self.got)}"
            try:
                frame = self.ws.recv(timeout=min(left, 5.0))
            except TimeoutError:
                continue
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg["op"] == "serverInfo":
                    self.info = msg
                if msg["op"] == "advertise":
                    self.channels.update({c["id"]: c for c in msg["channels"]})
                continue
            opcode, sub, _ = struct.unpack_from("<BIQ", frame, 0)
            if opcode == 1 and sub in self._subs:
                cid = self._subs[sub]
                topic = self.channels[cid]["topic"]
                self.got.setdefault(topic, []).append(self._decode(cid, frame[13:]))

    def close(self) -> None:
        self.ws.close()


def test_the_live_view_streams_edits_and_iterations():
    with Session("stairs10", autoplan=False) as s, FoxgloveLive(s, port=0) as live:
        assert live.url.startswith("ws://127.0.0.1:")
        client = Client(live.url)
        try:
            assert client.info["capabilities"] == []  # read-only: no publish, params, services
            topics = {c["topic"]: c["schemaName"] for c in client.channels.values()}
            assert topics["/tf"] == "foxglove.FrameTransforms"
            assert topics["/robot"] == topics["/scene"] == "foxglove.SceneUpdate"
            assert topics["/hyperguider/iterations"] == "hyperguider.Iteration"
            client.wait(lambda: "/scene" in client.got)  # latched: sent again on subscribing
            assert len(client.got["/scene"][-1].entities[0].triangles) == len(s.scene.meshes)

            s.add_obstacle((-0.4, 0.7, 0.3), (0.2, 0.2, 0.2))  # an edit shows at once
            client.wait(
                lambda: any(len(m.entities[0].cubes) == 1 for m in client.got.get("/obstacles", []))
            )

            s.iterate()
            result = s.snapshot().result
            client.wait(lambda: "/local_path" in client.got and len(client.got.get("/tf", [])) >= 3)
            local = client.got["/local_path"][-1]
            assert local.frame_id == FRAME and len(local.poses) == len(result.states)
            p = local.poses[-1].position
            np.testing.assert_allclose([p.x, p.y, p.z], result.states[-1].position, atol=1e-9)
            (row,) = [r for r in client.got["/hyperguider/iterations"]]
            assert row["requests"] == result.stats.requests
            robot = client.got["/robot"][-1]
            assert len(robot.entities) >= 5 and all(
                e.models[0].data[:4] == b"glTF" for e in robot.entities
            )

            # /tf walks the robot along the plan: its trunk is at one of the plan's states.
            tf = client.got["/tf"][-1].transforms
            trunk = next(t for t in tf if t.parent_frame_id == FRAME)
            xyz = [trunk.translation.x, trunk.translation.y, trunk.translation.z]
            gaps = [np.linalg.norm(np.subtract(xyz, st.position)) for st in result.states]
            k = int(np.argmin(gaps))
            assert gaps[k] < 1e-9
            q = trunk.rotation
            R = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()
            np.testing.assert_allclose(R, result.states[k].rotation, atol=1e-9)
            assert len(tf) > 12  # every link, not only the trunk

            s.iterate()  # the next plan: new paths and one new metrics row, the meshes not again
            # rows are sent after the plan's other channels, in the same update
            client.wait(lambda: len(client.got["/hyperguider/iterations"]) >= 2)
            rows = client.got["/hyperguider/iterations"]
            last = s.snapshot().history[-1]
            assert len(rows) == 2 and rows[-1]["time_s"] == last.time_s
            assert len(client.got["/robot"]) == 1
            result = s.snapshot().result
        finally:
            client.close()

        late = Client(live.url)  # a client that comes later still gets the plan
        try:
            late.wait(lambda: "/local_path" in late.got and "/robot" in late.got)
            assert len(late.got["/local_path"][-1].poses) == len(result.states)
        finally:
            late.close()


def test_the_live_view_refuses_off_loopback():
    for host in ("0.0.0.0", "192.168.1.5", "example.org"):
        with pytest.raises(ExportError, match="loopback only") as err:
            check_live_host(host)
        assert "\n" not in str(err.value)
    assert check_live_host("::1") == "::1" and check_live_host("localhost") == "localhost"
    with pytest.raises(ExportError, match="loopback only"):
        FoxgloveLive(object(), host="0.0.0.0")  # refused before anything starts


def test_serve_foxglove_streams_the_apps_session(tmp_path):
    import signal
    import subprocess

    from _proc import Lines, popen, stop

    from hyperguider.app import free_port

    port, fox = free_port(), free_port()
    proc = popen(
        ["-m", "hyperguider.cli", "serve", "--scene", "stairs10"]
        + ["--port", str(port), "--xr-port", str(free_port()), "--foxglove", str(fox)]
        + ["--export-dir", str(tmp_path), "--session", str(tmp_path / "s.hgsession")],
        stderr=subprocess.STDOUT,
    )
    try:
        shown = Lines(proc.stdout).until(lambda x: x.startswith("Foxglove: "), WAIT_S)
        assert shown.startswith(f"Foxglove: ws://127.0.0.1:{fox} ")
        client = Client(f"ws://127.0.0.1:{fox}")
        try:  # the app plans its session on start: the plan reaches Foxglove
            client.wait(lambda: "/scene" in client.got and "/local_path" in client.got)
        finally:
            client.close()
    finally:
        stop(proc, signal.SIGINT, 60)


def test_serve_foxglove_flag_takes_an_optional_port():
    from hyperguider.cli import build_parser

    parser = build_parser()
    assert parser.parse_args(["serve", "--foxglove"]).foxglove == 8765
    assert parser.parse_args(["serve", "--foxglove", "9001"]).foxglove == 9001
    assert parser.parse_args(["serve"]).foxglove is None
