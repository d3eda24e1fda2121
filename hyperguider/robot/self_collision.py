"""Which of a robot's own shapes may not touch each other: legs against legs, and legs against
the trunk.

Every pair of shapes on different joints with at least one on a leg is checked, less the
pairs the robot's SRDF disables (example-robot-data ships one beside most URDFs, `srdf/`,
read with pinocchio's `removeCollisionPairs`) and less the pairs that touch in the standing
or the neutral pose: MoveIt's "Default" rule, and here also needed because meshes are checked
as their convex hulls (HyQ's trunk hull reaches over its upper legs, Solo's over its thighs).
A robot without an SRDF (laikago) has its adjacent links (a joint and its parent) disabled
instead, the SRDF's "Adjacent" rule.

`SelfCollisionPairs` is built once per robot; `RobotWorkspace.self_collisions` runs it."""

from __future__ import annotations

import itertools
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from hyperguider.errors import RobotError


@dataclass(frozen=True)
class SelfCollision:
    """Two of the robot's shapes inside each other."""

    links: tuple[str, str]
    """The two links whose shapes touch."""
    depth: float
    """Penetration depth (m, >= 0)."""
    point: np.ndarray
    """(3,) world position of the contact."""
    legs: tuple[int, int]
    """Leg index of each shape (robot.legs order), -1 for the trunk."""


def srdf_file(urdf: Path) -> Path | None:
    """The SRDF for a URDF: in the `srdf/` folder beside the URDF's, the one named like the
    URDF, else the longest name the URDF's starts with (solo.srdf for solo12.urdf), else
    None. Variants for other assemblies (b1-z1.srdf, anymal-kinova.srdf) are not taken."""
    folder = urdf.parent.parent / "srdf"
    found = sorted(folder.glob("*.srdf")) if folder.is_dir() else []
    exact = [p for p in found if p.stem == urdf.stem]
    if exact:
        return exact[0]
    prefix = sorted((p for p in found if urdf.stem.startswith(p.stem)), key=lambda p: -len(p.stem))
    return prefix[0] if prefix else None


class SelfCollisionPairs:
    """The checked shape pairs of one robot (see the module docstring), built once."""

    def __init__(
        self,
        model: pin.Model,
        geometry: pin.GeometryModel,
        links: tuple[str, ...],
        leg: np.ndarray,
        urdf: Path,
        poses: list[np.ndarray],
    ) -> None:
        gm = pin.GeometryModel()
        for go in geometry.geometryObjects:
            gm.addGeometryObject(go)
        joint = [go.parentJoint for go in geometry.geometryObjects]
        for a, b in itertools.combinations(range(gm.ngeoms), 2):
            if joint[a] != joint[b] and (leg[a] >= 0 or leg[b] >= 0):
                gm.addCollisionPair(pin.CollisionPair(a, b))
        self.candidates = len(gm.collisionPairs)
        """Pairs on different joints with a leg shape, before any is disabled."""
        self.srdf = srdf_file(urdf)
        """The SRDF whose disabled pairs were removed, None where there is none."""
        if self.srdf is not None:
            try:
                pin.removeCollisionPairs(model, gm, str(self.srdf), False)
            except (RuntimeError, ValueError) as exc:  # malformed XML
                raise RobotError(f"cannot read the SRDF {self.srdf}: {exc}") from exc
        else:
            parents = model.parents
            for a, b in itertools.combinations(range(gm.ngeoms), 2):
                if parents[joint[a]] == joint[b] or parents[joint[b]] == joint[a]:
                    gm.removeCollisionPair(pin.CollisionPair(a, b))
        touching = _touching(model, gm, poses)
        for a, b in touching:
            gm.removeCollisionPair(pin.CollisionPair(a, b))
        self.default_disabled = tuple(
            sorted({tuple(sorted((links[a], links[b]))) for a, b in touching})
        )
        """Link pairs disabled because they touch in the standing or neutral pose."""
        self.model = gm
        self.links = links
        self.leg = np.asarray(leg)

    def link_pairs(self) -> set[tuple[str, str]]:
        """The checked pairs as (link, link), each sorted."""
        return {
            tuple(sorted((self.links[cp.first], self.links[cp.second])))
            for cp in self.model.collisionPairs
        }

    def data(self) -> pin.GeometryData:
        """Fresh collision data (one per thread): one contact per pair, reproducible."""
        gd = pin.GeometryData(self.model)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)  # see _workspace._PairModel
            for req in gd.collisionRequests:
                req.num_max_contacts = 1
                req.enable_contact = True
                req.enable_cached_gjk_guess = False
        return gd

    def collisions(self, gd: pin.GeometryData) -> tuple[SelfCollision, ...]:
        """The pairs found touching by the last computeCollisions on `gd`."""
        out = []
        results = gd.collisionResults
        for k, cp in enumerate(self.model.collisionPairs):
            res = results[k]
            if not res.isCollision():
                continue
            c = res.getContact(0)
            a, b = cp.first, cp.second
            out.append(
                SelfCollision(
                    (self.links[a], self.links[b]),
                    float(abs(c.penetration_depth)),
                    np.array(c.pos, dtype=float),
                    (int(self.leg[a]), int(self.leg[b])),
                )
            )
        return tuple(out)


def _touching(
    model: pin.Model, gm: pin.GeometryModel, poses: list[np.ndarray]
) -> list[tuple[int, int]]:
    """(shape, shape) of the pairs touching in any of the poses (copied out: pinocchio hands
    out references into its pair vector, which removing a pair shifts)."""
    data = model.createData()
    gd = pin.GeometryData(gm)
    hit: set[tuple[int, int]] = set()
    for q in poses:
        pin.computeCollisions(model, data, gm, gd, np.asarray(q, dtype=float), False)
        results = gd.collisionResults
        for k, cp in enumerate(gm.collisionPairs):
            if results[k].isCollision():
                hit.add((int(cp.first), int(cp.second)))
    return sorted(hit)
