"""The collision scene: the scene's triangles as coal BVHs (in tiles on large scenes) plus
the virtual obstacle boxes by id, which robot workspaces collide against."""

from __future__ import annotations

import math
import threading
from typing import TYPE_CHECKING, Any

import coal
import numpy as np
import pinocchio as pin

from hyperguider.errors import RobotError
from hyperguider.robot._box_phase import EMPTY, BoxSet, box_aabb, box_set

if TYPE_CHECKING:
    import trimesh


class CollisionWorld:
    """The scene's triangles (one BVH, built once) plus virtual obstacle boxes by id.

    Boxes can be added, moved and removed without touching the BVH. An edit changes one entry
    (the box and its world AABB) and bumps `version`; workspaces take a new snapshot of the
    boxes (`BoxSet`, built once per version and shared) when they see a new version, and a
    check sends only the boxes whose AABB overlaps a robot shape's to the narrow phase
    (`_box_phase`). Safe to edit from one thread while others collide: each collide works on
    a snapshot."""

    def __init__(
        self,
        mesh: trimesh.Trimesh | None = None,
        *,
        vertices: np.ndarray | None = None,
        faces: np.ndarray | None = None,
    ) -> None:
        if mesh is not None:
            vertices, faces = mesh.vertices, mesh.faces
        self._scene: list[Any] = []
        """The scene's BVHs, one per tile of triangles (see `_tiles`)."""
        self._normals: list[np.ndarray] = []
        """Per tile, (m, 3) unit face normals of its triangles (zero for a degenerate one):
        what a foot's contact with the scene is judged by (`robot.sole`)."""
        if vertices is not None and faces is not None:
            v = np.ascontiguousarray(vertices, dtype=float)
            f = np.ascontiguousarray(faces, dtype=np.int64)
            if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3:
                raise RobotError(
                    f"scene needs (n,3) vertices and (m,3) faces, got {v.shape}, {f.shape}"
                )
            if len(f) and (f.min() < 0 or f.max() >= len(v)):
                raise RobotError("scene faces index vertices that do not exist")
            if len(f):
                tiles = _tiles(*_split_large(v, f))
                self._scene = [_bvh(tv, tf) for tv, tf in tiles]
                self._normals = [_face_normals(tv, tf) for tv, tf in tiles]
        self._boxes: dict[str, tuple[Any, pin.SE3, np.ndarray, np.ndarray]] = {}
        """id -> (coal shape, placement, size, (2, 3) world AABB)."""
        self._box_set: tuple[int, BoxSet] = (0, EMPTY)
        self._lock = threading.Lock()
        self.version = 0
        """Bumped by every obstacle edit."""

    # ------------------------------------------------------------------ obstacle boxes
    def add_box(
        self,
        box_id: str,
        center: np.ndarray,
        size: np.ndarray,
        yaw: float = 0.0,
        rotation: np.ndarray | None = None,
    ) -> None:
        """Add a box of full edge lengths `size` at `center`, turned by `yaw` about world z (or
        by a 3x3 `rotation`). RobotError if the id is taken."""
        with self._lock:
            if box_id in self._boxes:
                raise RobotError(f"obstacle box {box_id!r} already exists")
            self._boxes[box_id] = _box(box_id, center, size, yaw, rotation)
            self.version += 1

    def update_box(
        self,
        box_id: str,
        center: np.ndarray,
        size: np.ndarray,
        yaw: float = 0.0,
        rotation: np.ndarray | None = None,
    ) -> None:
        """Move/resize an existing box (same arguments as add_box)."""
        with self._lock:
            if box_id not in self._boxes:
                raise RobotError(f"no obstacle box {box_id!r} to update")
            self._boxes[box_id] = _box(box_id, center, size, yaw, rotation)
            self.version += 1

    def remove_box(self, box_id: str) -> None:
        """Remove a box; RobotError if there is none with that id."""
        with self._lock:
            if self._boxes.pop(box_id, None) is None:
                raise RobotError(f"no obstacle box {box_id!r} to remove")
            self.version += 1

    def box_ids(self) -> list[str]:
        """Ids of the current obstacle boxes."""
        with self._lock:
            return list(self._boxes)

    def box(self, box_id: str) -> tuple[np.ndarray, np.ndarray]:
        """(4x4 pose, size) of a box."""
        with self._lock:
            if box_id not in self._boxes:
                raise RobotError(f"no obstacle box {box_id!r}")
            _, m, size, _ = self._boxes[box_id]
            return m.homogeneous, size.copy()

    @property
    def has_scene(self) -> bool:
        """Whether a scene mesh was given."""
        return bool(self._scene)

    def scene_normals(self) -> list[np.ndarray]:
        """Per scene BVH (the first entries of a snapshot, in order), its triangles' unit
        normals, indexed as coal numbers the triangles in a contact."""
        return self._normals

    def _snapshot(self, *, boxes: bool = True) -> tuple[int, list[tuple[str | None, Any, pin.SE3]]]:
        """(version, [(box id or None for the scene, coal shape, placement)]): the scene's
        BVHs first, then (with `boxes`) every box, for a workspace that pairs all of them."""
        with self._lock:
            objs: list[tuple[str | None, Any, pin.SE3]] = []
            objs += [(None, bvh, pin.SE3.Identity()) for bvh in self._scene]
            if boxes:
                objs += [(k, g, m) for k, (g, m, _, _) in self._boxes.items()]
            return self.version, objs

    def _boxes_snapshot(self) -> tuple[int, BoxSet]:
        """(version, the boxes as one `BoxSet`), made at most once per version and shared."""
        with self._lock:
            if self._box_set[0] != self.version:
                items = [(k, g, m, a) for k, (g, m, _, a) in self._boxes.items()]
                self._box_set = (self.version, box_set(items))
            return self._box_set


TILE_TRIANGLES = 131_072
"""A scene with more triangles than this is cut into tiles of about as many, each its own
BVH. coal holds the GIL while it builds one (4 s for a 1M-triangle building), which froze
every other thread that long; between tiles the others run. A robot shape far from a tile
costs one bounding-volume test there."""


SPLIT_EDGE_M = 0.25
"""Scene triangles with an edge longer than this are split (for the collision BVH only) until
none is. A BVH culls by its leaves' bounding volumes, and a leaf is one triangle: a 4 m stair
tread's leaf overlaps every robot shape over the stair, so each of them ran the narrow phase
against it and its neighbours. Split to robot scale, a shape meets only the few triangles
under it (stairs10: 96 -> 10k triangles; go1's crawl path collides in 97 us a state against
271, CPU, loaded; 0.1 m splits to 64k and is no faster)."""

SPLIT_BUDGET = 400_000
"""At most this many triangles after the split: a large scene's long edges are split to a
coarser size instead (doubled until the count fits), so a building's BVH stays buildable."""


def _split_large(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(vertices, faces) with every edge at most SPLIT_EDGE_M (or a coarser size, see
    SPLIT_BUDGET); the scene's surface unchanged, only cut into smaller triangles."""
    from trimesh.remesh import subdivide_to_size

    tri = vertices[faces]
    longest = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).max(axis=1)
    edge = SPLIT_EDGE_M
    while True:
        big = longest > edge
        if not big.any():
            return vertices, faces
        # Splitting until every edge <= edge cuts a triangle into ~(longest / edge)^2 pieces.
        estimate = len(faces) + float(np.sum(np.ceil(longest[big] / edge) ** 2))
        if estimate <= SPLIT_BUDGET or edge >= float(longest.max()):
            break
        edge *= 2
    iterations = int(np.ceil(np.log2(float(longest.max()) / edge))) + 1
    v, f = subdivide_to_size(vertices, faces[big], edge, max_iter=max(iterations, 1))
    kept = faces[~big]
    return np.vstack([vertices, v]), np.vstack([kept, np.asarray(f) + len(vertices)])


def _tiles(vertices: np.ndarray, faces: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """(vertices, faces) per tile: the triangles cut by their centroids into strips along x,
    each cut along y, with about TILE_TRIANGLES each; every triangle in exactly one tile."""
    n = len(faces)
    k = -(-n // TILE_TRIANGLES)
    if k <= 1:
        return [(vertices, faces)]
    centre = vertices[faces].mean(axis=1)
    cols = math.ceil(math.sqrt(k))
    rows = -(-k // cols)
    out = []
    for strip in np.array_split(np.argsort(centre[:, 0], kind="stable"), cols):
        for part in np.array_split(strip[np.argsort(centre[strip, 1], kind="stable")], rows):
            if len(part):
                used, local = np.unique(faces[part], return_inverse=True)
                out.append((vertices[used], local.reshape(-1, 3).astype(np.int64)))
    return out


def _face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    tri = vertices[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0).astype(np.float32)


def _bvh(vertices: np.ndarray, faces: np.ndarray) -> Any:
    # OBB, not OBBRSS: only collision queries run on it (no distances), and it builds in
    # half the time (~4 s against ~8 s for a 1M-triangle building).
    bvh = coal.BVHModelOBB()
    bvh.beginModel(len(faces), len(vertices))
    bvh.addVertices(np.ascontiguousarray(vertices, dtype=float))
    bvh.addTriangles(np.ascontiguousarray(faces, dtype=np.int64))
    bvh.endModel()
    return bvh


def _box(
    box_id: str, center: Any, size: Any, yaw: float, rotation: Any
) -> tuple[Any, pin.SE3, np.ndarray, np.ndarray]:
    c = np.asarray(center, dtype=float).reshape(-1)
    s = np.asarray(size, dtype=float).reshape(-1)
    if c.shape != (3,) or s.shape != (3,) or not (np.isfinite(c).all() and np.isfinite(s).all()):
        raise RobotError(f"box {box_id!r}: center and size need 3 finite numbers, got {c}, {s}")
    if np.any(s <= 0):
        raise RobotError(f"box {box_id!r}: sizes must be positive, got {s}")
    if rotation is None:
        if not math.isfinite(float(yaw)):
            raise RobotError(f"box {box_id!r}: yaw must be finite, got {yaw}")
        cy, sy = math.cos(yaw), math.sin(yaw)
        R = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    else:
        R = np.asarray(rotation, dtype=float)
        if R.shape != (3, 3) or not np.allclose(R @ R.T, np.eye(3), atol=1e-6):
            raise RobotError(f"box {box_id!r}: rotation must be a 3x3 rotation matrix")
    return coal.Box(*s), pin.SE3(R, c), s, box_aabb(R, c, s)
