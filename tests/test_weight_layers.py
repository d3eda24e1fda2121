"""The weight layers that grow with learning (issue 11): action weights aggregated to one glyph
per cell in ONE instanced mesh, both layers capped to their heaviest cells, legends that say
so. Drawn into a recording stand-in for viser's scene (no server, no browser)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from hyperguider.app import _map_layer
from hyperguider.app._map_layer import MapLayer, action_glyphs
from hyperguider.mapping import GridSpec


class _Scene:
    """Records every node added, as viser's scene API would receive it."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, str, dict]] = []

    def __getattr__(self, method):
        def add(name, *args, **kwargs):
            self.calls.append((method, name, kwargs))
            return SimpleNamespace(name=name, remove=lambda: None, visible=True)

        return add


def _layer():
    scene = _Scene()
    world = SimpleNamespace(spec=GridSpec((0.0, 0.0, 0.0), 0.05, (40, 40, 20)))
    return MapLayer(SimpleNamespace(scene=scene)), scene, world


def test_action_weights_aggregate_per_cell_heaviest_first():
    keys = np.array([[1, 1, 1, 0], [1, 1, 1, 5], [2, 2, 2, 3], [1, 1, 1, 7], [3, 3, 3, 9]])
    values = np.array([0.5, 2.0, 1.0, 0.25, 4.0])
    cells, totals, heaviest = action_glyphs(keys, values)
    assert cells.tolist() == [[3, 3, 3], [1, 1, 1], [2, 2, 2]]
    np.testing.assert_allclose(totals, [4.0, 2.75, 1.0])
    assert heaviest.tolist() == [9, 5, 3]
    empty = action_glyphs(np.zeros((0, 4)), np.zeros(0))
    assert [len(a) for a in empty] == [0, 0, 0]


def test_action_layer_is_one_capped_instanced_mesh_with_a_top_n_legend(monkeypatch):
    monkeypatch.setattr(_map_layer, "TOP_ACTION_CELLS", 50)
    layer, scene, world = _layer()
    rng = np.random.default_rng(3)
    cells = np.unique(rng.integers(0, 20, (400, 3)), axis=0)[:200]
    keys = np.concatenate([np.column_stack([cells, np.full(len(cells), a)]) for a in (2, 11)])
    values = rng.uniform(0.1, 3.0, len(keys))
    legend = layer.draw_actions(world, (keys, values))
    ((method, name, kw),) = scene.calls
    assert method == "add_batched_meshes_simple" and name == "/map/actions"
    assert len(kw["batched_positions"]) == len(kw["batched_colors"]) == 50
    # The 50 drawn are the cells with the largest totals, and bigger totals draw bigger.
    _, totals, _ = action_glyphs(keys, values)
    sizes = kw["batched_scales"][:, 0]
    assert np.all(np.diff(sizes) <= 1e-6)
    assert layer.counts["actions"] == 50 and layer.counts["action_moves"] == len(keys)
    assert f"top 50 of {len(cells)} cells" in legend and f"{len(keys)} moves" in legend
    assert layer.action_range == (float(totals.min()), float(totals.max()))


def test_positional_layer_keeps_the_heaviest_cells(monkeypatch):
    monkeypatch.setattr(_map_layer, "TOP_WEIGHT_CELLS", 10)
    layer, scene, world = _layer()
    keys = np.column_stack([np.arange(30), np.zeros(30), np.zeros(30)]).astype(np.int64)
    values = np.arange(30, dtype=float)
    legend = layer.draw_weights(world, (keys, values))
    ((method, _, kw),) = scene.calls
    drawn_x = np.round(kw["batched_positions"][:, 0] / 0.05 - 0.5).astype(int)
    assert sorted(drawn_x.tolist()) == list(range(20, 30))
    assert "top 10 of 30 cells" in legend
