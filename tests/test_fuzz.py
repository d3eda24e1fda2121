"""Bad input, generated: scene descriptions, session edits and session files full of NaN, inf,
huge, zero and negative numbers, wrong types, missing and unknown keys. Everything must end in
a valid result or a HyperGuiderError with a message, and leave the session usable.

The strategies and the `check_*` functions are shared with benchmarks/soak_fuzz.py, which runs
them for minutes instead of seconds.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from hyperguider import errors
from hyperguider.errors import HyperGuiderError, SceneError, SessionError
from hyperguider.planning import LocalPlannerParams
from hyperguider.scene import scene_from_dict
from hyperguider.scene._schema import TOP, Field
from hyperguider.session import EditState, PlanningFailed, Session, read_session_file, save_session
from hyperguider.session.state import MAX_OBSTACLES, make_box

FUZZ = settings(
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

# ================================================================== nasty values
SPECIAL_NUMBERS = [
    0.0, -0.0, -1.0, 1e-12, 1e-5, 0.5, 1e6, 1e7, 1e300, -1e300,
    math.nan, math.inf, -math.inf, 2**63, -(2**63), 10**400,
]  # fmt: skip

nasty_numbers = st.one_of(
    st.sampled_from(SPECIAL_NUMBERS),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**20), 10**20),
)
_scalars = st.one_of(
    nasty_numbers,
    st.booleans(),
    st.none(),
    st.text(max_size=5),
    st.binary(max_size=4),
)
nasty = st.recursive(
    _scalars,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=4), inner),
    max_leaves=6,
)
"""Anything: special numbers, wrong types, nested garbage."""
json_nasty = st.recursive(
    st.one_of(nasty_numbers, st.booleans(), st.none(), st.text(max_size=5)),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=4), inner),
    max_leaves=6,
)
"""Garbage that json.dumps can still write (NaN and Infinity become bare literals)."""


def mostly(valid: st.SearchStrategy, bad: st.SearchStrategy, one_in: int = 6) -> st.SearchStrategy:
    """`valid` most of the time, `bad` one time in `one_in`."""
    return st.integers(0, one_in - 1).flatmap(lambda i: bad if i == 0 else valid)


def vec(n: int, lo: float, hi: float) -> st.SearchStrategy:
    return st.lists(st.floats(lo, hi), min_size=n, max_size=n)


garbage_vec = st.one_of(st.lists(nasty_numbers, max_size=5), nasty)

# ================================================================== (a) scene descriptions
MESH_FILES = {
    "cube.obj": "\n".join(
        [f"v {x} {y} {z}" for x in (0, 1) for y in (0, 1) for z in (0, 1)]
        + ["f 1 3 2", "f 2 3 4", "f 5 6 7", "f 6 8 7", "f 1 2 5", "f 2 6 5"]
        + ["f 3 7 4", "f 4 7 8", "f 1 5 3", "f 3 5 7", "f 2 4 6", "f 4 8 6"]
    ),
    "triangle.obj": "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    "collinear.obj": "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n",
    "point.obj": "v 0 0 0\nv 0 0 0\nv 0 0 0\nf 1 2 3\n",
    "nan.obj": "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n",
    "huge.obj": "v 0 0 0\nv 1e300 0 0\nv 0 1e300 0\nf 1 2 3\n",
    "empty.obj": "",
    "bad-index.obj": "v 0 0 0\nv 1 0 0\nf 1 2 9\n",
    "garbage.stl": "solid \x00\x01\x02 not really\nfacet normal nan\n",
    "noext": "v 0 0 0\n",
}
"""Mesh files a scene may reference: one good closed mesh, one open triangle, the rest broken."""


def make_mesh_files(folder: Path) -> Path:
    """Write MESH_FILES into `folder` (the base_dir of fuzzed scenes) and return it."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in MESH_FILES.items():
        (folder / name).write_text(text)
    return folder


_TERRAIN_NAMES = ["concrete", "gravel", "mud", "wood", "lava", "", "Concrete"]
_SMALL_INTS = {"steps": (1, 12), "count": (1, 12), "seed": (0, 5)}


def _field_value(name: str, spec: Field, one_in: int = 6) -> st.SearchStrategy:
    """Mostly plausible values for one schema field, garbage one time in `one_in`."""
    positive = spec.check in ("length", "positive")
    kind = spec.kind
    if kind == "float":
        good = st.floats(0.01, 2.0) if positive else st.floats(-2.0, 2.0)
    elif kind == "int":
        lo, hi = _SMALL_INTS.get(name, (0, 12))
        good = st.integers(lo, hi)
    elif kind == "bool":
        good = st.booleans()
    elif kind in ("vec2", "vec3"):
        n = 2 if kind == "vec2" else 3
        good = vec(n, 0.01, 1.5) if positive else vec(n, -2.0, 2.0)
    elif kind == "scale":
        good = st.one_of(st.floats(0.01, 1.5), vec(3, 0.01, 1.5))
    elif kind == "length_scale":
        units = st.sampled_from(["in", "ft", "cm", "mm", "m", "yard", ""])
        good = st.one_of(st.floats(0.01, 1.5), vec(3, 0.01, 1.5), units)
    elif kind == "names":
        good = st.lists(st.sampled_from(["*", "cube*", "nothing", "", "[", "?"]), max_size=3)
    elif kind == "color":
        good = st.one_of(
            st.lists(st.integers(0, 255), min_size=3, max_size=3),
            st.sampled_from(["#a0b0c0", "a0b0c0", "#zzzzzz", "red"]),
        )
    elif kind == "choice":
        good = st.sampled_from([*spec.choices, "x"])
    elif kind == "str":
        if name == "terrain":
            good = st.sampled_from(_TERRAIN_NAMES)
        elif name == "file":
            good = st.sampled_from([*MESH_FILES, "missing.obj", "/nonexistent/x.obj"])
        elif name == "robot":
            good = st.sampled_from(["go1", "nope"])
        else:
            good = st.text(alphabet="ab_-. 1", max_size=6)
    elif kind == "table":
        good = _table(spec.fields or {}, one_in)
    elif kind == "tables":
        good = st.lists(_table(spec.fields or {}, one_in), max_size=2)
    elif kind == "map":
        names = st.sampled_from(["mud", "lava", "bad name", "a.b"])
        good = st.dictionaries(names, _table(spec.fields or {}, one_in), max_size=2)
    else:  # pragma: no cover - a new field kind needs a generator
        raise AssertionError(kind)
    return mostly(good, nasty, one_in)


def _table(fields: dict[str, Field], one_in: int = 6) -> st.SearchStrategy:
    """A table of the schema: required keys usually present, optional ones sometimes, a missing
    required key or an unknown key now and then."""
    required = {k: _field_value(k, f, one_in) for k, f in fields.items() if f.default is not None}
    optional = {k: _field_value(k, f, one_in) for k, f in fields.items() if f.default is None}

    def damage(args: tuple[dict, int, str, Any]) -> dict:
        table, roll, key, junk = args
        table = dict(table)
        if roll == 0 and required:
            table.pop(key if key in table else next(iter(table)), None)
        elif roll == 1:
            table[key + "x"] = junk  # an unknown (misspelt) key
        return table

    keys = st.sampled_from(sorted(fields) or ["k"])
    return st.tuples(
        st.fixed_dictionaries(required, optional=optional),
        st.integers(0, 2 * one_in - 1),
        keys,
        nasty,
    ).map(damage)


BASE_SCENE: dict[str, Any] = {
    "scene": {
        "name": "fuzz",
        "robot": "go1",
        "ground": {"min": [-1.5, -1.0], "max": [1.5, 1.0]},
        "start": {"position": [-0.6, 0.0, 0.28]},
        "goal": {"position": [0.6, 0.0, 0.28]},
    },
    "box": [{"center": [0.2, 0.55, 0.15], "size": [0.4, 0.5, 0.3]}],
}
"""The small valid scene (3 x 2 m, one box) the session fuzzing runs on."""


def _leaf_paths(obj: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix] if prefix else []
    if isinstance(obj, dict):
        for k, v in obj.items():
            out += _leaf_paths(v, (*prefix, k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            out += _leaf_paths(v, (*prefix, i))
    return out


def _set_path(doc: Any, path: tuple, value: Any, delete: bool) -> None:
    parent = doc
    for key in path[:-1]:
        parent = parent[key]
    if delete:
        del parent[path[-1]]
    else:
        parent[path[-1]] = value


def mutated(
    base: Any, paths: list[tuple], n: int = 3, junk: st.SearchStrategy = nasty
) -> st.SearchStrategy:
    """Copies of `base` with up to `n` entries replaced by garbage or deleted."""

    def apply(edits: list[tuple[int, bool, Any]]) -> Any:
        doc = json.loads(json.dumps(base))
        for index, delete, value in edits:
            path = paths[index % len(paths)]
            try:
                _set_path(doc, path, value, delete)
            except (KeyError, IndexError, TypeError):
                pass  # an earlier edit removed or replaced the parent
        return doc

    edit = st.tuples(st.integers(0, 10**6), st.booleans(), junk)
    return st.lists(edit, min_size=1, max_size=n).map(apply)


_PRIMITIVES = ("box", "stairs", "ramp", "rubble", "gap", "mesh")
with_primitives = st.fixed_dictionaries(
    {},
    optional={
        **{k: _field_value(k, TOP[k], 20) for k in _PRIMITIVES},
        "terrains": _field_value("terrains", TOP["terrains"], 20),
    },
).map(lambda extra: {**BASE_SCENE, **extra})
"""The valid base scene's ground and poses with generated primitives: reaches the builders."""

scene_dicts = st.one_of(
    with_primitives,
    _table(TOP),
    mutated(BASE_SCENE, _leaf_paths(BASE_SCENE)),
    nasty,
)
"""Scene descriptions: generated primitives on a valid base, schema-shaped random tables,
the valid base scene with a few leaves broken, and plain garbage."""


def check_scene_dict(data: Any, base_dir: Path) -> str:
    """scene_from_dict gives a usable scene or a SceneError naming the source; returns the
    outcome ('scene' or 'SceneError')."""
    try:
        scene = scene_from_dict(data, source="<fuzz>", base_dir=base_dir)
    except SceneError as exc:
        assert str(exc).startswith("<fuzz>") and len(str(exc)) > len("<fuzz>: ")
        return "SceneError"
    assert scene.meshes
    for m in scene.meshes:
        assert len(m.mesh.faces) > 0 and np.isfinite(m.mesh.vertices).all() and m.mesh.area > 0
        assert m.terrain in scene.terrains
    assert np.isfinite(scene.bounds()).all()
    assert scene.voxel_size > 0 and math.isfinite(scene.voxel_size)
    return "scene"


@pytest.fixture(scope="module")
def mesh_dir(tmp_path_factory) -> Path:
    return make_mesh_files(tmp_path_factory.mktemp("meshes"))


@settings(FUZZ, max_examples=250)
@given(data=scene_dicts)
@example(data={**BASE_SCENE, "box": [{"center": [0, 0, 0.1], "size": 10**400}]})
@example(data={**BASE_SCENE, "stairs": [{"origin": [0, 0, 0], "steps": 2, "rise": -(10**400),
                                         "tread": 0.3, "width": 1.0}]})  # fmt: skip
def test_scene_dicts_give_a_scene_or_a_scene_error(mesh_dir, data):
    check_scene_dict(data, mesh_dir)


@settings(FUZZ, max_examples=60)
@given(
    file=st.sampled_from([*MESH_FILES, "missing.obj"]),
    scale=mostly(st.one_of(st.floats(0.01, 3.0), vec(3, 0.01, 3.0)), nasty, 3),
    fill=st.booleans(),
    up=st.sampled_from(["z", "y", "x", "-z", "-y", "-x"]),
)
def test_mesh_files_give_a_scene_or_a_scene_error(mesh_dir, file, scale, fill, up):
    data = {
        "scene": {
            "start": {"position": [0.2, 0.2, 0.5]},
            "goal": {"position": [0.8, 0.8, 0.5]},
        },
        "mesh": [{"file": file, "scale": scale, "fill": fill, "up_axis": up}],
    }
    outcome = check_scene_dict(data, mesh_dir)
    if file not in ("cube.obj", "triangle.obj"):
        assert outcome == "SceneError"


# ================================================================== (b) session edits
_pos_good = st.tuples(st.floats(-1.4, 1.4), st.floats(-0.9, 0.9), st.floats(0.2, 0.35)).map(list)
_pos_wide = st.tuples(st.floats(-3.0, 3.0), st.floats(-2.0, 2.0), st.floats(-1.0, 2.0)).map(list)
positions = mostly(st.one_of(_pos_good, _pos_wide), garbage_vec, 4)
sizes = mostly(
    st.tuples(st.floats(0.01, 0.4), st.floats(0.01, 0.4), st.floats(0.01, 0.4)).map(list),
    st.one_of(
        st.tuples(nasty_numbers, st.floats(0.01, 0.4), st.floats(0.01, 0.4)).map(list), garbage_vec
    ),
    4,
)
yaws = mostly(st.one_of(st.none(), st.floats(-7.0, 7.0)), st.one_of(nasty_numbers, nasty), 4)
ids = mostly(
    st.tuples(st.just("existing"), st.integers(0, 5)),
    st.one_of(st.integers(-3, 10**9), nasty),
    3,
)
indices = mostly(st.one_of(st.none(), st.integers(-5, 10)), nasty, 4)


def _op(name: str, *args: st.SearchStrategy) -> st.SearchStrategy:
    return st.tuples(st.just(name), *args)


operations = st.one_of(
    _op("set_start", positions, yaws),
    _op("set_goal", positions, yaws),
    _op("add_obstacle", positions, sizes, yaws),
    _op("move_obstacle", ids, positions, yaws),
    _op("resize_obstacle", ids, sizes),
    _op("remove_obstacle", ids),
    _op("add_waypoint", positions, indices),
    _op("move_waypoint", ids, positions),
    _op("remove_waypoint", ids),
    _op("undo"),
    _op("redo"),
    _op("clear_obstacles"),
    _op("clear_waypoints"),
    _op("learn", nasty),
    _op("set_weights", nasty, nasty),
    _op("restore", nasty),
)
"""One Session call with generated (often absurd) arguments."""

_WAYPOINT_OPS = ("move_waypoint", "remove_waypoint")
_KNOWN_KINDS = {
    name
    for name, obj in vars(errors).items()
    if isinstance(obj, type) and issubclass(obj, HyperGuiderError)
} | {"PartialPath"}
"""PlanningFailed kinds that are deliberate errors; anything else is a planner crash."""


def _resolve(session: Session, name: str, args: tuple) -> tuple:
    """Replace ("existing", k) by the id of the k-th obstacle (or waypoint) of the session."""
    if args and isinstance(args[0], tuple) and args[0][:1] == ("existing",):
        state = session.state
        items = state.waypoints if name in _WAYPOINT_OPS else state.obstacles
        oid = items[args[0][1] % len(items)][0] if items else 10**6
        args = (oid, *args[1:])
    return args


def check_consistent(state: EditState) -> None:
    ids = [k for k, _ in state.obstacles] + [k for k, _ in state.waypoints]
    assert len(set(ids)) == len(ids), ids
    assert not ids or state.next_id > max(ids)
    assert len(state.obstacles) <= MAX_OBSTACLES
    for _, box in state.obstacles:
        assert all(math.isfinite(v) for v in (*box.center, *box.size, box.yaw))
        assert all(0 < v <= 100 for v in box.size)
    for pose in (state.start, state.goal, *(p for _, p in state.waypoints)):
        assert all(math.isfinite(v) for v in pose.position) and math.isfinite(pose.yaw)


class FuzzSession:
    """The shared session of the edit fuzzing, with the known-good state it returns to."""

    def __init__(self) -> None:
        scene = scene_from_dict(BASE_SCENE, source="<fuzz>", base_dir=None)
        params = LocalPlannerParams(max_requests=15, max_states=2000)
        self.session = Session(scene, autoplan=False, params=params, history_limit=100_000)
        self.good = self.session.state
        self.failures: list[PlanningFailed] = []
        self.session.subscribe(self._on_event)
        self.reference = self._plan_good()
        np.testing.assert_array_equal(self._global_good(), self.reference)

    def _on_event(self, event) -> None:
        if isinstance(event, PlanningFailed):
            self.failures.append(event)

    def _plan_good(self) -> np.ndarray:
        s = self.session
        assert s.state == self.good
        s.reset_weights()
        s.plan()
        assert s.wait(60)
        snap = s.snapshot()
        assert snap.status == "idle", (snap.status, snap.detail)
        result = snap.result
        assert result is not None and result.stats.reached_goal
        return result.global_plan.cells

    def _global_good(self) -> np.ndarray:
        """The good state's global plan alone: its cells tell that the maps (boxes, weights) are
        back as they were, for ~1 % of a whole plan's CPU."""
        s = self.session
        assert s.state == self.good
        s.reset_weights()
        return s.plan_global().cells

    def run(self, ops: list[tuple]) -> list[str]:
        """Apply `ops`, check the session, plan, go back to the good state and plan again;
        returns the outcome of each call ('ok' or the error's class name)."""
        s = self.session
        if s.state != self.good:  # only after a failed example (hypothesis shrinking)
            s.restore(self.good)
        outcomes = []
        for name, *raw in ops:
            args = _resolve(s, name, tuple(raw))
            try:
                if name == "learn":
                    s.learn(*args, wait=False)
                else:
                    getattr(s, name)(*args)
            except HyperGuiderError as exc:
                assert str(exc).strip(), f"{name}{args}: {type(exc).__name__} without a message"
                outcomes.append(type(exc).__name__)
            else:
                outcomes.append("ok")
            check_consistent(s.state)
        self.failures.clear()
        s.plan()
        assert s.wait(60), "planning did not return"
        snap = s.snapshot()
        status, detail = snap.status, snap.detail
        assert status in ("idle", "error"), (status, detail)
        if status == "error":
            assert detail.strip()
        for event in self.failures:
            assert event.kind in _KNOWN_KINDS, f"planner crashed: {event.kind}: {event.message}"
            assert event.message.strip()
        for _ in range(len(ops) * 2 + 2):
            if s.state == self.good:
                break
            assert s.undo(), "the known-good state is no longer reachable by undo"
        assert s.state == self.good
        # The global plan, not a whole one: the whole plan was half of each example's CPU, and
        # test_the_fuzzed_session_still_plans_its_good_state plans it whole after all of them.
        np.testing.assert_array_equal(self._global_good(), self.reference)
        return outcomes


@pytest.fixture(scope="module")
def fuzz_session():
    fs = FuzzSession()
    yield fs
    fs.session.close()


@settings(FUZZ, max_examples=80)
@given(ops=st.lists(operations, min_size=1, max_size=6))
def test_session_edits_succeed_or_raise_clear_errors(fuzz_session, ops):
    fuzz_session.run(ops)


def test_the_fuzzed_session_still_plans_its_good_state(fuzz_session):
    """After every example of the edit fuzzing (each checked the good state's global plan):
    the whole plan, local planner included, reaches the goal along the same cells."""
    np.testing.assert_array_equal(fuzz_session._plan_good(), fuzz_session.reference)


# ================================================================== session files
def make_session_doc(fs: FuzzSession, folder: Path) -> dict:
    """A saved session (obstacle, waypoint, learned weights, a result) as a JSON document; the
    session is back at its good state afterwards."""
    s = fs.session
    s.add_obstacle([0.3, -0.5, 0.15], [0.2, 0.2, 0.3], 0.3)
    s.add_waypoint([0.0, -0.4, 0.28])
    s.plan()
    assert s.wait(60)
    path = folder / "s.json"
    save_session(s, path)
    s.restore(fs.good)
    s.reset_weights()
    return json.loads(path.read_text())


@pytest.fixture(scope="module")
def session_doc(fuzz_session, tmp_path_factory) -> dict:
    return make_session_doc(fuzz_session, tmp_path_factory.mktemp("doc"))


def check_session_bytes(data: bytes, path: Path) -> str:
    """read_session_file gives a consistent SessionFile or a SessionError naming the file, and
    never changes the file; returns 'file' or 'SessionError'."""
    path.write_bytes(data)
    stamp = path.stat().st_mtime_ns
    try:
        file = read_session_file(path)
    except SessionError as exc:
        assert str(path) in str(exc) and len(str(exc)) > len(str(path)) + 5
        outcome = "SessionError"
    else:
        check_consistent(file.state)
        assert file.voxel_size > 0 and file.robot
        outcome = "file"
    assert path.read_bytes() == data and path.stat().st_mtime_ns == stamp
    return outcome


def _corrupt_bytes(text: bytes) -> st.SearchStrategy:
    def apply(edits: list[tuple[int, int, int]]) -> bytes:
        data = bytearray(text)
        for pos, kind, byte in edits:
            pos %= max(len(data), 1)
            if kind == 0:
                data[pos : pos + 1] = bytes([byte])
            elif kind == 1:
                del data[pos:]
            else:
                data.insert(pos, byte)
        return bytes(data)

    edit = st.tuples(st.integers(0, 10**7), st.integers(0, 2), st.integers(0, 255))
    return st.lists(edit, min_size=1, max_size=3).map(apply)


def session_blobs(doc: dict) -> st.SearchStrategy:
    """Session files: the document with a few fields broken or deleted, or its bytes damaged."""
    text = json.dumps(doc).encode()
    return st.one_of(
        mutated(doc, _leaf_paths(doc), junk=json_nasty).map(lambda d: json.dumps(d).encode()),
        _corrupt_bytes(text),
    )


@settings(FUZZ, max_examples=150)
@given(data=st.data())
def test_session_files_load_or_raise_session_error(session_doc, tmp_path_factory, data):
    blob = data.draw(session_blobs(session_doc))
    check_session_bytes(blob, tmp_path_factory.getbasetemp() / "fuzzed-session.json")


# ================================================================== (c) thousands of boxes
def check_thousands(scene, n: int = 2000, seed: int = 3) -> dict[str, float]:
    """`n` small boxes are accepted and planning still returns (a result or a clear error);
    the MAX_OBSTACLES limit is a clear SessionError. Returns timings (s)."""
    with Session(scene, autoplan=False, params=LocalPlannerParams(max_requests=15)) as s:
        rng = np.random.default_rng(seed)
        t0 = time.perf_counter()
        for _ in range(n):
            xy = rng.uniform([-1.45, -0.95], [1.45, 0.95])
            s.add_obstacle([xy[0], xy[1], 0.02], [0.02, 0.02, 0.02], float(rng.uniform(0, 3)))
        add_s = time.perf_counter() - t0
        assert len(s.state.obstacles) == n
        check_consistent(s.state)
        t0 = time.perf_counter()
        s.plan()
        assert s.wait(600), f"planning with {n} boxes did not return"
        plan_s = time.perf_counter() - t0
        snap = s.snapshot()
        status, detail = snap.status, snap.detail
        assert status == "idle" or (status == "error" and detail), (status, detail)
        # Up to one below the limit in one restore (3000 more session edits cost ~5-12 s of
        # CPU, each one's journal delta O(boxes)), then the last box the session accepts.
        full, last = s.state, make_box([1.4, 0.9, 1.0], [0.01, 0.01, 0.01], 0.0)
        while len(full.obstacles) < MAX_OBSTACLES - 1:
            full = full.with_obstacle(last)[0]
        s.restore(full)
        s.add_obstacle([1.4, 0.9, 1.0], [0.01, 0.01, 0.01])
        with pytest.raises(SessionError, match=f"at most {MAX_OBSTACLES}"):
            s.add_obstacle([1.4, 0.9, 1.0], [0.01, 0.01, 0.01])
        assert len(s.state.obstacles) == MAX_OBSTACLES
        s.clear_obstacles()
        s.plan()
        assert (
            s.wait(60) and s.snapshot().status == "idle" and s.snapshot().result.stats.reached_goal
        )
    return {"add_s": add_s, "plan_s": plan_s}


@pytest.mark.timeout(900)  # planning with 2000 boxes may take up to 600 s (s.wait below)
def test_thousands_of_obstacles(fuzz_session):
    """2000 small boxes are accepted and planning still returns (a result or a clear error);
    how long it takes is measured in benchmarks/soak_fuzz.py, not asserted here."""
    times = check_thousands(fuzz_session.session.scene)
    assert set(times) == {"add_s", "plan_s"}
