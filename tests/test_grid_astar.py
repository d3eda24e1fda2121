"""grid_astar against scipy's Dijkstra on the same weighted directed graph, plus its contract:
valid paths, positional weights steering, weight-map objects, errors, partial and cancel."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from hyperguider.errors import InvalidPoseError, NoPathError, PlanningCancelled, PlanningError
from hyperguider.mapping.actions import ACTION_LENGTHS, ACTIONS, action_index
from hyperguider.planning.grid_astar import GridPath, grid_astar


def reference_graph(traversable: np.ndarray, action_weights: dict) -> csr_matrix:
    """CSR over all cells (flat index) with an edge per allowed move, weight ‖a‖ + f̂."""
    shape = np.array(traversable.shape)
    cells = np.argwhere(traversable)
    rows, cols, vals = [], [], []
    for d, length in zip(ACTIONS, ACTION_LENGTHS, strict=True):
        nbr = cells + d
        ok = np.all((nbr >= 0) & (nbr < shape), axis=1)
        src, dst = cells[ok], nbr[ok]
        ok = traversable[tuple(dst.T)]
        src, dst = src[ok], dst[ok]
        w = np.full(len(src), float(length))
        for n, s in enumerate(map(tuple, src)):
            w[n] += action_weights.get((s, tuple(int(v) for v in d)), 0.0)
        rows.append(np.ravel_multi_index(tuple(src.T), traversable.shape))
        cols.append(np.ravel_multi_index(tuple(dst.T), traversable.shape))
        vals.append(w)
    n = traversable.size
    return csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    )


def path_cost(path: GridPath, action_weights: dict) -> float:
    cost = 0.0
    for u, v in zip(path.cells[:-1], path.cells[1:], strict=True):
        d = tuple(int(x) for x in v - u)
        cost += float(ACTION_LENGTHS[action_index(d)])
        cost += action_weights.get((tuple(int(x) for x in u), d), 0.0)
    return cost


def assert_valid(path: GridPath, traversable: np.ndarray, start, goal, action_weights) -> None:
    cells = path.cells
    assert cells.dtype == np.int64 and cells.ndim == 2 and cells.shape[1] == 3
    assert tuple(cells[0]) == tuple(start)
    if not path.partial:
        assert tuple(cells[-1]) == tuple(goal)
    assert traversable[tuple(cells.T)].all()
    steps = np.abs(np.diff(cells, axis=0))
    assert (steps.max(axis=1, initial=1) == 1).all()
    assert len({tuple(c) for c in cells}) == len(cells)
    assert path.cost == pytest.approx(path_cost(path, action_weights), rel=1e-12, abs=1e-12)


def random_action_weights(rng, traversable, count) -> dict:
    cells = np.argwhere(traversable)
    weights = {}
    for _ in range(count):
        c = tuple(int(v) for v in cells[rng.integers(len(cells))])
        d = tuple(int(v) for v in ACTIONS[rng.integers(26)])
        weights[(c, d)] = float(rng.choice([rng.uniform(0, 3), rng.uniform(5, 50)]))
    return weights


CASES = [
    (seed, shape, density)
    for seed, (shape, density) in enumerate(
        [
            (shape, density)
            for shape in [(12, 9, 5), (7, 7, 7), (20, 6, 3), (1, 15, 11), (4, 4, 4)]
            for density in (0.35, 0.55, 0.8, 1.0)
        ]
    )
]


@pytest.mark.parametrize(("seed", "shape", "density"), CASES)
def test_cost_equals_dijkstra_on_random_grids(seed, shape, density):
    rng = np.random.default_rng(seed)
    traversable = rng.random(shape) < density
    if traversable.sum() < 2:
        traversable.flat[[0, -1]] = True
    cells = np.argwhere(traversable)
    weights = random_action_weights(rng, traversable, count=int(traversable.sum()) // 2)
    graph = reference_graph(traversable, weights)
    for _ in range(6):
        start, goal = (tuple(int(v) for v in cells[rng.integers(len(cells))]) for _ in range(2))
        ref = dijkstra(graph, indices=np.ravel_multi_index(start, shape))
        expected = ref[np.ravel_multi_index(goal, shape)]
        if np.isinf(expected):
            with pytest.raises(NoPathError):
                grid_astar(traversable, start, goal, action_weights=weights)
            continue
        path = grid_astar(traversable, start, goal, action_weights=weights)
        assert not path.partial
        assert path.cost == pytest.approx(expected, rel=1e-9)
        assert_valid(path, traversable, start, goal, weights)
        assert 1 <= path.expansions <= traversable.sum()


def test_unreachable_goal_raises_no_path():
    traversable = np.ones((6, 6, 6), dtype=bool)
    traversable[3] = False
    with pytest.raises(NoPathError, match="unreachable"):
        grid_astar(traversable, (0, 0, 0), (5, 5, 5))


def test_open_grid_cost_is_3d_octile_distance():
    traversable = np.ones((30, 20, 10), dtype=bool)
    path = grid_astar(traversable, (0, 0, 0), (29, 12, 5))
    # 5 diagonal-3 moves, 7 diagonal-2 moves, 17 straight moves.
    assert path.cost == pytest.approx(5 * np.sqrt(3) + 7 * np.sqrt(2) + 17)
    assert len(path.cells) == 30
    assert_valid(path, traversable, (0, 0, 0), (29, 12, 5), {})


def test_start_equals_goal_is_a_single_cell():
    traversable = np.ones((3, 3, 3), dtype=bool)
    path = grid_astar(traversable, (1, 2, 0), (1, 2, 0))
    assert path.cells.tolist() == [[1, 2, 0]]
    assert path.cost == 0.0
    assert not path.partial


def test_action_weight_diverts_the_path():
    traversable = np.zeros((5, 3, 1), dtype=bool)
    traversable[:, :, 0] = True
    start, goal = (0, 1, 0), (4, 1, 0)
    assert grid_astar(traversable, start, goal).cost == pytest.approx(4.0)
    weights = {((1, 1, 0), (1, 0, 0)): 10.0}
    path = grid_astar(traversable, start, goal, action_weights=weights)
    assert path.cost == pytest.approx(2 + 2 * np.sqrt(2))
    moves = path.cells[1:] - path.cells[:-1]
    steps = list(zip(map(tuple, path.cells[:-1]), map(tuple, moves), strict=True))
    assert ((1, 1, 0), (1, 0, 0)) not in steps


def test_positional_weight_steers_the_path_around_a_cell():
    traversable = np.ones((5, 3, 1), dtype=bool)
    start, goal = (0, 1, 0), (4, 1, 0)
    plain = grid_astar(traversable, start, goal)
    assert (2, 1, 0) in map(tuple, plain.cells)
    steered = grid_astar(traversable, start, goal, position_weights={(2, 1, 0): 100.0})
    assert (2, 1, 0) not in map(tuple, steered.cells)
    assert_valid(steered, traversable, start, goal, {})
    assert steered.cost > plain.cost
    # Positional weights are heuristic terms, not edge costs: the reported cost is the path's.
    assert steered.cost == pytest.approx(path_cost(steered, {}))


def test_positional_weight_cannot_block_the_only_way():
    traversable = np.zeros((5, 3, 1), dtype=bool)
    traversable[:, 1, 0] = True
    path = grid_astar(traversable, (0, 1, 0), (4, 1, 0), position_weights={(2, 1, 0): 1e6})
    assert path.cells.tolist() == [[i, 1, 0] for i in range(5)]
    assert path.cost == pytest.approx(4.0)


class _PositionMap:
    def __init__(self, mapping):
        self.mapping = mapping

    def to_arrays(self):
        keys = np.array(list(self.mapping), dtype=np.int32).reshape(-1, 3)
        return keys, np.array(list(self.mapping.values()), dtype=np.float64)


class _ActionMap:
    def __init__(self, mapping):
        self.mapping = mapping

    def to_arrays(self):
        keys = np.array([(*c, action_index(d)) for c, d in self.mapping], dtype=np.int32).reshape(
            -1, 4
        )
        return keys, np.array(list(self.mapping.values()), dtype=np.float64)


def test_mappings_and_weight_map_objects_give_identical_results():
    rng = np.random.default_rng(7)
    traversable = rng.random((12, 9, 5)) < 0.7
    cells = np.argwhere(traversable)
    start, goal = tuple(cells[0]), tuple(cells[-1])
    actions = random_action_weights(rng, traversable, 60)
    positions = {tuple(int(v) for v in c): float(rng.uniform(0, 4)) for c in cells[::5]}
    a = grid_astar(traversable, start, goal, action_weights=actions, position_weights=positions)
    b = grid_astar(
        traversable,
        start,
        goal,
        action_weights=_ActionMap(actions),
        position_weights=_PositionMap(positions),
    )
    assert np.array_equal(a.cells, b.cells)
    assert a.cost == b.cost and a.expansions == b.expansions
    assert_valid(a, traversable, start, goal, actions)
    empty = grid_astar(traversable, start, goal, action_weights=_ActionMap({}), position_weights={})
    plain = grid_astar(traversable, start, goal)
    assert np.array_equal(empty.cells, plain.cells) and empty.cost == plain.cost


def test_weights_outside_the_grid_are_ignored():
    traversable = np.ones((4, 4, 4), dtype=bool)
    plain = grid_astar(traversable, (0, 0, 0), (3, 3, 3))
    weighted = grid_astar(
        traversable,
        (0, 0, 0),
        (3, 3, 3),
        action_weights={((9, 0, 0), (1, 1, 1)): 5.0, ((-1, 0, 0), (1, 0, 0)): 5.0},
        position_weights={(4, 4, 4): 50.0, (0, -1, 2): 3.0},
    )
    assert np.array_equal(plain.cells, weighted.cells) and plain.cost == weighted.cost


@pytest.mark.parametrize(
    ("start", "goal", "match"),
    [
        ((5, 0, 0), (1, 1, 1), r"start \(5, 0, 0\) is outside the grid of shape \(5, 4, 3\)"),
        ((0, 0, 0), (0, -1, 0), r"goal \(0, -1, 0\) is outside"),
        ((2, 2, 2), (1, 1, 1), r"start \(2, 2, 2\) is not a traversable cell"),
        ((0, 0, 0), (2, 2, 2), r"goal \(2, 2, 2\) is not a traversable"),
        ((0, 0), (1, 1, 1), "start must be three integers"),
        ((0, 0, 0), (1.0, 1.0, 1.0), "goal must be three integers"),
    ],
)
def test_bad_start_or_goal_is_an_invalid_pose(start, goal, match):
    traversable = np.ones((5, 4, 3), dtype=bool)
    traversable[2, 2, 2] = False
    with pytest.raises(InvalidPoseError, match=match):
        grid_astar(traversable, start, goal)


def test_malformed_inputs_are_planning_errors():
    ok = np.ones((3, 3, 3), dtype=bool)
    with pytest.raises(PlanningError, match="3D"):
        grid_astar(np.ones((3, 3), dtype=bool), (0, 0, 0), (1, 1, 1))
    with pytest.raises(PlanningError, match="dtype bool"):
        grid_astar(np.ones((3, 3, 3), dtype=np.uint8), (0, 0, 0), (1, 1, 1))
    with pytest.raises(PlanningError, match="numpy bool array"):
        grid_astar([[[True]]], (0, 0, 0), (0, 0, 0))
    with pytest.raises(PlanningError, match="finite and >= 0"):
        grid_astar(ok, (0, 0, 0), (2, 2, 2), position_weights={(1, 1, 1): -1.0})
    with pytest.raises(PlanningError, match="finite and >= 0"):
        grid_astar(ok, (0, 0, 0), (2, 2, 2), action_weights={((1, 1, 1), (0, 0, 1)): np.nan})
    with pytest.raises(PlanningError, match="finite and >= 0"):
        grid_astar(ok, (0, 0, 0), (2, 2, 2), position_weights=_PositionMap({(0, 1, 0): np.inf}))
    with pytest.raises(PlanningError, match="neighbour move"):
        grid_astar(ok, (0, 0, 0), (2, 2, 2), action_weights={((1, 1, 1), (0, 2, 0)): 1.0})
    with pytest.raises(PlanningError, match="mapping or a weight map"):
        grid_astar(ok, (0, 0, 0), (2, 2, 2), position_weights=[1.0, 2.0])
    with pytest.raises(PlanningError, match="max_expansions"):
        grid_astar(ok, (0, 0, 0), (2, 2, 2), max_expansions=0)
    with pytest.raises(PlanningError, match="cancel"):
        grid_astar(ok, (0, 0, 0), (2, 2, 2), cancel=np.zeros(2, dtype=np.uint8))


def test_max_expansions_returns_the_best_partial_path():
    traversable = np.ones((40, 40, 3), dtype=bool)
    traversable[20, :39, :] = False  # a wall with a gap at j = 39
    start, goal = (0, 0, 1), (39, 0, 1)
    full = grid_astar(traversable, start, goal)
    assert not full.partial
    part = grid_astar(traversable, start, goal, max_expansions=50)
    assert part.partial and part.expansions == 50
    assert_valid(part, traversable, start, goal, {})
    end = part.cells[-1]
    assert tuple(end) != goal
    # It got closer to the goal than the start is.
    assert np.linalg.norm(end - goal) < np.linalg.norm(np.subtract(start, goal))
    again = grid_astar(traversable, start, goal, max_expansions=full.expansions)
    assert not again.partial and again.cost == full.cost


def test_cancel_flag_set_before_the_search_stops_it():
    traversable = np.ones((8, 8, 8), dtype=bool)
    with pytest.raises(PlanningCancelled, match="cancelled"):
        grid_astar(traversable, (0, 0, 0), (7, 7, 7), cancel=np.ones(1, dtype=np.int8))
    path = grid_astar(traversable, (0, 0, 0), (7, 7, 7), cancel=np.zeros(1, dtype=np.int8))
    assert path.cost == pytest.approx(7 * np.sqrt(3))
    assert issubclass(PlanningCancelled, PlanningError)


def test_cancel_flag_set_from_another_thread_stops_a_running_search():
    traversable = np.ones((110, 110, 110), dtype=bool)
    traversable[-1, -1, -2] = traversable[-1, -2, -1] = traversable[-2, -1, -1] = False
    traversable[-2, -2, -1] = traversable[-2, -1, -2] = traversable[-1, -2, -2] = False
    traversable[-2, -2, -2] = False  # the goal corner is walled in: a full flood without cancel
    grid_astar(np.ones((2, 2, 2), dtype=bool), (0, 0, 0), (1, 1, 1))  # compile / load first
    flag = np.zeros(1, dtype=np.uint8)
    outcome = []

    def work():
        try:
            grid_astar(traversable, (0, 0, 0), (109, 109, 109), cancel=flag)
            outcome.append("finished")
        except PlanningCancelled as e:
            outcome.append(e)
        except NoPathError:
            outcome.append("no path")

    # No sleep: the flag is set while the flood runs (or, on a slow start, before it begins);
    # either way the search must stop with PlanningCancelled, so the test has no race.
    thread = threading.Thread(target=work)
    thread.start()
    flag[0] = 1
    thread.join(timeout=30)
    assert len(outcome) == 1 and isinstance(outcome[0], PlanningCancelled), outcome


def test_the_project_weight_maps_are_accepted():
    weights = pytest.importorskip("hyperguider.mapping.weights")
    rng = np.random.default_rng(11)
    traversable = rng.random((12, 9, 5)) < 0.75
    cells = np.argwhere(traversable)
    start, goal = tuple(cells[0]), tuple(cells[-1])
    actions = random_action_weights(rng, traversable, 80)
    positions = {tuple(int(v) for v in c): float(rng.uniform(0, 4)) for c in cells[::4]}
    aw, pw = weights.ActionWeights(), weights.PositionWeights()
    for (c, d), w in actions.items():
        aw.set((*c, action_index(d)), w)
    for c, w in positions.items():
        pw.set(c, w)
    a = grid_astar(traversable, start, goal, action_weights=actions, position_weights=positions)
    b = grid_astar(traversable, start, goal, action_weights=aw, position_weights=pw)
    assert np.array_equal(a.cells, b.cells) and a.cost == b.cost


def test_malformed_weight_keys_and_values_are_named():
    ok = np.ones((3, 3, 3), dtype=bool)
    with pytest.raises(PlanningError, match=r"key \(1, 1\) is not \(i, j, k\)"):
        grid_astar(ok, (0, 0, 0), (2, 2, 2), position_weights={(0, 0, 0): 1.0, (1, 1): 2.0})
    with pytest.raises(PlanningError, match="of integers"):
        grid_astar(ok, (0, 0, 0), (2, 2, 2), position_weights={(0.5, 0, 0): 1.0})
    with pytest.raises(PlanningError, match=r"action_weights key \(\(1, 1, 1\), 3\)"):
        grid_astar(ok, (0, 0, 0), (2, 2, 2), action_weights={((1, 1, 1), 3): 1.0})
    with pytest.raises(PlanningError, match="not one of the 26 neighbour moves"):
        grid_astar(ok, (0, 0, 0), (2, 2, 2), action_weights={((1, 1, 1), (0, 0, 0)): 1.0})
    with pytest.raises(PlanningError, match="is not a number"):
        grid_astar(ok, (0, 0, 0), (2, 2, 2), position_weights={(1, 1, 1): "heavy"})
    with pytest.raises(PlanningError, match="action index must be in 0..25"):
        grid_astar(ok, (0, 0, 0), (2, 2, 2), action_weights=_RawArrays([[1, 1, 1, 26]], [1.0]))
    with pytest.raises(PlanningError, match=r"keys \(N, 3\) and values \(N,\)"):
        grid_astar(ok, (0, 0, 0), (2, 2, 2), position_weights=_RawArrays([[1, 1, 1]], [1.0, 2]))


class _RawArrays:
    def __init__(self, keys, values):
        self.keys, self.values = np.array(keys), np.array(values, dtype=float)

    def to_arrays(self):
        return self.keys, self.values


def test_non_contiguous_grids_are_searched_like_copies():
    rng = np.random.default_rng(3)
    base = rng.random((9, 12, 7)) < 0.7
    view = base.transpose(2, 0, 1)[:, ::-1]
    cells = np.argwhere(view)
    start, goal = tuple(cells[0]), tuple(cells[-1])
    try:
        expected = grid_astar(np.ascontiguousarray(view), start, goal)
    except NoPathError:
        with pytest.raises(NoPathError):
            grid_astar(view, start, goal)
        return
    got = grid_astar(view, start, goal)
    assert np.array_equal(got.cells, expected.cells) and got.cost == expected.cost


def test_benchmark_peers_agree_on_a_small_graph(monkeypatch):
    import importlib.util
    import sys
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_astar.py"
    spec = importlib.util.spec_from_file_location("bench_astar", path)
    bench = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "bench_astar", bench)  # dataclasses look their module up
    spec.loader.exec_module(bench)
    rng = np.random.default_rng(5)
    traversable = np.ones((14, 10, 4), dtype=bool)
    traversable[7, :8, :] = False
    weights = random_action_weights(rng, traversable, 100)
    graph = bench.BenchGraph("small", traversable, (0, 0, 0), (13, 0, 3), weights)
    ours = grid_astar(traversable, graph.start, graph.goal, action_weights=weights)
    edges = bench.edge_list(graph)
    assert bench.time_scipy(graph, edges)[0] == pytest.approx(ours.cost, rel=1e-9)
    assert bench.time_networkx(graph, edges)[0] == pytest.approx(ours.cost, rel=1e-9)


def _oracle_case(seed: int, shape, density: float, *, positional: bool = False):
    """A random grid with action weights, a start and goal and Dijkstra's cost (inf if none)."""
    rng = np.random.default_rng(seed)
    traversable = rng.random(shape) < density
    traversable.flat[[0, -1]] = True
    cells = np.argwhere(traversable)
    weights = random_action_weights(rng, traversable, count=len(cells) // 3)
    start, goal = (tuple(int(v) for v in cells[rng.integers(len(cells))]) for _ in range(2))
    dist = dijkstra(
        reference_graph(traversable, weights), indices=np.ravel_multi_index(start, shape)
    )
    positions = None
    if positional:
        positions = {tuple(int(v) for v in c): float(rng.uniform(0, 3)) for c in cells[::3]}
    return traversable, start, goal, weights, positions, dist[np.ravel_multi_index(goal, shape)]


def _check_against_oracle(case) -> None:
    traversable, start, goal, weights, positions, expected = case
    if np.isinf(expected):
        with pytest.raises(NoPathError):
            grid_astar(traversable, start, goal, action_weights=weights)
        return
    path = grid_astar(traversable, start, goal, action_weights=weights)
    assert path.cost == pytest.approx(expected, rel=1e-9)
    assert_valid(path, traversable, start, goal, weights)
    if positions is not None:  # steered, not optimal, but a valid path with its true cost
        steered = grid_astar(
            traversable, start, goal, action_weights=weights, position_weights=positions
        )
        assert steered.cost >= expected - 1e-9
        assert_valid(steered, traversable, start, goal, weights)


# Shapes that grow, shrink below a quarter (buffers reallocated) and repeat (buffers reused).
_SEQUENCE = [
    (shape, density)
    for shape, density in [
        ((12, 9, 5), 0.6),
        ((12, 9, 5), 0.8),
        ((30, 20, 6), 0.7),
        ((3, 3, 3), 0.9),
        ((30, 20, 6), 0.55),
        ((1, 15, 11), 0.8),
        ((12, 9, 5), 0.7),
    ]
]


def test_repeated_calls_in_one_thread_do_not_see_stale_state():
    # Per-thread buffers are reused across calls without clearing: a search must not see the
    # cells, costs or heap of the one before, whatever it was (other grid, weights, outcome).
    cases = [
        _oracle_case(100 + n, shape, density, positional=n % 2 == 0)
        for n, (shape, density) in enumerate(_SEQUENCE)
    ]
    blocked = np.ones((6, 6, 6), dtype=bool)
    blocked[3] = False
    big = np.ones((40, 40, 3), dtype=bool)
    for round_ in range(2):
        for case in cases:
            _check_against_oracle(case)
            # Leave the buffers dirty in every way before the next case.
            with pytest.raises(NoPathError):
                grid_astar(blocked, (0, 0, 0), (5, 5, 5))
            part = grid_astar(big, (0, 0, 1), (39, 39, 1), max_expansions=7 + round_)
            assert part.partial and part.expansions == 7 + round_
            with pytest.raises(PlanningCancelled):
                grid_astar(big, (0, 0, 0), (39, 39, 2), cancel=np.ones(1, dtype=np.uint8))


def test_concurrent_calls_from_two_threads_match_dijkstra():
    # Larger grids and pre-converted weights keep the threads inside the GIL-free kernel most
    # of the time, so their searches overlap (shared buffers would corrupt each other).
    shapes = [((40, 30, 8), 0.85), ((36, 34, 8), 0.8), ((30, 20, 6), 0.7), ((12, 9, 5), 0.6)]
    cases = []
    for n, (shape, density) in enumerate(shapes):
        traversable, start, goal, weights, _, expected = _oracle_case(200 + n, shape, density)
        keys = [(*c, action_index(d)) for c, d in weights]
        raw = _RawArrays(keys, list(weights.values()))
        cases.append((traversable, start, goal, raw, weights, expected))
    grid_astar(np.ones((2, 2, 2), dtype=bool), (0, 0, 0), (1, 1, 1))  # compile / load first
    barrier = threading.Barrier(2)
    failures: list[BaseException] = []

    def work(order):
        try:
            barrier.wait(timeout=10)
            for _ in range(12):
                for n in order:
                    traversable, start, goal, raw, _, expected = cases[n]
                    if np.isinf(expected):
                        with pytest.raises(NoPathError):
                            grid_astar(traversable, start, goal, action_weights=raw)
                        continue
                    path = grid_astar(traversable, start, goal, action_weights=raw)
                    assert path.cost == pytest.approx(expected, rel=1e-9), n
                    assert tuple(path.cells[0]) == start and tuple(path.cells[-1]) == goal
                    assert np.abs(np.diff(path.cells, axis=0)).max(initial=1) == 1
                    assert traversable[tuple(path.cells.T)].all()
        except BaseException as e:  # reported by the main thread
            failures.append(e)

    threads = [
        threading.Thread(target=work, args=([0, 1, 2, 3],), daemon=True),
        threading.Thread(target=work, args=([1, 0, 3, 2],), daemon=True),
    ]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=60)
    assert not any(thread.is_alive() for thread in threads)  # daemons: a hang fails, not blocks
    assert not failures, failures
    for traversable, start, goal, _, weights, expected in cases:  # the full check, once
        _check_against_oracle((traversable, start, goal, weights, None, expected))


def _in_fresh_thread(fn):
    """Run `fn` in a new thread (so it gets new per-thread buffers) and return its result."""
    out = []
    thread = threading.Thread(target=lambda: out.append(fn()), daemon=True)
    thread.start()
    thread.join(timeout=60)
    assert len(out) == 1
    return out[0]


def test_heap_growth_and_generation_wrap_keep_results(monkeypatch):
    import importlib

    module = importlib.import_module("hyperguider.planning.grid_astar")
    traversable = np.ones((30, 20, 10), dtype=bool)
    traversable[15, :19, :] = False
    start, goal = (0, 0, 0), (29, 0, 9)
    expected = grid_astar(traversable, start, goal)
    case = _oracle_case(300, (20, 14, 6), 0.7)

    def run():
        bufs = []
        results = []
        for _ in range(5):
            results.append(grid_astar(traversable, start, goal))
            bufs.append((module._local.bufs.gen, len(module._local.bufs.heap)))
            _check_against_oracle(case)
        return results, bufs

    monkeypatch.setattr(module, "_HEAP_START", 1)  # the kernel must grow it many times
    monkeypatch.setattr(module, "_MAX_GEN", 3)  # and the stamps wrap around twice
    results, bufs = _in_fresh_thread(run)
    for got in results:
        assert np.array_equal(got.cells, expected.cells)
        assert got.cost == expected.cost and got.expansions == expected.expansions
    assert all(length > 3 * 26 for _, length in bufs)
    assert max(gen for gen, _ in bufs) <= 3


def test_duplicate_positional_keys_add_up():
    # Positional weights on the same cell add up (a prior plus a learned weight); this holds
    # for both mappings merged by the caller and raw to_arrays() output with repeated keys.
    traversable = np.ones((5, 3, 1), dtype=bool)
    start, goal = (0, 1, 0), (4, 1, 0)
    twice = _RawArrays([[2, 1, 0], [1, 0, 0], [2, 1, 0]], [60.0, 0.5, 40.0])
    once = {(2, 1, 0): 100.0, (1, 0, 0): 0.5}
    a = grid_astar(traversable, start, goal, position_weights=twice)
    b = grid_astar(traversable, start, goal, position_weights=once)
    assert np.array_equal(a.cells, b.cells) and a.expansions == b.expansions
    assert (2, 1, 0) not in map(tuple, a.cells)


@pytest.mark.parametrize("seed", range(12))
def test_positional_weights_as_costs_are_exact(seed):
    """With `position_in_cost` a positional weight is the cost of entering its cell: A* then
    equals Dijkstra on the graph whose every edge into a cell carries that cell's weight."""
    rng = np.random.default_rng(100 + seed)
    shape = (9, 8, 4)
    traversable = rng.random(shape) < 0.75
    traversable.flat[[0, -1]] = True
    cells = np.argwhere(traversable)
    weights = random_action_weights(rng, traversable, count=len(cells) // 3)
    positions = {tuple(int(v) for v in c): float(rng.uniform(0, 4)) for c in cells[::2]}
    folded = dict(weights)
    for c, w in positions.items():
        for d in ACTIONS:
            n = tuple(int(v) for v in np.subtract(c, d))
            if all(0 <= n[k] < shape[k] for k in range(3)) and traversable[n]:
                key = (n, tuple(int(v) for v in d))
                folded[key] = folded.get(key, 0.0) + w
    start, goal = (tuple(int(v) for v in cells[rng.integers(len(cells))]) for _ in range(2))
    ref = dijkstra(reference_graph(traversable, folded), indices=np.ravel_multi_index(start, shape))
    expected = ref[np.ravel_multi_index(goal, shape)]
    if np.isinf(expected):
        return
    path = grid_astar(
        traversable, start, goal, action_weights=weights, position_weights=positions,
        position_in_cost=True,
    )  # fmt: skip
    assert path.cost == pytest.approx(expected, rel=1e-9)


# Seeds 151, 191, 248, 253 and 275 are cases where A* without reopening returns a costlier path.
@pytest.mark.parametrize("seed", [*range(8), 151, 191, 248, 253, 275])
def test_an_admissible_but_inconsistent_heuristic_still_finds_the_optimum(seed):
    """Positional weights in the heuristic (eq. 1) make it inconsistent: a cell can be closed
    before its cheapest way is seen. Reopening it keeps A* optimal while h stays admissible
    (here each cell's weight is a random fraction of its true cost-to-go above the straight
    line)."""
    rng = np.random.default_rng(200 + seed)
    shape = (10, 8, 3)
    traversable = rng.random(shape) < 0.7
    traversable.flat[[0, -1]] = True
    cells = np.argwhere(traversable)
    weights = random_action_weights(rng, traversable, count=len(cells))
    start, goal = (tuple(int(v) for v in cells[rng.integers(len(cells))]) for _ in range(2))
    graph = reference_graph(traversable, weights)
    expected = dijkstra(graph, indices=np.ravel_multi_index(start, shape))[
        np.ravel_multi_index(goal, shape)
    ]
    if np.isinf(expected):
        return
    to_goal = dijkstra(graph.T, indices=np.ravel_multi_index(goal, shape))
    positions = {}
    for c in cells:
        h_star = to_goal[np.ravel_multi_index(c, shape)]
        slack = h_star - float(np.linalg.norm(np.subtract(goal, c)))
        if np.isfinite(h_star) and slack > 0:
            positions[tuple(int(v) for v in c)] = float(rng.uniform(0, 1) * slack)
    path = grid_astar(traversable, start, goal, action_weights=weights, position_weights=positions)
    assert path.cost == pytest.approx(expected, rel=1e-9)
