"""Reading exported plan files back the way a user's tools do (rosbags' reader, mcap's reader
with the protobuf decoder), shared by the export tests."""

from __future__ import annotations

import json

import numpy as np
from scipy.spatial.transform import Rotation


def matrix(t, q) -> np.ndarray:
    """4x4 from a translation (x, y, z fields) and a quaternion (x, y, z, w fields)."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()
    T[:3, 3] = [t.x, t.y, t.z]
    return T


def read_bag(path):
    """(message count per topic, type per topic, {topic: [(log time, message)]})."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    msgs: dict[str, list] = {}
    with Reader(path) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        types = {c.topic: c.msgtype for c in reader.connections}
        for conn, t, raw in reader.messages():
            msgs.setdefault(conn.topic, []).append((t, ts.deserialize_cdr(raw, conn.msgtype)))
    return counts, types, msgs


def read_mcap(path):
    """(schema name per topic, message count per topic, {topic: [(log time, message)]})."""
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    msgs: dict[str, list] = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        protobuf = DecoderFactory()
        summary = reader.get_summary()
        schemas = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        counts = {
            c.topic: summary.statistics.channel_message_counts[c.id]
            for c in summary.channels.values()
        }
        for schema, channel, message in reader.iter_messages():
            if channel.message_encoding == "json":
                decoded = json.loads(message.data)
            else:
                decoded = protobuf.decoder_for(channel.message_encoding, schema)(message.data)
            msgs.setdefault(channel.topic, []).append((message.log_time, decoded))
    return schemas, counts, msgs
