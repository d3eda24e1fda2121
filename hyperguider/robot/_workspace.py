"""Per-thread scratch for one robot (pinocchio Data, collision data) and its contacts with a
CollisionWorld (`_collision_world`).

Collision runs on coal (hpp-fcl's successor, shipped with pinocchio): `pin.computeCollisions`
does forward kinematics, shape placement and every robot-vs-scene narrow phase in one C++ call,
about 6x faster than driving python-fcl object by object (see docs/robots.md)."""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from hyperguider.robot._collision_world import CollisionWorld

if TYPE_CHECKING:
    from hyperguider.robot._model import Quadruped

_MAX_CONTACTS = 4  # per robot shape / world object pair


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


class RobotWorkspace:
    """Scratch buffers for one thread: IK, forward kinematics and collision checks.

    Make one per thread with `Quadruped.workspace()`; never share one between threads."""

    def __init__(self, robot: Quadruped) -> None:
        self.robot = robot
        self.data = robot.model.createData()
        """Pinocchio Data owned by this workspace."""
        self._seed = [np.empty((len(robot._seeds(i)) + 1, 3)) for i in range(4)]
        self._world: CollisionWorld | None = None
        self._world_version = -1
        self._gmodel: pin.GeometryModel | None = None
        self._gdata: pin.GeometryData | None = None
        self._pair_info: list[tuple[str, str | None, int]] = []
        self._foot_pairs: list[int] = []
        self._pair_leg: list[int] = []
        self._any_forgivable = False
        self._feet_active = True

    # -------------------------------------------------------------------------- kinematics
    def leg_ik(
        self, leg_index: int, foot_in_trunk: np.ndarray, q_seed: np.ndarray | None = None
    ) -> tuple[np.ndarray, bool]:
        """Joint angles (3,) within limits putting leg `leg_index`'s foot at a trunk-frame point.

        Newton steps from q_seed (then the stance pose); ok is False when unreachable."""
        robot = self.robot
        target = np.asarray(foot_in_trunk, dtype=float).reshape(3)
        fallback = robot._seeds(leg_index)
        if q_seed is None:
            seeds = fallback
        else:
            seeds = self._seed[leg_index]
            seeds[0] = q_seed
            seeds[1:] = fallback
        q, ok = robot._ik(leg_index, target, seeds)
        return q, bool(ok)

    def full_ik(
        self, trunk_pose: np.ndarray, feet_world: np.ndarray, q_seed: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """(12 joint angles, ok per leg (4,) bool) putting the feet at world points for a 4x4
        world trunk pose. q_seed: 12 joint angles (e.g. the previous state's)."""
        T = np.asarray(trunk_pose, dtype=float)
        feet = np.asarray(feet_world, dtype=float).reshape(4, 3)
        local = (feet - T[:3, 3]) @ T[:3, :3]
        seed = None if q_seed is None else np.asarray(q_seed, dtype=float).reshape(12)
        joints = np.empty(12)
        ok = np.zeros(4, dtype=bool)
        for i in range(4):
            s = None if seed is None else seed[3 * i : 3 * i + 3]
            joints[3 * i : 3 * i + 3], ok[i] = self.leg_ik(i, local[i], s)
        return joints, ok

    def forward(self, q_full: np.ndarray) -> np.ndarray:
        """(4, 3) world foot positions for a pinocchio q (pinocchio's own FK)."""
        model, data = self.robot.model, self.data
        pin.forwardKinematics(model, data, np.asarray(q_full, dtype=float))
        out = np.empty((4, 3))
        for i, leg in enumerate(self.robot.legs):
            out[i] = pin.updateFramePlacement(model, data, leg.foot_frame).translation
        return out

    # --------------------------------------------------------------------------- collision
    def collide(
        self, world: CollisionWorld, q_full: np.ndarray, *, ignore_feet: bool = True
    ) -> list[Contact]:
        """Contacts between the robot at pinocchio configuration q_full and the world.

        With `ignore_feet` (the default) the feet's contact elements are not checked and a
        contact of a last-link shape inside its foot's contact ball is the foot standing, not
        a collision (see `robot.geometry`); every other shape is checked."""
        gmodel, gdata = self._sync(world, ignore_feet)
        if not gmodel.collisionPairs:
            return []
        q = np.asarray(q_full, dtype=float)
        if not pin.computeCollisions(self.robot.model, self.data, gmodel, gdata, q, False):
            return []
        balls = self._foot_ball_centres() if ignore_feet else None
        return self._every.contacts(balls)

    def collides(
        self, world: CollisionWorld, q_full: np.ndarray, *, ignore_feet: bool = True
    ) -> bool:
        """Whether the robot touches the world anywhere `collide` would report."""
        gmodel, gdata = self._sync(world, ignore_feet)
        if not gmodel.collisionPairs:
            return False
        if ignore_feet and self._any_forgivable:
            return bool(self.collide(world, q_full, ignore_feet=True))
        q = np.asarray(q_full, dtype=float)
        return bool(pin.computeCollisions(self.robot.model, self.data, gmodel, gdata, q, True))

    def _foot_ball_centres(self) -> np.ndarray:
        """(4, 4) world centres and radii of the foot contact balls (after an FK)."""
        robot = self.robot
        out = np.empty((4, 4))
        omi = self.data.oMi
        for i, leg in enumerate(robot.legs):
            m = omi[leg.joint_ids[2]]
            out[i, :3] = m.rotation @ robot.foot_balls[i, :3] + m.translation
            out[i, 3] = robot.foot_balls[i, 3]
        return out

    def _sync(
        self, world: CollisionWorld, ignore_feet: bool
    ) -> tuple[pin.GeometryModel, pin.GeometryData]:
        if world is not self._world or world.version != self._world_version:
            self._rebuild(world)
        assert self._gmodel is not None and self._gdata is not None
        if self._feet_active == ignore_feet:  # state differs from what is wanted
            for k in self._foot_pairs:
                if ignore_feet:
                    self._gdata.deactivateCollisionPair(k)
                else:
                    self._gdata.activateCollisionPair(k)
            self._feet_active = not ignore_feet
        return self._gmodel, self._gdata

    def _rebuild(self, world: CollisionWorld) -> None:
        robot = self.robot
        version, objs = world._snapshot()
        every = _PairModel(robot, range(robot.geometry.ngeoms), objs, forgive=True)
        self._every = every
        self._gmodel, self._gdata = every.model, every.data
        self._pair_info, self._foot_pairs = every.info, every.feet
        self._pair_leg = every.pair_leg
        self._any_forgivable = any(v >= 0 for v in every.pair_leg)
        # Per leg: its shapes with the contact element, for swings (a foot in the air may
        # touch nothing), and without it, forgiving the foot ball, for a leg standing.
        self._leg_models = [
            _PairModel(robot, np.flatnonzero(robot.geometry_leg == i), objs, forgive=False)
            for i in range(4)
        ]
        self._stance_models = [
            _PairModel(
                robot,
                np.flatnonzero((robot.geometry_leg == i) & ~robot.geometry_is_foot),
                objs,
                forgive=True,
            )
            for i in range(4)
        ]
        self._feet_active = True
        self._world, self._world_version = world, version

    def collide_leg(
        self, world: CollisionWorld, q_full: np.ndarray, leg: int, *, standing: bool = False
    ) -> list[Contact]:
        """Contacts of one leg's shapes with the world. A swing leg (`standing=False`) is
        checked with its foot's contact element, since a foot in the air may touch nothing;
        a standing leg as `collide` checks it."""
        self._sync(world, True)
        pm = (self._stance_models if standing else self._leg_models)[leg]
        if not pm.model.collisionPairs:
            return []
        q = np.asarray(q_full, dtype=float)
        if not pin.computeCollisions(self.robot.model, self.data, pm.model, pm.data, q, False):
            return []
        return pm.contacts(self._foot_ball_centres() if standing else None)


class _PairModel:
    """A coal geometry model of some robot shapes against every world object."""

    def __init__(self, robot: Quadruped, shapes, objs, *, forgive: bool) -> None:
        gm = pin.GeometryModel()
        ids = [int(g) for g in shapes]
        for g in ids:
            gm.addGeometryObject(robot.geometry.geometryObjects[g])
        world_ids = []
        for k, (name, shape, placement) in enumerate(objs):
            label = "scene" if name is None else f"box:{name}"
            go = pin.GeometryObject(f"world/{k}/{label}", 0, 0, placement, shape)
            world_ids.append(gm.addGeometryObject(go))
        self.info: list[tuple[str, str | None, int]] = []
        self.pair_leg: list[int] = []
        self.feet: list[int] = []
        for local, g in enumerate(ids):
            for w, (name, _, _) in zip(world_ids, objs, strict=True):
                gm.addCollisionPair(pin.CollisionPair(local, w))
                # A stance foot touches the scene by design, but never a virtual obstacle.
                if forgive and robot.geometry_is_foot[g] and name is None:
                    self.feet.append(len(self.info))
                self.info.append((robot.geometry_links[g], name, int(robot.geometry_leg[g])))
                # Contacts of a last-link shape near the foot may be forgiven (see collide).
                on_last = bool(robot.geometry_on_last_link[g]) and not robot.geometry_is_foot[g]
                self.pair_leg.append(int(robot.geometry_leg[g]) if forgive and on_last else -1)
        gd = pin.GeometryData(gm)
        with warnings.catch_warnings():
            # Deprecated in coal, but the only switch that makes contacts repeatable: a
            # warm-started GJK makes contact points depend on earlier queries, and plans must
            # be reproducible (a resumed session replans exactly what it showed).
            warnings.simplefilter("ignore", DeprecationWarning)
            for req in gd.collisionRequests:
                req.num_max_contacts = _MAX_CONTACTS
                req.enable_contact = True
                req.enable_cached_gjk_guess = False
        self.model, self.data = gm, gd

    def contacts(self, balls: np.ndarray | None) -> list[Contact]:
        """The contacts of the last computeCollisions on this model, less those inside the
        foot contact balls `balls` ((4, 4) world centres and radii) where forgiven."""
        out: list[Contact] = []
        for k, res in enumerate(self.data.collisionResults):
            if not res.isCollision():
                continue
            link, obstacle, shape_leg = self.info[k]
            leg = self.pair_leg[k]
            for c in res.getContacts():
                point = np.array(c.pos, dtype=float)
                if balls is not None and leg >= 0:
                    if np.linalg.norm(point - balls[leg, :3]) <= balls[leg, 3]:
                        continue
                n = -np.asarray(c.normal, dtype=float)  # coal: from o1 (robot) to o2 (world)
                norm = float(np.linalg.norm(n))
                if norm > 0:
                    n = n / norm
                out.append(
                    Contact(
                        point=point,
                        normal=n,
                        depth=float(abs(c.penetration_depth)),
                        link=link,
                        obstacle=obstacle,
                        leg=shape_leg,
                    )
                )
        return out
