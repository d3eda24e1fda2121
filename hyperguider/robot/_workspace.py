"""Per-thread scratch for one robot (pinocchio Data, collision data) and its contacts with a
CollisionWorld (`_collision_world`).

Collision runs on coal (hpp-fcl's successor, shipped with pinocchio): `pin.computeCollisions`
does forward kinematics, shape placement and every robot-vs-scene narrow phase in one C++ call,
about 6x faster than driving python-fcl object by object (see docs/robots.md)."""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from hyperguider.robot._box_phase import EMPTY, BoxPhase, BoxSet
from hyperguider.robot._collision_world import CollisionWorld
from hyperguider.robot._workspace_ik import LegIK
from hyperguider.robot.self_collision import SelfCollision
from hyperguider.robot.sole import standing_contact

if TYPE_CHECKING:
    from hyperguider.robot._model import Quadruped

_MAX_CONTACTS = 4  # per robot shape / world object pair, where none is forgiven
_ALL_CONTACTS = 1000  # where contacts are forgiven: all of them (see _PairModel)


@dataclass(frozen=True, eq=False)
class Contact:
    """One point where the robot touches or penetrates the scene or a virtual obstacle."""

    point: np.ndarray
    """(3,) world position of the contact (m)."""
    normal: np.ndarray
    """(3,) unit vector pointing from the world object toward the robot."""
    depth: float
    """Penetration depth (m, >= 0)."""
    link: str
    """The robot link whose shape is in contact."""
    obstacle: str | None = None
    """Id of the virtual obstacle box hit, None for the scene mesh."""
    leg: int = -1
    """Index of the leg whose shape is in contact (robot.legs order), -1 for the trunk."""
    foot: bool = False
    """The shape is part of its leg's sole (contact element or shank tip, `robot.sole`): a
    foot against a riser, a wall, a nosing edge or a box, or a foot in the air touching."""


class RobotWorkspace(LegIK):
    """Scratch buffers for one thread: IK, forward kinematics and collision checks.

    Make one per thread with `Quadruped.workspace()`; never share one between threads.

    `broadphase` (the default): the robot's shapes meet the virtual boxes through a broad
    phase (`_box_phase`), only boxes near a shape reach the narrow phase; without it every
    shape is paired with every box (the all-pairs peer of tests and benchmarks/bench_boxes.py:
    the same contacts, at shapes × boxes narrow phases per check)."""

    broadphase: bool = True
    """The default for new workspaces."""

    def __init__(self, robot: Quadruped, *, broadphase: bool | None = None) -> None:
        self.robot = robot
        if broadphase is not None:
            self.broadphase = broadphase
        self.data = robot.model.createData()
        """Pinocchio Data owned by this workspace."""
        self._seed = [np.empty((len(robot._seeds(i)) + 1, 3)) for i in range(4)]
        self._chains = np.stack(robot._chains)
        rows = {len(robot._seeds(i)) for i in range(4)}
        self._seeds4: np.ndarray | None = None
        """(4, 1 + fallback rows, 3): per leg a seed row, then its fallback seeds (legs with
        as many fallback seeds each, as every robot's: else None and `full_ik` loops)."""
        if len(rows) == 1:
            self._seeds4 = np.stack([np.vstack([np.zeros(3), robot._seeds(i)]) for i in range(4)])
        self._world: CollisionWorld | None = None
        self._world_version = -1
        self._every: tuple[_PairModel, _PairModel] | None = None
        self._self_data = robot.self_pairs.data()
        self._self_broad_data = robot.self_pairs.data()  # the manager keeps a pointer to it
        self._self_broad = pin.BroadPhaseManager_NaiveCollisionManager(
            robot.model, robot.self_pairs.model, self._self_broad_data
        )
        self._last_joint = [int(leg.joint_ids[2]) for leg in robot.legs]
        self._ball_centres = [np.array(b[:3]) for b in robot.foot_balls]
        self._leg_models: list[tuple[_PairModel, _PairModel]] = []
        self._near: dict[float, _PairModel] = {}
        """Per margin, the legs' non-sole shapes against the world (`near`)."""
        self._objs: list = []
        self._normals: list = []
        self._box_phase = BoxPhase(robot, _MAX_CONTACTS) if self.broadphase else None
        self._boxes: BoxSet = EMPTY
        n = robot.checked.model.ngeoms
        self._all_shapes = np.arange(n)
        self._leg_shapes = [np.flatnonzero(robot.checked.leg == i) for i in range(4)]
        # Load the compiled IK kernels now (once a process, from numba's cache: ~50 ms each),
        # not in the first plan's first check.
        stand = np.asarray(robot.nominal_feet_in_trunk, dtype=float)
        self.full_ik(np.eye(4), stand, np.asarray(robot.nominal_joints, dtype=float))
        self.stance_ik(stand, np.ones(4, dtype=bool), robot.nominal_joints, 0.3)
        self.chain_ik(0, stand[:1], robot.nominal_joints[:3], 0.3)

    # -------------------------------------------------------------------------- kinematics
    def forward(self, q_full: np.ndarray) -> np.ndarray:
        """(4, 3) world foot positions for a pinocchio q (pinocchio's own FK)."""
        model, data = self.robot.model, self.data
        pin.forwardKinematics(model, data, np.asarray(q_full, dtype=float))
        out = np.empty((4, 3))
        for i, leg in enumerate(self.robot.legs):
            out[i] = pin.updateFramePlacement(model, data, leg.foot_frame) * leg.ball_shift
        return out

    # --------------------------------------------------------------------------- collision
    def self_collisions(self, q_full: np.ndarray) -> tuple[SelfCollision, ...]:
        """The robot's own shapes touching each other at pinocchio configuration q_full: legs
        against legs and against the trunk, less the pairs its SRDF disables
        (`robot.self_collision`). Empty when clear."""
        robot = self.robot
        pairs, gd = robot.self_pairs, self._self_data
        q = np.asarray(q_full, dtype=float)
        # The broad phase (bounding boxes first, in C++) says whether any pair touches, ~10x
        # faster than the narrow phase on every pair; only then is every pair collided.
        if not pin.computeCollisions(robot.model, self.data, self._self_broad, q, True):
            return ()
        pin.computeCollisions(robot.model, self.data, pairs.model, gd, q, False)
        return pairs.collisions(gd)

    def collide(
        self,
        world: CollisionWorld,
        q_full: np.ndarray,
        *,
        ignore_feet: bool = True,
        standing: np.ndarray | None = None,
        sole_depth: float | None = None,
    ) -> list[Contact]:
        """Contacts between the robot at pinocchio configuration q_full and the world.

        With `ignore_feet` (the default) a contact of a standing foot's sole inside its foot
        patch, on a scene triangle near level, is the foot standing, not a collision
        (`robot.sole`); every other contact is reported, the feet's against risers, walls and
        virtual boxes included. `standing`: (4,) bool, the feet that stand (default all); a
        foot in the air may touch nothing. Without `ignore_feet` every contact is reported.
        `sole_depth` (m): a standing sole contact deeper than this is reported however it
        lies (a planted foot sunk into the tread as its shank tilts; the crawl's check)."""
        models = self._sync(world)
        mask = self._standing_mask(standing) if ignore_feet else None
        return self._run(models, q_full, mask, self._all_shapes, sole_depth)

    def collides(
        self, world: CollisionWorld, q_full: np.ndarray, *, ignore_feet: bool = True
    ) -> bool:
        """Whether the robot touches the world anywhere `collide` would report."""
        if ignore_feet:
            return bool(self.collide(world, q_full))
        models = self._sync(world)
        pin.forwardKinematics(self.robot.model, self.data, np.asarray(q_full, dtype=float))
        if any(pm.touches(self.robot.model, self.data) for pm in models):
            return True
        return bool(self._box_contacts(self._all_shapes, first=True))

    def collide_leg(
        self, world: CollisionWorld, q_full: np.ndarray, leg: int, *, standing: bool = False
    ) -> list[Contact]:
        """Contacts of one leg's shapes with the world. A swing leg (`standing=False`) may
        touch nothing; a standing leg's sole may touch the ground in its foot patch, as in
        `collide`."""
        self._sync(world)
        mask = np.zeros(4, dtype=bool)
        mask[leg] = standing
        return self._run(self._leg_models[leg], q_full, mask, self._leg_shapes[leg])

    def near(self, world: CollisionWorld, q_full: np.ndarray, margin: float) -> list[Contact]:
        """Contacts of the legs' shapes other than the soles (shanks above the foot, thighs)
        with the world closer than `margin` (m; coal's security margin): a shank a hair from
        a nosing collides in physics at the first tracking error (issue 20)."""
        self._sync(world)
        pm = self._near.get(margin)
        if pm is None:
            shapes = self.robot.checked
            ids = np.flatnonzero((shapes.leg >= 0) & ~shapes.sole)
            pm = _PairModel(self.robot, ids, self._objs, self._normals, soles=False)
            pm.widen(margin)
            self._near[margin] = pm
        model, data = self.robot.model, self.data
        pin.forwardKinematics(model, data, np.asarray(q_full, dtype=float))
        return pm.contacts(None) if pm.touches(model, data) else []

    def _run(
        self,
        models: tuple[_PairModel, _PairModel],
        q_full: np.ndarray,
        standing: np.ndarray | None,
        shapes: np.ndarray,
        sole_depth: float | None = None,
    ) -> list[Contact]:
        """Contacts of the strict pairs, then of the soles' (patches forgiven unless
        `standing` is None, and none deeper than `sole_depth`), then of `shapes` with the
        boxes (broad phase). Two models, so that the common case, soles touching the ground
        and nothing else, loops over the few sole pairs only."""
        model, data = self.robot.model, self.data
        pin.forwardKinematics(model, data, np.asarray(q_full, dtype=float))
        strict, soles = models
        out = strict.contacts(None) if strict.touches(model, data) else []
        if soles.touches(model, data):
            patches = None if standing is None else self._patch(standing)
            out += soles.contacts(patches, sole_depth)
        return out + self._box_contacts(shapes)

    def _box_contacts(self, shapes: np.ndarray, *, first: bool = False) -> list[Contact]:
        """Contacts of `shapes` with the boxes near them (after an FK), shape-major, boxes in
        the world's order; with `first`, those of the first touching pair only. Never a box
        contact forgiven: a sole on a virtual box is a collision (`robot.sole`)."""
        phase, boxes = self._box_phase, self._boxes
        if phase is None:
            return []
        checked = self.robot.checked
        out: list[Contact] = []
        for g, b in phase.pairs(self.data, shapes, boxes):
            found = phase.collide(self.data, g, b, boxes)
            if found is None:
                continue
            link, leg, sole = checked.links[g], int(checked.leg[g]), bool(checked.sole[g])
            out += [_contact(c, link, boxes.ids[b], leg, sole) for c in found]
            if first:
                break
        return out

    @staticmethod
    def _standing_mask(standing: np.ndarray | None) -> np.ndarray:
        if standing is None:
            return np.ones(4, dtype=bool)
        return np.asarray(standing, dtype=bool).reshape(4)

    def _patch(self, standing: np.ndarray):
        """leg -> (world centre, squared radius) of its foot patch (its contact ball, after an
        FK), None for a foot not standing; computed for the legs asked about only."""
        omi = self.data.oMi
        balls = self.robot.foot_balls
        cache: dict[int, tuple[np.ndarray, float] | None] = {}

        def patch(leg: int) -> tuple[np.ndarray, float] | None:
            if leg not in cache:
                cache[leg] = (
                    (omi[self._last_joint[leg]].act(self._ball_centres[leg]), balls[leg, 3] ** 2)
                    if standing[leg]
                    else None
                )
            return cache[leg]

        return patch

    def _sync(self, world: CollisionWorld) -> tuple[_PairModel, _PairModel]:
        if world is not self._world or world.version != self._world_version:
            if self._box_phase is None or world is not self._world:
                self._rebuild(world)
            if self._box_phase is not None:
                self._world_version, self._boxes = world._boxes_snapshot()
        assert self._every is not None
        return self._every

    def _rebuild(self, world: CollisionWorld) -> None:
        """The pair models: the shapes against the scene, and against every box unless the
        boxes go through the broad phase (then the scene is all they hold: built once)."""
        robot = self.robot
        version, objs = world._snapshot(boxes=self._box_phase is None)
        normals = world.scene_normals()
        shapes = robot.checked

        def models(ids) -> tuple[_PairModel, _PairModel]:
            strict = _PairModel(robot, ids, objs, normals, soles=False)
            return strict, _PairModel(robot, ids, objs, normals, soles=True)

        self._objs, self._normals = objs, normals
        self._near = {}
        self._every = models(range(shapes.model.ngeoms))
        # Per leg its own shapes, for a swing or a candidate foothold checked alone.
        self._leg_models = [models(np.flatnonzero(shapes.leg == i)) for i in range(4)]
        self._world, self._world_version = world, version


class _PairModel:
    """A coal geometry model of some of the robot's checked shapes against the world: with
    `soles`, the soles against the scene, whose contacts a foot patch may forgive and which
    report every contact (coal's default is a few per pair, in traversal order, and forgiven
    ground contacts must not hide a riser's); else every other pair (a few contacts each)."""

    def __init__(self, robot: Quadruped, shapes, objs, normals, *, soles: bool) -> None:
        checked = robot.checked
        gm = pin.GeometryModel()
        ids = [int(g) for g in shapes]
        for g in ids:
            gm.addGeometryObject(checked.model.geometryObjects[g])
        world_ids = []
        for k, (name, shape, placement) in enumerate(objs):
            label = "scene" if name is None else f"box:{name}"
            go = pin.GeometryObject(f"world/{k}/{label}", 0, 0, placement, shape)
            world_ids.append(gm.addGeometryObject(go))
        self.info: list[tuple[str, str | None, int, bool]] = []
        self.normals: list[np.ndarray | None] = []
        """Per pair, the scene triangles' normals where its contacts may be forgiven."""
        self.sole_leg: list[int] = []
        """Per pair: the leg whose foot patch may forgive its contacts, -1 for none (a shape
        that is no sole, or a sole against a virtual obstacle)."""
        for local, g in enumerate(ids):
            leg, sole = int(checked.leg[g]), bool(checked.sole[g])
            for k, (w, (name, _, _)) in enumerate(zip(world_ids, objs, strict=True)):
                if (sole and name is None) != soles:
                    continue
                gm.addCollisionPair(pin.CollisionPair(local, w))
                self.info.append((checked.links[g], name, leg, sole))
                self.sole_leg.append(leg if soles else -1)
                self.normals.append(normals[k] if soles else None)
        gd = pin.GeometryData(gm)
        with warnings.catch_warnings():
            # Deprecated in coal, but the only switch that makes contacts repeatable: a
            # warm-started GJK makes contact points depend on earlier queries, and plans must
            # be reproducible (a resumed session replans exactly what it showed).
            warnings.simplefilter("ignore", DeprecationWarning)
            for k, req in enumerate(gd.collisionRequests):
                forgiving = self.sole_leg[k] >= 0
                req.num_max_contacts = _ALL_CONTACTS if forgiving else _MAX_CONTACTS
                req.enable_contact = True
                req.enable_cached_gjk_guess = False
        self.model, self.data = gm, gd

    def widen(self, margin: float) -> None:
        """Every pair reports a contact within `margin` (m) of touching, not only on touch."""
        for req in self.data.collisionRequests:
            req.security_margin = float(margin)

    def touches(self, model: pin.Model, data: pin.Data) -> bool:
        """Collide at the joint placements in `data` (after an FK): whether anything touches."""
        if not self.info:
            return False
        pin.updateGeometryPlacements(model, data, self.model, self.data)
        return bool(pin.computeCollisions(self.model, self.data, False))

    def contacts(
        self,
        patches: Callable[[int], tuple[np.ndarray, float] | None] | None,
        max_depth: float | None = None,
    ) -> list[Contact]:
        """The contacts of the last computeCollisions on this model, less a standing foot's
        sole contacts in its foot patch (`patches(leg)`: world centre and squared radius, None
        for a foot in the air; see `robot.sole.standing_contact`); None reports every one. A
        contact deeper than `max_depth` is reported even in the patch."""
        deep = math.inf if max_depth is None else max_depth
        out: list[Contact] = []
        results = self.data.collisionResults  # index it: iterating copies every result
        for k in range(len(self.info)):
            res = results[k]
            if not res.isCollision():
                continue
            link, obstacle, shape_leg, sole = self.info[k]
            leg = self.sole_leg[k]
            patch = None if patches is None or leg < 0 else patches(leg)
            faces = self.normals[k]
            for j in range(res.numContacts()):  # iterating getContacts() is slow
                c = res.getContact(j)
                if (
                    patch is not None
                    and abs(c.penetration_depth) <= deep
                    and standing_contact(c.pos, faces[c.b2], *patch)
                ):
                    continue
                out.append(_contact(c, link, obstacle, shape_leg, sole))
        return out


def _contact(c, link: str, obstacle: str | None, leg: int, sole: bool) -> Contact:
    """A Contact from a coal contact of a robot shape (o1) with a world object (o2)."""
    n = -c.normal  # coal: from o1 (robot) to o2 (world)
    norm = float(np.linalg.norm(n))
    if norm > 0:
        n = n / norm
    return Contact(
        point=c.pos,  # a fresh (3,) array
        normal=n,
        depth=float(abs(c.penetration_depth)),
        link=link,
        obstacle=obstacle,
        leg=leg,
        foot=sole,
    )
