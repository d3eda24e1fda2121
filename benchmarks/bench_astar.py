"""Benchmark: `grid_astar` against networkx's A* (and scipy's C Dijkstra) on a standable graph.

Run: `PYTHONPATH=. python3 benchmarks/bench_astar.py [--source auto|stairs10|synthetic]`.

The graph is the set of standable cells of a staircase scene at 2.5 cm with the 26 neighbour
moves, edge cost ‖a‖ + action weight (sparse, seeded). `auto` uses the built-in `stairs10`
scene when the scene loader is available and falls back to a deterministic synthetic staircase
otherwise (and says so). All three planners must agree on the cost (1e-9 relative). Prints a
markdown table with times, expansions/s, ratios, memory and the machine.
"""

from __future__ import annotations

import argparse
import datetime
import math
import os
import platform
import resource
import sys
import time
import tracemalloc
from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from hyperguider.mapping.actions import ACTION_LENGTHS, ACTIONS
from hyperguider.planning.grid_astar import GridPath, grid_astar

VOXEL = 0.025
_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_ACTION_OF = {tuple(int(v) for v in d): a for a, d in enumerate(ACTIONS)}


@dataclass(frozen=True)
class BenchGraph:
    """What every planner in the benchmark searches."""

    name: str
    traversable: np.ndarray
    start: tuple[int, int, int]
    goal: tuple[int, int, int]
    action_weights: dict


def synthetic_staircase(voxel: float = VOXEL) -> tuple[np.ndarray, float]:
    """Occupancy of a 6 m × 2 m hall: floor, 10 steps (0.12 m rise, 0.30 m tread) up to a
    landing, side walls, a table (a slab to walk under and on) and a few crates. Deterministic."""

    def c(metres: float) -> int:
        return int(round(metres / voxel))

    nx, ny, nz = c(6.0), c(2.0), c(2.4)
    occ = np.zeros((nx, ny, nz), dtype=bool)
    occ[:, :, : c(0.05)] = True  # floor
    occ[:, : c(0.05), :] = occ[:, -c(0.05) :, :] = True  # side walls
    x0 = c(1.6)
    for step in range(10):
        top = c(0.05 + 0.12 * (step + 1))
        occ[x0 + c(0.30) * step :, :, :top] = True  # each step continues to the landing
    occ[c(0.3) : c(1.1), c(1.0) : c(1.8), c(0.70) : c(0.75)] = True  # table top
    for x, y in ((0.5, 0.4), (1.2, 0.7), (0.8, 1.5)):  # crates
        occ[c(x) : c(x + 0.2), c(y) : c(y + 0.2), : c(0.35)] = True
    occ[c(5.2) : c(5.5), c(0.3) : c(0.6), : c(2.1)] = True  # a box on the landing
    return occ, voxel


def standable_band(occ: np.ndarray, voxel: float) -> np.ndarray:
    """Free cells 0.20–0.34 m above a supporting top face with 0.10 m free above (a stand-in
    for `standable_cells` when that module is missing; no body-radius test)."""
    k = np.arange(occ.shape[2])
    below = np.maximum.accumulate(np.where(occ, k, -1), axis=2)
    height = (k - below - 0.5) * voxel
    ok = (below >= 0) & ~occ & (height >= 0.20 - 1e-9) & (height <= 0.34 + 1e-9)
    above = int(math.ceil(0.5 + 0.10 / voxel)) - 1
    for d in range(1, above + 1):
        ok[:, :, :-d] &= ~occ[:, :, d:]
    return ok


def _standable(occ: np.ndarray, voxel: float, origin=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, str]:
    try:
        from hyperguider.mapping.grid import GridSpec
        from hyperguider.mapping.standable import Standability, standable_cells
    except ImportError as e:
        return standable_band(occ, voxel), f"own standable band ({e})"
    spec = GridSpec(tuple(origin), voxel, occ.shape)
    params = Standability(h_min=0.20, h_max=0.34, clearance=0.10, body_radius=0.10)
    return standable_cells(occ, spec, params), "standable_cells"


def _scene_occupancy(name: str) -> tuple[np.ndarray, float, tuple, tuple]:
    """Voxelize a built-in scene at 2.5 cm with headroom above its geometry; also returns the
    scene's start and goal trunk positions (world)."""
    from hyperguider.mapping import GridSpec, voxelize_meshes
    from hyperguider.scene import load_scene

    scene = load_scene(name)
    lower, upper = scene.bounds()
    spec = GridSpec.covering(lower, upper + np.array([0.0, 0.0, 0.6]), VOXEL)
    grid = voxelize_meshes(
        [m.mesh for m in scene.meshes], VOXEL, fill=[m.fill for m in scene.meshes], spec=spec
    )
    ends = tuple(spec.world_to_index(np.asarray(p.position)) for p in (scene.start, scene.goal))
    return grid.occupied, spec.voxel_size, spec.origin, ends


def build_graph(source: str = "auto", weight_fraction: float = 0.02) -> BenchGraph:
    """The benchmark graph from `source` ('stairs10', 'synthetic' or 'auto' = stairs10 if the
    scene loader works, else synthetic). Start and goal: the cells of the largest connected
    component nearest the scene's start and goal poses (synthetic: nearest its two ends along x,
    bottom and top of the stairs)."""
    note = ""
    ends = None
    if source in ("auto", "stairs10"):
        try:
            occ, voxel, origin, ends = _scene_occupancy("stairs10")
            name = "stairs10"
        except Exception as e:  # the scene package is written in parallel; fall back
            if source == "stairs10":
                raise
            note = f" (stairs10 unavailable: {type(e).__name__}: {e}; using synthetic)"
            source = "synthetic"
    if source == "synthetic":
        occ, voxel = synthetic_staircase()
        origin = (0.0, 0.0, 0.0)
        name = "synthetic staircase"
    traversable, how = _standable(occ, voxel, origin)
    labels, n = ndimage.label(traversable, structure=np.ones((3, 3, 3), dtype=bool))
    if n == 0:
        raise SystemExit(f"{name}: no standable cells")
    sizes = np.bincount(labels.ravel())[1:]
    cells = np.argwhere(labels == 1 + int(np.argmax(sizes)))
    if ends is None:
        start = tuple(int(v) for v in cells[np.argmin(cells[:, 0] * 1000 - cells[:, 1])])
        goal = tuple(int(v) for v in cells[np.argmax(cells[:, 0] * 1000 + cells[:, 1])])
    else:  # the scene's own start/goal, snapped to the nearest cell of that component
        start, goal = (
            tuple(int(v) for v in cells[np.argmin(np.linalg.norm(cells - e, axis=1))]) for e in ends
        )
    rng = np.random.default_rng(0)
    all_cells = np.argwhere(traversable)
    pick = rng.random(len(all_cells)) < weight_fraction
    weights = {
        (tuple(int(v) for v in c), tuple(int(v) for v in ACTIONS[a])): float(w)
        for c, a, w in zip(
            all_cells[pick],
            rng.integers(0, 26, pick.sum()),
            rng.uniform(0.5, 5.0, pick.sum()),
            strict=True,
        )
    }
    print(
        f"# {name}{note}: grid {occ.shape} at {voxel} m, {len(all_cells)} standable cells "
        f"({how}), start {start}, goal {goal}, {len(weights)} action weights",
        file=sys.stderr,
    )
    return BenchGraph(name, traversable, start, goal, weights)


def edge_list(graph: BenchGraph) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(src, dst, weight) of every move between traversable cells, flat cell indices."""
    tr = graph.traversable
    shape = np.array(tr.shape)
    cells = np.argwhere(tr)
    # Action weights as sorted keys flat_cell * 26 + action, looked up with searchsorted.
    keys = np.array(
        [np.ravel_multi_index(c, tr.shape) * 26 + _ACTION_OF[d] for c, d in graph.action_weights],
        dtype=np.int64,
    )
    vals = np.array(list(graph.action_weights.values()), dtype=np.float64)
    order = np.argsort(keys)
    keys, vals = keys[order], vals[order]
    srcs, dsts, ws = [], [], []
    for a, (d, length) in enumerate(zip(ACTIONS, ACTION_LENGTHS, strict=True)):
        nbr = cells + d
        ok = np.all((nbr >= 0) & (nbr < shape), axis=1)
        ok[ok] = tr[tuple(nbr[ok].T)]
        src = np.ravel_multi_index(tuple(cells[ok].T), tr.shape)
        dst = np.ravel_multi_index(tuple(nbr[ok].T), tr.shape)
        w = np.full(len(src), float(length))
        if len(keys):
            q = src * 26 + a
            at = np.minimum(np.searchsorted(keys, q), len(keys) - 1)
            hit = keys[at] == q
            w[hit] += vals[at[hit]]
        srcs.append(src)
        dsts.append(dst)
        ws.append(w)
    return np.concatenate(srcs), np.concatenate(dsts), np.concatenate(ws)


def _rss_bytes() -> int:
    """Current resident set size (Linux), 0 where /proc is missing."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except OSError:
        return 0


def time_ours(graph: BenchGraph, repeat: int) -> tuple[GridPath, float, float, int]:
    """(path, first-call seconds (cache load), best seconds, tracemalloc peak bytes of a call
    with warm per-thread buffers)."""
    tiny = np.ones((2, 2, 2), dtype=bool)
    t0 = time.perf_counter()
    grid_astar(tiny, (0, 0, 0), (1, 1, 1), action_weights={((0, 0, 0), (1, 1, 1)): 1.0})
    warm = time.perf_counter() - t0
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        path = grid_astar(
            graph.traversable, graph.start, graph.goal, action_weights=graph.action_weights
        )
        best = min(best, time.perf_counter() - t0)
    tracemalloc.start()
    grid_astar(graph.traversable, graph.start, graph.goal, action_weights=graph.action_weights)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return path, warm, best, peak


def kept_buffer_bytes() -> int:
    """Bytes of the work buffers `grid_astar` keeps for this thread between calls (allocated
    before the tracemalloc window above, so not in its peak)."""
    import importlib

    module = importlib.import_module("hyperguider.planning.grid_astar")
    bufs = getattr(getattr(module, "_local", None), "bufs", None)
    if bufs is None:
        return 0
    return sum(v.nbytes for v in vars(bufs).values() if isinstance(v, np.ndarray))


_COLD_SNIPPET = """
import time
import numpy as np
from hyperguider.planning.grid_astar import grid_astar
t0 = time.perf_counter()
weights = {((0, 0, 0), (1, 1, 1)): 1.0}
grid_astar(np.ones((2, 2, 2), bool), (0, 0, 0), (1, 1, 1), action_weights=weights)
print(time.perf_counter() - t0)
"""


def cold_compile_seconds() -> float:
    """First-call time in a fresh process with an empty numba cache (the full JIT compile)."""
    import subprocess
    import tempfile

    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [_ROOT, env.get("PYTHONPATH")]))
        out = subprocess.run(
            [sys.executable, "-c", _COLD_SNIPPET], env=env, capture_output=True, text=True
        )
    if out.returncode != 0:
        return math.nan
    return float(out.stdout.strip().splitlines()[-1])


def time_networkx(graph: BenchGraph, edges) -> tuple[float, float, float, int]:
    """(cost, build seconds, search seconds, resident bytes the graph + search added)."""
    import networkx as nx

    src, dst, w = edges
    shape = graph.traversable.shape
    coords = {}
    rss0 = _rss_bytes()
    t0 = time.perf_counter()
    g = nx.DiGraph()
    g.add_weighted_edges_from(zip(src.tolist(), dst.tolist(), w.tolist(), strict=True))
    for node in g.nodes:
        coords[node] = np.unravel_index(node, shape)
    build = time.perf_counter() - t0

    def heuristic(u: int, v: int) -> float:
        return math.dist(coords[u], coords[v])

    s = int(np.ravel_multi_index(graph.start, shape))
    t = int(np.ravel_multi_index(graph.goal, shape))
    t0 = time.perf_counter()
    nodes = nx.astar_path(g, s, t, heuristic=heuristic, weight="weight")
    search = time.perf_counter() - t0
    peak = _rss_bytes() - rss0
    cost = sum(g[a][b]["weight"] for a, b in zip(nodes[:-1], nodes[1:], strict=True))
    return cost, build, search, peak


def time_scipy(graph: BenchGraph, edges) -> tuple[float, float]:
    """(cost, seconds) of scipy's single-source Dijkstra (CSR build excluded)."""
    src, dst, w = edges
    n = graph.traversable.size
    csr = csr_matrix((w, (src, dst)), shape=(n, n))
    s = int(np.ravel_multi_index(graph.start, graph.traversable.shape))
    t = int(np.ravel_multi_index(graph.goal, graph.traversable.shape))
    t0 = time.perf_counter()
    dist = dijkstra(csr, indices=s)
    return float(dist[t]), time.perf_counter() - t0


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--source", default="auto", choices=["auto", "stairs10", "synthetic"])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument(
        "--nx-max-edges",
        type=int,
        default=6_000_000,
        help="skip networkx above this many edges (it needs ~0.5 kB per edge)",
    )
    args = parser.parse_args(argv)

    graph = build_graph(args.source)
    path, warm, ours, ours_peak = time_ours(graph, args.repeat)
    kept = kept_buffer_bytes()
    cold = cold_compile_seconds()
    edges = edge_list(graph)
    n_edges = len(edges[0])
    sp_cost, sp_time = time_scipy(graph, edges)
    assert math.isclose(path.cost, sp_cost, rel_tol=1e-9), (path.cost, sp_cost)
    if n_edges <= args.nx_max_edges:
        nx_cost, nx_build, nx_time, nx_peak = time_networkx(graph, edges)
        assert math.isclose(path.cost, nx_cost, rel_tol=1e-9), (path.cost, nx_cost)
        nx_cols = f"{nx_time * 1e3:.0f} | {nx_time / ours:.0f}× | {nx_peak / 2**20:.0f} MiB"
    else:
        nx_build = math.nan
        nx_cols = f"skipped ({n_edges} edges) | – | –"
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    machine = f"{platform.processor() or platform.machine()}, {os.cpu_count()} cpus"
    print(
        "| date | machine | graph | cells / edges | path cost | expansions | ours ms | "
        "exp/s | compile s (cold / cached) | ours peak (+ kept buffers) | scipy dijkstra ms | "
        "networkx A* ms | "
        "nx / ours | nx peak | process max RSS |"
    )
    print("|" + "---|" * 15)
    print(
        f"| {datetime.date.today()} | {machine} | {graph.name} | "
        f"{int(graph.traversable.sum())} / {n_edges} | {path.cost:.4f} | {path.expansions} | "
        f"{ours * 1e3:.1f} | {path.expansions / ours / 1e6:.2f} M | {cold:.1f} / {warm:.2f} | "
        f"{ours_peak / 2**20:.1f} MiB (+ {kept / 2**20:.0f} MiB) | {sp_time * 1e3:.0f} | "
        f"{nx_cols} | {rss:.0f} MiB |"
    )
    if not math.isnan(nx_build):
        print(f"\n(networkx graph build {nx_build:.1f} s, not included above)", file=sys.stderr)


if __name__ == "__main__":
    main()
