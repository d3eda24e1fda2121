"""A live view of a Session in Foxglove: foxglove-sdk's WebSocket server carrying the same
channels as the MCAP export (scene, obstacles, footholds, robot meshes, weights, both paths,
/tf and joint states of the robot walking the latest path, the learning metrics), updated on
every edit and iteration. Foxglove connects with *Open connection → Foxglove WebSocket*
(`ws://127.0.0.1:8765`); docs/foxglove.md.

The Foxglove WebSocket protocol carries no credentials, so the server only binds loopback:
another machine reaches it through an SSH tunnel, never an open port. Session events only
raise flags here (subscribers must return at once); one worker thread builds and logs the
messages, and replays the walk at the export's gait speed, looping."""

from __future__ import annotations

import ipaddress
import logging
import threading
import time
from collections.abc import Callable

import numpy as np

from ..errors import ExportError
from ._foxglove_msgs import (
    frame_transforms,
    iteration_rows,
    joint_state,
    make_channels,
    obstacles_update,
    plan_layer_messages,
    poses_in_frame,
    robot_link_glbs,
    scene_update,
)
from ._links import link_transforms, link_tree
from ._plan import (
    DEFAULT_SPEED,
    PlanExport,
    check_prefix,
    check_speed,
    path_yaws,
    plan_export,
    prefixed_topic,
    require,
    state_stamps,
    yaw_quat_xyzw,
)

log = logging.getLogger(__name__)

DEFAULT_PORT = 8765
"""Foxglove's usual WebSocket port (what *Open connection* suggests)."""

WALK_HZ = 20.0
"""How often the walking robot's /tf and /joint_states are sent."""


def check_live_host(host: str) -> str:
    """Refuse a non-loopback address: nothing in the protocol could check a token."""
    try:
        loopback = host == "localhost" or ipaddress.ip_address(host).is_loopback
    except ValueError:
        loopback = False
    if not loopback:
        raise ExportError(
            f"the live Foxglove view binds loopback only, not {host!r}: the Foxglove WebSocket "
            "protocol carries no access token. From another machine use an SSH tunnel "
            "(ssh -L 8765:127.0.0.1:8765 this-host)"
        )
    return host


class _Walk:
    """The latest plan's states as a loop on the export's time axis."""

    def __init__(self, plan: PlanExport, speed: float) -> None:
        self.tree = link_tree(plan.robot)
        self.roots, self.rels = link_transforms(plan.robot, self.tree, plan.states)
        self.states = plan.states
        self.names = plan.joint_names
        _, _, self.times = state_stamps(plan.robot, plan.states, speed, 0)
        self.period = float(self.times[-1]) + 1.0  # a second's rest at the goal, then again

    def index(self, elapsed: float) -> int:
        t = elapsed % self.period
        return int(np.searchsorted(self.times, t, side="right") - 1)


class FoxgloveLive:
    """Stream a session to Foxglove until `close()`. `session` is a Session or a callable
    returning the current one (the app may swap it on load): the view follows the swap."""

    def __init__(
        self,
        session,
        *,
        host: str = "127.0.0.1",
        port: int = DEFAULT_PORT,
        speed: float = DEFAULT_SPEED,
        frame_prefix: str = "",
        name: str = "HyperGuider",
    ) -> None:
        check_live_host(host)
        self._speed = check_speed(speed)
        self._prefix = check_prefix(frame_prefix)
        self._fox = require("foxglove", "The live Foxglove view")
        self._fm = require("foxglove.messages", "The live Foxglove view")
        require("foxglove.channels", "The live Foxglove view")
        self._source: Callable[[], object] = session if callable(session) else lambda: session
        self._ctx = self._fox.Context()
        self._ch = make_channels(self._fox, self._ctx, self._prefix)
        self._by_topic = {prefixed_topic(self._prefix, t): t for t in self._ch}
        self._latest: dict[str, list] = {}  # channel → the messages a new subscriber gets
        self._cond = threading.Condition()
        self._flags: set[str] = {"scene", "plan"}
        self._resend: set[str] = set()
        self._global_points: np.ndarray | None = None
        self._closed = False
        self._walk: _Walk | None = None
        self._glbs: dict[str, dict[str, bytes]] = {}
        self._robot_sent: str | None = None
        self._rows_sent: list[dict] = []
        self._session = None
        self._unsubscribe: Callable[[], None] | None = None
        ws = require("foxglove.websocket", "The live Foxglove view")
        live = self

        class Listener(ws.ServerListener):
            def on_subscribe(self, client, channel) -> None:
                live._on_subscribe(channel.topic)

        try:
            self._server = self._fox.start_server(
                name=name, host=host, port=port, context=self._ctx, server_listener=Listener()
            )
        except Exception as exc:  # the SDK's FoxgloveError: a busy port, a bad address
            raise ExportError(
                f"cannot start the live Foxglove view on {host}:{port}: {exc}"
            ) from exc
        self.host = host
        self._follow()
        self._thread = threading.Thread(target=self._run, name="foxglove-live", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ outside
    @property
    def port(self) -> int:
        return int(self._server.port)

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    def close(self) -> None:
        with self._cond:
            if self._closed:
                return
            self._closed = True
            self._cond.notify_all()
        self._thread.join(timeout=10)
        if self._unsubscribe is not None:
            self._unsubscribe()
        self._server.stop()

    def __enter__(self) -> FoxgloveLive:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ SDK listener
    def _on_subscribe(self, channel_topic: str) -> None:
        """A new subscriber gets the channel's latest messages (the live view's latching)."""
        topic = self._by_topic.get(channel_topic)
        if topic is not None:
            self._wake(resend={topic})

    def _wake(self, flags=frozenset(), resend=frozenset()) -> None:
        """Hand work to the worker thread and wake it."""
        with self._cond:
            self._flags |= flags
            self._resend |= resend
            self._cond.notify_all()

    # ------------------------------------------------------------------ session events
    def _follow(self) -> None:
        """Subscribe to the current session (again, after the app swapped it)."""
        current = self._source()
        if current is self._session:
            return
        if self._unsubscribe is not None:
            self._unsubscribe()
        self._session = current
        self._unsubscribe = current.subscribe(self._on_event)
        self._wake({"scene", "plan", "edit"})

    def _on_event(self, ev) -> None:
        from ..session import EditApplied, GlobalPathReady, IterationFinished, LearningFinished

        flag = None
        if isinstance(ev, EditApplied):
            flag = "edit"
        elif isinstance(ev, GlobalPathReady):
            flag = "global"
            self._global_points = np.asarray(ev.points, dtype=float)
        elif isinstance(ev, IterationFinished | LearningFinished):
            flag = "plan"
        if flag is not None:
            self._wake({flag})

    # ------------------------------------------------------------------ worker
    def _run(self) -> None:
        started = time.monotonic()
        while True:
            with self._cond:
                if not (self._flags or self._resend or self._closed):
                    self._cond.wait(timeout=None if self._walk is None else 1 / WALK_HZ)
                if self._closed:
                    return
                flags, self._flags = self._flags, set()
                resend, self._resend = self._resend, set()
            try:
                self._follow()
                if "plan" in flags and self._publish_plan():
                    started = time.monotonic()
                    resend.discard("/hyperguider/iterations")
                if "scene" in flags:
                    self._publish(
                        "/scene", scene_update(self._fm, self._session.scene, self._now())
                    )
                if "edit" in flags:
                    obstacles = tuple(self._session.state.obstacles)
                    self._publish("/obstacles", obstacles_update(self._fm, obstacles, self._now()))
                if "global" in flags and self._global_points is not None:
                    self._publish_global(self._global_points)
                for topic in resend:
                    for msg in self._latest.get(topic, ()):
                        self._ch[topic].log(msg, log_time=self._now())
                if self._walk is not None:
                    self._publish_walk(time.monotonic() - started)
            except Exception:  # one bad update must not end the view
                log.exception("live Foxglove view: an update failed")

    def _now(self) -> int:
        return time.time_ns()

    def _publish(self, topic: str, msg) -> None:
        self._latest[topic] = [msg]
        self._ch[topic].log(msg, log_time=self._now())

    def _publish_global(self, points: np.ndarray) -> None:
        pts = points.reshape(-1, 3)
        quats = [yaw_quat_xyzw(y) for y in path_yaws(pts, self._session.state.start.yaw)]
        self._publish("/global_path", poses_in_frame(self._fm, self._now(), pts, quats))

    def _robot_glbs(self, robot) -> dict[str, bytes]:
        """The robot's link meshes as GLBs, once per URDF (go1's take seconds to load)."""
        key = str(robot.urdf_path)
        if key not in self._glbs:
            tree = link_tree(robot)
            self._glbs[key] = robot_link_glbs(robot, set(tree.links) | {tree.root})
        return self._glbs[key]

    def _publish_plan(self) -> bool:
        """Every plan-level channel from the session's latest completed plan; False when
        there is none yet."""
        try:
            plan = plan_export(self._session)
        except ExportError:
            return False
        t0 = self._now()
        glbs = self._robot_glbs(plan.robot)
        robot = str(plan.robot.urdf_path)
        for topic, msg in plan_layer_messages(self._fm, plan, t0, glbs, self._prefix).items():
            if topic == "/robot" and robot == self._robot_sent:
                continue  # megabytes of meshes: once per robot (and to each new subscriber)
            self._publish(topic, msg)
        self._robot_sent = robot
        rows = iteration_rows(plan)
        self._latest["/hyperguider/iterations"] = rows
        # Subscribers have the rows sent before: only new ones go (a new learning run, whose
        # rows do not continue the last ones, goes whole).
        sent = self._rows_sent
        fresh = rows[len(sent) :] if rows[: len(sent)] == sent else rows
        for row in fresh:
            self._ch["/hyperguider/iterations"].log(row, log_time=t0)
        self._rows_sent = rows
        self._walk = _Walk(plan, self._speed)
        return True

    def _publish_walk(self, elapsed: float) -> None:
        w = self._walk
        k = w.index(elapsed)
        now = self._now()
        tf = frame_transforms(self._fm, now, w.tree, w.roots[k], w.rels[k], self._prefix)
        self._latest["/tf"] = [tf]
        self._ch["/tf"].log(tf, log_time=now)
        self._ch["/joint_states"].log(
            joint_state(self._fm, w.names, now, w.states[k]), log_time=now
        )
