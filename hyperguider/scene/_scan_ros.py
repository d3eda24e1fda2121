"""sensor_msgs/msg/PointCloud2 from a ROS 2 recording: a bag folder (sqlite3 or MCAP storage),
or a single `.mcap` or `.db3` file, read with rosbags (no ROS install).

The entry's `topic` names the clouds (default: the recording's only PointCloud2 topic) and
`time` a window in seconds after the recording's first message (by log time, as `ros2 bag
play --start-offset` and Foxglove's timeline count). Every cloud in the window is carried by
/tf and /tf_static, at its header stamp, into `frame` (default: the root of its tf tree, e.g.
`map` or `odom`), so a robot's walk adds up to one map. A recording without /tf is taken as
it is; with /tf, a cloud frame that /tf does not connect to `frame` is an error.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hyperguider.errors import SceneError
from hyperguider.scene._placement import apply
from hyperguider.scene._scan_formats import one_line, optional
from hyperguider.scene._scan_tf import FrameError, TfTree
from hyperguider.scene._schema import Context

CLOUD = "sensor_msgs/msg/PointCloud2"
TF = "tf2_msgs/msg/TFMessage"
TF_TOPICS = ("/tf", "/tf_static")

_DATATYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}
"""sensor_msgs/msg/PointField datatype -> numpy type."""


def cloud_xyz(msg) -> np.ndarray:
    """(N, 3) float64 x, y, z of a PointCloud2 message; ValueError naming what is wrong
    (a missing field, an unknown datatype, data shorter than its size)."""
    fields = {f.name: f for f in msg.fields}
    for axis in "xyz":
        if axis not in fields:
            raise ValueError(f"no field {axis!r} (fields: {', '.join(fields) or 'none'})")
    end = ">" if msg.is_bigendian else "<"
    formats, offsets = [], []
    for axis in "xyz":
        f = fields[axis]
        if f.datatype not in _DATATYPES:
            raise ValueError(f"field {axis!r} has unknown datatype {f.datatype}")
        dtype = np.dtype(end + _DATATYPES[f.datatype])
        if f.offset + dtype.itemsize > msg.point_step:
            raise ValueError(f"field {axis!r} lies past point_step {msg.point_step}")
        formats.append(dtype)
        offsets.append(f.offset)
    n = msg.width * msg.height
    if n == 0:
        return np.empty((0, 3))
    if msg.row_step < msg.width * msg.point_step:
        raise ValueError(f"row_step {msg.row_step} < width x point_step")
    data = np.asarray(msg.data, dtype=np.uint8)
    need = (msg.height - 1) * msg.row_step + msg.width * msg.point_step
    if len(data) < need:
        raise ValueError(f"{len(data)} bytes of data for {n} points of {need} (truncated)")
    point = np.dtype(
        {"names": list("xyz"), "formats": formats, "offsets": offsets, "itemsize": msg.point_step}
    )
    rows = [
        np.frombuffer(data, point, count=msg.width, offset=r * msg.row_step)
        for r in range(msg.height)
    ]
    pts = np.concatenate(rows)
    return np.column_stack([pts[a].astype(np.float64) for a in "xyz"])


def read(ctx: Context, path: str, file: Path, e: dict, voxel: float) -> tuple[np.ndarray, dict]:
    """The clouds of `topic` in the time window, in `frame`."""
    rosbag2 = optional(ctx, path, file, "rosbags.rosbag2", "a ROS 2 bag or MCAP file")
    typesys = optional(ctx, path, file, "rosbags.typesys", "a ROS 2 bag or MCAP file")
    store = typesys.get_typestore(typesys.Stores.ROS2_HUMBLE)
    try:
        reader = rosbag2.Reader(file)
        reader.open()
    except Exception as exc:  # rosbags raises ReaderError, sqlite3 and mcap errors
        raise ctx.error(f"{path}.file", f"cannot read {file}: {one_line(exc)}") from exc
    try:
        return _read(ctx, path, file, e, reader, store)
    except SceneError:
        raise
    except Exception as exc:  # a truncated storage file fails while reading messages
        raise ctx.error(f"{path}.file", f"cannot read {file}: {one_line(exc)}") from exc
    finally:
        reader.close()


def _read(ctx: Context, path: str, file: Path, e: dict, reader, store) -> tuple[np.ndarray, dict]:
    topic = _topic(ctx, path, file, e["topic"], reader.connections)
    conns = [c for c in reader.connections if c.topic == topic]
    start, stop, window = reader.start_time, reader.end_time + 1, ""
    if e["time"] is not None:
        t0, t1 = e["time"]
        if not t0 < t1:
            raise ctx.error(f"{path}.time", f"needs from < to, got {list(e['time'])}")
        start, stop = reader.start_time + round(t0 * 1e9), reader.start_time + round(t1 * 1e9)
        window = f" in {t0:g}-{t1:g} s"
    tf = TfTree()
    tf_conns = [c for c in reader.connections if c.topic in TF_TOPICS and c.msgtype == TF]
    for c, _, raw in reader.messages(tf_conns):
        tf.add(store.deserialize_cdr(raw, c.msgtype), static=c.topic == "/tf_static")
    target, known = e["frame"], set(tf.frames())
    if target is not None and tf and target not in known:
        raise ctx.error(
            f"{path}.frame", f"no frame {target!r} in the /tf of {file.name} ({_list(tf)})"
        )
    clouds, frames, count = [], set(), 0
    for c, log_ns, raw in reader.messages(conns, start=start, stop=stop):
        msg = store.deserialize_cdr(raw, c.msgtype)
        at = f"{topic} message at {(log_ns - reader.start_time) / 1e9:.3f} s"
        try:
            xyz = cloud_xyz(msg)
        except ValueError as exc:
            raise ctx.error(f"{path}.topic", f"{file.name}: {at}: {exc}") from None
        count += 1
        frame = msg.header.frame_id.lstrip("/")
        frames.add(frame)
        if tf:
            if frame not in known and frame != target:
                raise ctx.error(
                    f"{path}.frame",
                    f"{file.name}: {at} is in frame {frame!r}, which its /tf does not name "
                    f"({_list(tf)})",
                )
            want = target or tf.root(frame)
            if frame != want:
                stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
                try:
                    xyz = apply(xyz, tf.matrix(want, frame, stamp))
                except (FrameError, ValueError) as exc:
                    raise ctx.error(
                        f"{path}.frame",
                        f"{file.name}: {at} is in frame {frame!r}, and /tf does not carry it "
                        f"into {want!r} ({_list(tf)}): {exc}",
                    ) from None
            target = want
        elif target is not None and frame != target:
            raise ctx.error(
                f"{path}.frame",
                f"{file.name} has no /tf to carry {topic}'s frame {frame!r} into {target!r}",
            )
        clouds.append(xyz)
    if count == 0:
        key = f"{path}.time" if window else f"{path}.topic"
        raise ctx.error(key, f"{file.name} has no message on {topic}{window}")
    points = np.concatenate(clouds)
    if len(points) == 0:
        raise ctx.error(f"{path}.topic", f"the {count} clouds on {topic}{window} are empty")
    out_frame = target or next(iter(frames))
    source = f"{count} PointCloud2 on {topic}{window}, in frame {out_frame!r}"
    info = {"format": "ros", "source": source, "topic": topic, "messages": count}
    return points, {**info, "frame": out_frame, "cloud_frames": sorted(frames)}


def _topic(ctx: Context, path: str, file: Path, topic: str | None, connections) -> str:
    clouds = sorted({c.topic for c in connections if c.msgtype == CLOUD})
    types = {c.topic: c.msgtype for c in connections}
    listed = ", ".join(clouds) or "none"
    if topic is None:
        if len(clouds) == 1:
            return clouds[0]
        raise ctx.error(
            f"{path}.topic",
            f"{file.name} has {len(clouds)} PointCloud2 topics ({listed}): name one as topic",
        )
    if topic not in types:
        message = f"{file.name} has no topic {topic} (PointCloud2 topics: {listed})"
        raise ctx.error(f"{path}.topic", message)
    if types[topic] != CLOUD:
        raise ctx.error(f"{path}.topic", f"{topic} in {file.name} is {types[topic]}, not {CLOUD}")
    return topic


def _list(tf: TfTree) -> str:
    names = tf.frames()
    return "frames: " + ", ".join(names[:12]) + (", ..." if len(names) > 12 else "")


__all__ = ["cloud_xyz", "read"]
