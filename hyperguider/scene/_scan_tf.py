"""A recording's transform tree (/tf and /tf_static), looked up as tf2 would but offline.

Each frame has one parent. A /tf_static edge holds at every time; a /tf edge is interpolated
between its samples (translation linearly, rotation by slerp) and held at its first or last
sample outside the span recorded, so that a cloud stamped a moment before the first /tf
message still finds its place. Frame names lose a leading "/", as tf2 strips it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation, Slerp


@dataclass
class _Edge:
    parent: str
    times: list[int] = field(default_factory=list)
    """ns stamps of the samples (one sample, time 0, for a static edge)."""
    translations: list[tuple[float, float, float]] = field(default_factory=list)
    quats_xyzw: list[tuple[float, float, float, float]] = field(default_factory=list)


class FrameError(LookupError):
    """A frame that the tree does not connect to the one asked for."""


class TfTree:
    """Transforms from TFMessage messages; `matrix(target, source, t)` gives target <- source."""

    def __init__(self) -> None:
        self._static: dict[str, _Edge] = {}
        self._dynamic: dict[str, _Edge] = {}
        self._cache: dict[str, tuple[np.ndarray, np.ndarray, Rotation | Slerp]] = {}

    def add(self, message, static: bool) -> None:
        """Every TransformStamped of a tf2_msgs/msg/TFMessage."""
        edges = self._static if static else self._dynamic
        for tr in message.transforms:
            child, parent = _name(tr.child_frame_id), _name(tr.header.frame_id)
            edge = edges.get(child)
            if edge is None or edge.parent != parent or static:
                edge = edges[child] = _Edge(parent)  # a new parent replaces the old
            stamp = tr.header.stamp
            edge.times.append(0 if static else stamp.sec * 1_000_000_000 + stamp.nanosec)
            t, r = tr.transform.translation, tr.transform.rotation
            edge.translations.append((t.x, t.y, t.z))
            edge.quats_xyzw.append((r.x, r.y, r.z, r.w))
        self._cache.clear()

    def __bool__(self) -> bool:
        return bool(self._static or self._dynamic)

    def frames(self) -> list[str]:
        """Every frame named, sorted."""
        edges = {**self._dynamic, **self._static}
        return sorted({*edges, *(e.parent for e in edges.values())})

    def _parent(self, frame: str) -> str | None:
        edge = self._static.get(frame) or self._dynamic.get(frame)
        return None if edge is None else edge.parent

    def chain(self, frame: str) -> list[str]:
        """`frame` and its ancestors up to the root of its tree."""
        out = [frame]
        while (parent := self._parent(out[-1])) is not None and parent not in out:
            out.append(parent)
        return out

    def root(self, frame: str) -> str:
        return self.chain(frame)[-1]

    def matrix(self, target: str, source: str, stamp_ns: int) -> np.ndarray:
        """4x4 taking `source` coordinates to `target` at `stamp_ns`; FrameError when the two
        are not in one tree."""
        up_source, up_target = self.chain(source), self.chain(target)
        if up_source[-1] != up_target[-1]:
            raise FrameError(f"no transform connects {source!r} to {target!r}")
        common = next(f for f in up_source if f in up_target)
        return np.linalg.inv(self._to(up_target, common, stamp_ns)) @ self._to(
            up_source, common, stamp_ns
        )

    def _to(self, chain: list[str], ancestor: str, stamp_ns: int) -> np.ndarray:
        """ancestor <- chain[0], walking up the chain."""
        m = np.eye(4)
        for frame in chain[: chain.index(ancestor)]:
            m = self._edge_matrix(frame, stamp_ns) @ m
        return m

    def _edge_matrix(self, child: str, stamp_ns: int) -> np.ndarray:
        times, translations, rotations = self._samples(child)
        m = np.eye(4)
        if isinstance(rotations, Rotation):  # one sample: a static edge or a single /tf
            m[:3, :3], m[:3, 3] = rotations.as_matrix()[0], translations[0]
            return m
        t = float(np.clip(stamp_ns, times[0], times[-1]))
        m[:3, :3] = rotations([t]).as_matrix()[0]
        m[:3, 3] = [np.interp(t, times, translations[:, a]) for a in range(3)]
        return m

    def _samples(self, child: str) -> tuple[np.ndarray, np.ndarray, Rotation | Slerp]:
        """An edge's samples in time order, one per stamp (the last one written wins)."""
        if child not in self._cache:
            edge = self._static.get(child) or self._dynamic[child]
            times = np.asarray(edge.times, dtype=np.float64)
            order = np.argsort(times, kind="stable")[::-1]  # latest written first per stamp
            times, keep = np.unique(times[order], return_index=True)
            idx = order[keep]
            rotations = Rotation.from_quat(np.asarray(edge.quats_xyzw)[idx])
            interp = Slerp(times, rotations) if len(times) > 1 else rotations
            self._cache[child] = (times, np.asarray(edge.translations)[idx], interp)
        return self._cache[child]


def _name(frame: str) -> str:
    return frame[1:] if frame.startswith("/") else frame


__all__ = ["FrameError", "TfTree"]
