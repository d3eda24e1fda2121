"""Every link's pose along the path, from the URDF tree (pinocchio frames): what tf and
Foxglove need to pose each link mesh while the robot walks."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin


@dataclass(frozen=True)
class LinkTree:
    """The URDF's links as a tree: the root link (posed in the world) and every other link
    with its parent link."""

    root: str
    links: tuple[str, ...]
    """Child links, in pinocchio's frame order."""
    parents: tuple[str, ...]
    """Parent link of each of `links`."""
    fixed: tuple[bool, ...]
    """Whether each of `links` hangs from its parent by a fixed joint (its transform never
    changes: what ROS publishes once on /tf_static)."""
    _root_id: int
    _ids: tuple[int, ...]
    _parent_ids: tuple[int, ...]


def link_tree(robot) -> LinkTree:
    model = robot.model
    body = pin.FrameType.BODY
    root = int(robot.trunk_frame)
    ids, parent_ids = [], []
    for fid, frame in enumerate(model.frames):
        if frame.type != body or fid == root:
            continue
        p = frame.parentFrame
        while p > 0 and model.frames[p].type != body:
            p = model.frames[p].parentFrame
        if model.frames[p].type != body:
            continue  # hangs from the universe, not from the robot
        ids.append(fid)
        parent_ids.append(int(p))
    names = [f.name for f in model.frames]
    return LinkTree(
        root=names[root],
        links=tuple(names[i] for i in ids),
        parents=tuple(names[i] for i in parent_ids),
        # Same moving joint above both: pinocchio folded a fixed URDF joint between them.
        fixed=tuple(
            model.frames[c].parentJoint == model.frames[p].parentJoint
            for c, p in zip(ids, parent_ids, strict=True)
        ),
        _root_id=root,
        _ids=tuple(ids),
        _parent_ids=tuple(parent_ids),
    )


def link_transforms(robot, tree: LinkTree, states) -> tuple[np.ndarray, np.ndarray]:
    """(root (S, 4, 4) in the world, links (S, L, 4, 4) each relative to its parent) for every
    state: the trunk pose and one forward-kinematics pass per state."""
    model = robot.model
    data = model.createData()  # own scratch: exports may run beside the planner thread
    S, L = len(states), len(tree.links)
    root = np.zeros((S, 4, 4))
    rel = np.zeros((S, L, 4, 4))
    for k, s in enumerate(states):
        T = np.eye(4)
        T[:3, :3] = np.asarray(s.rotation, dtype=float)
        T[:3, 3] = np.asarray(s.position, dtype=float)
        q = robot.configuration(T, np.asarray(s.joints, dtype=float))
        pin.framesForwardKinematics(model, data, q)
        root[k] = data.oMf[tree._root_id].homogeneous
        for i, (c, p) in enumerate(zip(tree._ids, tree._parent_ids, strict=True)):
            rel[k, i] = data.oMf[p].actInv(data.oMf[c]).homogeneous
    return root, rel
