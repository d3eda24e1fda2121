"""Simulated operators for the user-study analogue (paper Fig. 9): each places one to three
boxes near the clusters of high positional weight an autonomous run learned — where the
paper's users put theirs — and the statistics that compare them with the autonomous run."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .trial import Box

Feasible = Callable[[list[Box]], bool]
"""Whether a set of boxes still leaves the global planner a way from start to goal."""

CLUSTER_LINK_M = 0.25
"""Learned cells closer than this (single linkage) belong to one cluster."""
MAX_CLUSTERS = 3
"""Operators aim at the heaviest clusters only."""
KEEP_CLEAR_M = 0.45
"""A box keeps this far (in x, y) from the start and goal, as a person's box would."""


def weight_clusters(xyz: np.ndarray, w: np.ndarray, link_m: float = CLUSTER_LINK_M) -> list[dict]:
    """Clusters of learned positional weights, heaviest first: each a dict with its weighted
    centre, spread (x, y standard deviation), mass (sum of weights) and cell count."""
    from scipy.cluster.hierarchy import fclusterdata

    xyz = np.asarray(xyz, dtype=float).reshape(-1, 3)
    w = np.asarray(w, dtype=float).reshape(-1)
    if len(xyz) == 0:
        return []
    labels = (
        np.ones(len(xyz), int)
        if len(xyz) == 1
        else fclusterdata(xyz, t=link_m, criterion="distance", method="single")
    )
    out = []
    for lab in np.unique(labels):
        m = labels == lab
        mass = float(w[m].sum())
        centre = (xyz[m] * w[m, None]).sum(axis=0) / mass if mass > 0 else xyz[m].mean(axis=0)
        spread = xyz[m, :2].std(axis=0) if m.sum() > 1 else np.zeros(2)
        out.append(
            {
                "centre": [float(v) for v in centre],
                "spread": [float(v) for v in spread],
                "lo": [float(v) for v in xyz[m].min(axis=0)],
                "hi": [float(v) for v in xyz[m].max(axis=0)],
                "mass": mass,
                "cells": int(m.sum()),
            }
        )
    out.sort(key=lambda c: (-c["mass"], c["centre"]))
    return out


def draw_boxes(
    clusters: list[dict],
    rng: np.random.Generator,
    *,
    standing_height: float,
    keep_clear: list[np.ndarray],
    max_boxes: int = 3,
    feasible: Feasible | None = None,
) -> list[Box]:
    """One operator's boxes: 1..max_boxes, each near a heavy cluster (chosen by mass), sized
    roughly to the cluster, reaching from below the floor to above the trunk, and not on the
    start or goal. With `feasible`, a box that would cut every way to the goal is drawn again,
    smaller, as an operator who watches the global path replan after each edit would move and
    shrink it.
    Deterministic for a given generator state."""
    top = clusters[:MAX_CLUSTERS]
    if not top:
        return []
    mass = np.array([c["mass"] for c in top], dtype=float)
    p = mass / mass.sum() if mass.sum() > 0 else np.full(len(top), 1 / len(top))
    boxes: list[Box] = []
    for _ in range(int(rng.integers(1, max_boxes + 1))):
        box = _place(top, p, rng, standing_height, keep_clear, boxes, feasible)
        if box is None:
            break  # the operator gives up on more boxes
        boxes.append(box)
    return boxes


def _place(top, p, rng, standing_height, keep_clear, boxes, feasible) -> Box | None:
    """One box near a cluster; redrawn (up to 12 times, each 15 % smaller) while it would
    cut the way, as an operator who sees the path vanish moves and shrinks the box."""
    rejected = 0
    for _attempt in range(50):
        c = top[int(rng.choice(len(top), p=p))]
        centre = np.asarray(c["centre"])
        extent = np.asarray(c["hi"][:2]) - np.asarray(c["lo"][:2])
        jitter = rng.normal(0.0, 0.5, 2) * np.maximum(np.asarray(c["spread"]), 0.05)
        xy = centre[:2] + jitter
        shrink = 0.85**rejected
        size_xy = np.clip((extent * rng.uniform(0.5, 1.2, 2) + 0.2) * shrink, 0.1, 2.0)
        z_trunk = float(c["lo"][2])
        bottom = z_trunk - standing_height - 0.1
        top_z = float(c["hi"][2]) + 0.2
        box = (
            float(xy[0]),
            float(xy[1]),
            (bottom + top_z) / 2,
            float(size_xy[0]),
            float(size_xy[1]),
            top_z - bottom,
            float(rng.uniform(-0.3, 0.3)),
        )
        box = tuple(round(v, 4) for v in box)
        if not all(_clear(box, q) for q in keep_clear):
            continue
        if feasible is not None and not feasible([*boxes, box]):
            rejected += 1
            if rejected >= 12:
                return None
            continue
        return box
    return None


def path_checker(scene: str, robot: str | None, voxel_size: float | None) -> Feasible:
    """A Feasible for one scene: a global plan on the scene's maps with the boxes added (no
    learned weights), as the app shows the operator after each edit."""
    from ..errors import HyperGuiderError
    from ..planning.world import PlanningWorld
    from ..robot import load_robot
    from ..scene import load_scene
    from ..session.state import make_box

    sc = load_scene(scene)
    world = PlanningWorld(sc, load_robot(robot or sc.robot), voxel_size)
    start, goal = world.seat(sc.start), world.seat(sc.goal)

    def feasible(boxes: list[Box]) -> bool:
        world.sync_obstacles({k + 1: make_box(b[:3], b[3:6], b[6]) for k, b in enumerate(boxes)})
        try:
            world.plan_global(start, goal)
        except HyperGuiderError:
            return False
        return True

    return feasible


def _clear(box: Box, point: np.ndarray) -> bool:
    """Whether `point` lies more than KEEP_CLEAR_M outside the box in x, y."""
    cx, cy, _, sx, sy, _, yaw = box
    d = np.asarray(point[:2], dtype=float) - (cx, cy)
    c, s = np.cos(yaw), np.sin(yaw)
    local = np.abs([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
    return bool(np.any(local > np.array([sx, sy]) / 2 + KEEP_CLEAR_M))


def bootstrap_ci(
    values, *, seed: int = 0, confidence: float = 0.95, n_resamples: int = 9999
) -> dict:
    """Mean and percentile bootstrap confidence interval of the mean (scipy.stats.bootstrap)."""
    from scipy.stats import bootstrap

    x = np.asarray(values, dtype=float)
    if len(x) == 0:
        return {"n": 0, "mean": None, "lo": None, "hi": None}
    mean = float(x.mean())
    if len(x) < 2 or np.all(x == x[0]):
        return {"n": len(x), "mean": mean, "lo": mean, "hi": mean}
    res = bootstrap(
        (x,),
        np.mean,
        confidence_level=confidence,
        n_resamples=n_resamples,
        method="percentile",
        rng=np.random.default_rng(seed),
    )
    ci = res.confidence_interval
    return {"n": len(x), "mean": mean, "lo": float(ci.low), "hi": float(ci.high)}
