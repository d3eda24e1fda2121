"""The plan as an MCAP file for Foxglove (written with `foxglove-sdk`, Foxglove's own
schemas, protobuf-encoded): the channels of `_foxglove_msgs` with the plan-level ones at the
start time and /tf and /joint_states once per state on the time axis, so the 3D panel plays
the robot walking. Channels: docs/formats.md; a layout: docs/foxglove.md."""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import ExportError
from ._foxglove_msgs import CHANNELS as CHANNELS
from ._foxglove_msgs import ITERATION_SCHEMA as ITERATION_SCHEMA
from ._foxglove_msgs import (
    iteration_rows,
    joint_states,
    make_channels,
    plan_layer_messages,
    robot_link_glbs,
    walk_transforms,
)
from ._foxglove_msgs import weight_cloud_data as weight_cloud_data
from ._links import link_tree
from ._plan import DEFAULT_SPEED, PlanExport, check_prefix, require, state_stamps


def write_mcap(
    plan: PlanExport,
    path: str | os.PathLike[str],
    *,
    speed: float = DEFAULT_SPEED,
    start_ns: int | None = None,
    frame_prefix: str = "",
) -> Path:
    """Write the plan as a Foxglove MCAP file at `path` (overwrites); `frame_prefix` ('plan/')
    goes before every robot frame and every topic but /tf (see _plan.prefixed_topic)."""
    foxglove = require("foxglove", "MCAP")
    fm = require("foxglove.messages", "MCAP")
    require("foxglove.channels", "MCAP")
    prefix = check_prefix(frame_prefix)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    t0, stamps, _ = state_stamps(plan.robot, plan.states, speed, start_ns)
    tree = link_tree(plan.robot)
    glbs = robot_link_glbs(plan.robot, set(tree.links) | {tree.root})

    ctx = foxglove.Context()  # its own context: nothing else logged in this process leaks in
    try:
        writer = foxglove.open_mcap(out, allow_overwrite=True, context=ctx)
    except Exception as exc:  # the SDK raises its own FoxgloveError on I/O problems
        raise ExportError(f"cannot write the MCAP file {out}: {exc}") from exc
    with writer:
        ch = make_channels(foxglove, ctx, prefix)
        for topic, msg in plan_layer_messages(fm, plan, t0, glbs, prefix).items():
            ch[topic].log(msg, log_time=t0)
        for k, row in enumerate(iteration_rows(plan)):
            ch["/hyperguider/iterations"].log(row, log_time=t0 + k * 1_000_000)
        walk = walk_transforms(fm, plan, stamps, prefix)
        joints = joint_states(fm, plan, stamps)
        for stamp_ns, tf, js in zip(stamps, walk, joints, strict=True):
            ch["/tf"].log(tf, log_time=stamp_ns)
            ch["/joint_states"].log(js, log_time=stamp_ns)
    return out
