"""The XR bridge without a browser: protocol validation and frames, static files, the Origin
check, the access token, TLS, session following, and hypothesis-generated bad messages that
must each get an `error` answer while the server stays up and the session stays unchanged."""

from __future__ import annotations

import http.client
import json
import math
import ssl
import urllib.error
import urllib.request

import numpy as np
import pytest
from _app_scenes import tiny_scene
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from hyperguider.access import is_loopback
from hyperguider.app import free_port
from hyperguider.session import Session
from hyperguider.xr import XRBridge, XRError, make_self_signed, protocol


@pytest.fixture(scope="module")
def session():
    s = Session(tiny_scene())
    assert s.wait(60)
    yield s
    s.close()


@pytest.fixture(scope="module")
def bridge(session):
    b = XRBridge(lambda: session, port=free_port())
    yield b
    b.close()


def http_status(port: int, path: str, headers: dict) -> int:
    """The status of one GET with exactly these headers (Host included)."""
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    try:
        conn.putrequest("GET", path, skip_host="Host" in headers)
        for k, v in headers.items():
            conn.putheader(k, v)
        conn.endheaders()
        return conn.getresponse().status
    finally:
        conn.close()


def _ws(bridge, path="/xr/ws", **kw):
    return connect(f"ws://127.0.0.1:{bridge.port}{path}", open_timeout=30, **kw)


def _recv_until(ws, kind: str, timeout=60.0):
    while True:
        m = ws.recv(timeout=timeout)
        if isinstance(m, bytes):
            header, arrays = protocol.decode_binary(m)
            if header["type"] == kind:
                return header, arrays
        else:
            msg = json.loads(m)
            if msg["type"] == kind:
                return msg, None


def _recv_ack_and_state(ws, timeout=60.0) -> tuple[dict, dict]:
    """The edit's ack and the state of the ack's version, in whatever order they come (the
    bridge may push the new state before it answers the edit that made it)."""
    ack = state = None
    while ack is None or state is None or state["version"] != ack["version"]:
        m = ws.recv(timeout=timeout)
        msg = protocol.decode_binary(m)[0] if isinstance(m, bytes) else json.loads(m)
        if msg["type"] == "ack":
            ack = msg
        elif msg["type"] == "state":
            state = msg
    return ack, state


# ================================================================== protocol
def test_decode_accepts_valid_messages_and_refuses_bad_ones():
    m = protocol.decode('{"type":"set_goal","position":[1,2,0.3],"yaw":0.5,"id":7}')
    assert isinstance(m, protocol.SetGoal) and m.position == (1.0, 2.0, 0.3) and m.id == 7
    assert isinstance(protocol.decode('{"type":"undo"}'), protocol.Undo)
    bad = [
        "not json",
        '{"type":"fly"}',
        '{"position":[1,2,3]}',
        '{"type":"set_goal","position":[1,2]}',
        '{"type":"set_goal","position":[1,2,NaN]}',
        '{"type":"set_goal","position":[1,2,1e400]}',
        '{"type":"set_goal","position":[1e7,0,0]}',
        '{"type":"set_goal","position":[0,0,0],"extra":1}',
        '{"type":"add_obstacle","center":[0,0,0],"size":[0,1,1]}',
        '{"type":"add_obstacle","center":[0,0,0],"size":[1,1,100]}',
        '{"type":"move_obstacle","obstacle":-3,"center":[0,0,0]}',
        '{"type":"learn","max_iterations":0}',
        '{"type":"learn","max_iterations":true}',
        '{"type":"set_start","position":["1",0,0]}',
        '{"type":"set_goal","position":[0,0,0],"yaw":1e9}',
        "[]",
        '"x"',
        "{" * 5000,
    ]
    for text in bad:
        with pytest.raises(protocol.ProtocolError):
            protocol.decode(text)


def test_binary_frames_round_trip_with_aligned_arrays():
    arrays = {
        "a": np.arange(7, dtype=np.float64).reshape(7, 1),
        "b": np.array([1, 2, 3], np.uint8),
        "c": np.zeros((0, 3), np.float32),
        "d": np.arange(6, dtype=np.int64).reshape(2, 3),
    }
    frame = protocol.binary("x", arrays, version=4)
    header, got = protocol.decode_binary(frame)
    assert header["type"] == "x" and header["version"] == 4
    for k, v in arrays.items():
        np.testing.assert_array_equal(got[k], v)
    n = int.from_bytes(frame[:4], "little")
    metas = json.loads(frame[4 : 4 + n])["arrays"]
    assert all(m["offset"] % 4 == 0 for m in metas)
    assert got["a"].dtype == np.float32 and got["d"].dtype == np.int32


# ================================================================== serving and security
def test_static_files_and_unknown_paths(bridge):
    with urllib.request.urlopen(bridge.url, timeout=10) as r:
        assert r.status == 200 and "text/html" in r.headers["Content-Type"]
        assert b"hgxr.js" in r.read()
    with urllib.request.urlopen(bridge.url + "hgxr.js", timeout=10) as r:
        assert "javascript" in r.headers["Content-Type"] and len(r.read()) > 100_000
    for bad in ("/xr/../pyproject.toml", "/xr/%2e%2e/server.py", "/etc/passwd", "/xr/nope.js"):
        with pytest.raises(urllib.error.HTTPError) as e:
            urllib.request.urlopen(f"http://127.0.0.1:{bridge.port}{bad}", timeout=10)
        assert e.value.code == 404


def test_origin_check(bridge):
    """Same-origin means the bridge's own scheme://host:port, not whatever the Host header
    says: a hostile name re-bound to 127.0.0.1 (DNS rebinding) sends a matching Host and
    Origin, and is refused all the same; so are another site's page requests."""
    port = bridge.port
    for origin in ("http://evil.example", f"https://127.0.0.1:{port}"):  # wrong scheme too
        with pytest.raises(InvalidStatus) as e:
            _ws(bridge, origin=origin)
        assert e.value.response.status_code == 403
    rebound = {"Host": f"evil.example:{port}", "Origin": f"http://evil.example:{port}"}
    for path in ("/xr/ws", "/xr/"):
        assert http_status(port, path, rebound) == 403
        assert http_status(port, path, {"Origin": "http://evil.example"}) == 403
    assert http_status(port, "/xr/", {"Host": f"localhost:{port}"}) == 200
    for origin in (f"http://127.0.0.1:{port}", f"http://localhost:{port}"):
        with _ws(bridge, origin=origin) as ws:
            assert json.loads(ws.recv(timeout=30))["type"] == "hello"
    with XRBridge(bridge._source, port=0, allowed_origins=("https://ops.example",)) as other:
        with _ws(other, origin="https://ops.example") as ws:  # one the operator named
            assert json.loads(ws.recv(timeout=30))["type"] == "hello"


def test_access_token(session):
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.5")
    with pytest.raises(XRError):
        XRBridge(lambda: session, port=free_port(), token="short")
    with XRBridge(lambda: session, port=free_port(), token="operator-secret") as b:
        assert b.url.endswith("/xr/?token=operator-secret")
        for path in ("/xr/ws", "/xr/ws?token=wrong-one", "/xr/ws?token="):
            with pytest.raises(InvalidStatus) as e:
                _ws(b, path)
            assert e.value.response.status_code == 403
        with _ws(b, "/xr/ws?token=operator-secret") as ws:
            assert json.loads(ws.recv(timeout=30))["type"] == "hello"


def test_tls_with_a_self_signed_pair(session, tmp_path):
    cert, key, names = make_self_signed(tmp_path, ["hg.local"])
    assert "localhost" in names and "hg.local" in names
    assert (key.stat().st_mode & 0o777) == 0o600
    with pytest.raises(XRError):
        XRBridge(lambda: session, port=free_port(), tls=(key, key))
    with XRBridge(lambda: session, port=free_port(), tls=(cert, key)) as b:
        assert b.url.startswith("https://127.0.0.1:")
        ctx = ssl.create_default_context(cafile=str(cert))
        with urllib.request.urlopen(b.url, context=ctx, timeout=10) as r:
            assert r.status == 200
        with connect(f"wss://127.0.0.1:{b.port}/xr/ws", ssl=ctx, open_timeout=30) as ws:
            assert json.loads(ws.recv(timeout=30))["type"] == "hello"


# ================================================================== updates and edits
def test_a_client_gets_the_scene_and_each_update_carries_the_version(bridge, session):
    with _ws(bridge) as ws:
        scene, arrays = _recv_until(ws, "scene")
        assert scene["protocol"] == protocol.PROTOCOL and scene["name"] == "tiny"
        assert len(scene["bodies"]) == 13  # go1: the trunk and 12 leg links, merged per body
        assert sum(len(arrays[f"body{k}_faces"]) for k in range(13)) < 40_000
        state, _ = _recv_until(ws, "state")
        assert state["version"] == session.state.version
        ws.send(
            json.dumps(
                {
                    "type": "add_obstacle",
                    "center": [0.5, 0.3, 0.1],
                    "size": [0.2, 0.2, 0.2],
                    "id": 11,
                }
            )
        )
        ack, state = _recv_ack_and_state(ws)
        assert ack["ref"] == 11 and ack["version"] == session.state.version
        oid = ack["result"]
        assert state["version"] == ack["version"]
        assert [o["id"] for o in state["obstacles"]][-1] == oid
        result, arrays = _recv_until(ws, "result")
        assert result["version"] == ack["version"]
        n = len(arrays["trunk"])
        assert arrays["poses"].shape == (n, 13, 7)
        np.testing.assert_allclose(np.linalg.norm(arrays["poses"][..., 3:], axis=-1), 1, atol=1e-5)
        ws.send(json.dumps({"type": "remove_obstacle", "obstacle": oid}))
        _recv_until(ws, "ack")
    assert session.wait(60)


def _edit_and_standable(ws, message: dict, timeout=60.0) -> tuple[dict, np.ndarray]:
    """Send an edit; its ack and the points of the first `standable` frame for its version
    (which may come before or after the ack)."""
    ws.send(json.dumps(message))
    ack, frames = None, []
    while True:
        m = ws.recv(timeout=timeout)
        if isinstance(m, bytes):
            header, arrays = protocol.decode_binary(m)
            if header["type"] == "standable":
                frames.append((header["version"], arrays["points"]))
        elif json.loads(m)["type"] == "ack" and json.loads(m)["ref"] == message["id"]:
            ack = json.loads(m)
        if ack is not None:
            for version, points in frames:
                if version >= ack["version"]:
                    return ack, points


def test_the_standable_layer_follows_the_boxes(bridge, session):
    """The standable cells come from each snapshot's copy, not from a frame cached per
    session: a box added makes a standable frame without the cells it covers; removed, they
    are back."""
    assert session.wait(60)
    box = np.array([0.0, 0.0, 0.1]), np.array([0.3, 0.3, 0.3])
    with _ws(bridge) as ws:
        scene, arrays = _recv_until(ws, "scene")
        assert "standable" not in arrays  # the scene frame holds what never changes
        header, arrays = _recv_until(ws, "standable")
        assert header["version"] == session.snapshot().standable.version
        before = arrays["points"]
        under = np.all(np.abs(before[:, :2] - box[0][:2]) < box[1][:2] / 2, axis=1)
        assert under.sum() > 10
        ack, with_box = _edit_and_standable(ws, {"type": "add_obstacle", "id": 31,
                                                 "center": box[0].tolist(),
                                                 "size": box[1].tolist()})  # fmt: skip
        inside = np.all(np.abs(with_box[:, :2] - box[0][:2]) < box[1][:2] / 2, axis=1)
        # The floor under the box is gone (its top may be standable: cells lie higher there).
        assert len(with_box) < len(before)
        assert with_box[inside, 2].min(initial=np.inf) > before[under, 2].min()
        snap = session.snapshot()
        assert snap.standable.version == ack["version"]
        cells = np.argwhere(snap.standable.cells)
        np.testing.assert_allclose(with_box, session.model.spec.index_to_world(cells), atol=1e-6)
        _, again = _edit_and_standable(
            ws, {"type": "remove_obstacle", "obstacle": ack["result"], "id": 32}
        )
        np.testing.assert_array_equal(np.sort(again, axis=0), np.sort(before, axis=0))
    assert session.wait(60)


def test_a_held_box_previews_its_global_path_and_the_release_commits(bridge, session):
    """`move_obstacle` with `preview: true` (a headset drag in progress) plans the global path
    only: a preview frame comes back and the edit state keeps its version; the same message
    without it commits. A preview flag that is not a bool is refused."""
    assert session.wait(60)
    oid = session.add_obstacle((0.5, -0.3, 0.1), (0.2, 0.2, 0.2))
    assert session.wait(60)
    v0 = session.state.version
    with _ws(bridge) as ws:
        _recv_until(ws, "state")
        ws.send(json.dumps({"type": "move_obstacle", "obstacle": oid, "center": [0.5, -0.25, 0.1],
                            "preview": True, "id": 21}))  # fmt: skip
        ack, _ = _recv_until(ws, "ack")
        assert ack["ref"] == 21 and ack["version"] == v0
        preview, arrays = _recv_until(ws, "global_path")  # drawn as the headset's preview
        assert preview["version"] == v0 and len(arrays["points"]) > 1
        assert session.state.version == v0
        assert session.state.obstacle(oid).center[1] == pytest.approx(-0.3)
        ws.send(json.dumps({"type": "move_obstacle", "obstacle": oid, "center": [0.5, -0.2, 0.1],
                            "preview": "yes", "id": 22}))  # fmt: skip
        err, _ = _recv_until(ws, "error")  # undecodable, so it cannot echo the id
        assert "preview" in err["message"] and session.state.version == v0
        ws.send(json.dumps({"type": "move_obstacle", "obstacle": oid, "center": [0.5, -0.2, 0.1],
                            "id": 23}))  # fmt: skip
        ack, state = _recv_ack_and_state(ws)
        assert ack["ref"] == 23 and ack["version"] == v0 + 1
        assert session.state.obstacle(oid).center[1] == pytest.approx(-0.2)
    session.remove_obstacle(oid)
    assert session.wait(60)


def test_the_bridge_follows_a_session_swap():
    first, second = Session(tiny_scene("one"), autoplan=False), Session(tiny_scene("two"))
    holder = [first]
    try:
        with XRBridge(lambda: holder[0], port=free_port()) as b, _ws(b) as ws:
            assert _recv_until(ws, "scene")[0]["name"] == "one"
            holder[0] = second
            assert _recv_until(ws, "scene", timeout=30)[0]["name"] == "two"
    finally:
        first.close()
        second.close()


# ================================================================== fuzzing
_TEMPLATES = {
    "set_start": {"position": [0.0, 0.0, 0.3], "yaw": 0.0},
    "set_goal": {"position": [1.0, 0.0, 0.3], "yaw": 0.0},
    "add_obstacle": {"center": [0.5, 0.0, 0.1], "size": [0.2, 0.2, 0.2], "yaw": 0.0},
    "move_obstacle": {"obstacle": 1, "center": [0.5, 0.0, 0.1], "yaw": 0.0},
    "resize_obstacle": {"obstacle": 1, "size": [0.2, 0.2, 0.2]},
    "remove_obstacle": {"obstacle": 1},
    "add_waypoint": {"position": [0.5, 0.0, 0.3]},
    "move_waypoint": {"waypoint": 1, "position": [0.5, 0.0, 0.3]},
    "remove_waypoint": {"waypoint": 1},
    "learn": {"max_iterations": 3},
}
_BAD_NUMBERS = st.sampled_from(
    [
        "NaN",
        "Infinity",
        "-Infinity",
        "1e400",
        "1e7",
        "-1e7",
        "0",
        "-1",
        "1e300",
        '"1"',
        "null",
        "[]",
        "{}",
        "true",
        "2147483648",
        "-2147483649",
    ]
)


def _bad_edit(draw) -> str:
    """A known message type with one field made bad (or an unknown field added)."""
    kind = draw(st.sampled_from(sorted(_TEMPLATES)))
    fields = {k: json.dumps(v) for k, v in _TEMPLATES[kind].items()}
    how = draw(st.sampled_from(["number", "component", "unknown", "missing-type", "type"]))
    name = draw(st.sampled_from(sorted(fields)))
    if how == "number" or (how == "component" and not fields[name].startswith("[")):
        value = draw(_BAD_NUMBERS)
        if name in ("obstacle", "waypoint") and value in ("0", "1e7"):
            value = "-1"  # ids 0 and 1e7 parse fine and miss: still refused, by the session
        if name == "yaw" and value in ("0", "-1", "null"):
            value = "1e9"
        fields[name] = value
    elif how == "component":
        parts = json.loads(fields[name])
        k = draw(st.integers(0, len(parts)))
        v = draw(_BAD_NUMBERS.filter(lambda x: x not in ("0", "-1") or name == "size"))
        parts = [json.dumps(p) for p in parts]
        if k == len(parts):
            parts.append(v)
        else:
            parts[k] = v
        fields[name] = "[" + ",".join(parts) + "]"
    elif how == "unknown":
        fields[draw(st.sampled_from(["x", "positions", "obstacle_id", "__proto__"]))] = "1"
    body = ",".join(f'"{k}":{v}' for k, v in fields.items())
    if how == "missing-type":
        return "{" + body + "}"
    t = kind if how != "type" else draw(st.sampled_from(["Set_goal", "setgoal", "", "eval"]))
    return '{"type":"' + t + '"' + ("," + body if body else "") + "}"


@st.composite
def bad_messages(draw):
    which = draw(st.sampled_from(["edit", "edit", "edit", "text", "bytes"]))
    if which == "edit":
        return _bad_edit(draw)
    if which == "text":
        return draw(st.text(max_size=200).filter(lambda t: not t.strip().startswith("{")))
    return draw(st.binary(max_size=200))


def test_fuzzed_messages_get_errors_and_leave_the_session_alone(bridge, session):
    assert session.wait(60)
    before, version = session.state, session.state.version
    errors0 = bridge.errors
    with _ws(bridge) as ws:
        _recv_until(ws, "status")
        sent = []

        @settings(
            max_examples=300,
            deadline=None,
            derandomize=True,
            database=None,
            suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
        )
        @given(bad_messages())
        def one(msg):
            sent.append(msg)
            ws.send(msg)
            answer, _ = _recv_until(ws, "error", timeout=30)
            assert answer["message"]

        one()
        ws.send('{"type":"undo","pad":"' + "x" * 20_000 + '"}')  # over 16 KiB: refused, kept
        assert "exceeds" in _recv_until(ws, "error")[0]["message"]
        sent.append("big")
        ws.send(json.dumps({"type": "ping", "t": 1.5, "id": 3}))
        pong, _ = _recv_until(ws, "pong")
        assert pong["ref"] == 3 and pong["t"] == 1.5
    assert bridge.errors - errors0 == len(sent) >= 100
    assert session.state == before and session.state.version == version
    with _ws(bridge) as ws:  # still serving
        assert json.loads(ws.recv(timeout=30))["type"] == "hello"
    assert math.isfinite(session.state.goal.position[0])
