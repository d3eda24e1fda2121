"""Draw an exported MCAP the way Foxglove's 3D panel would, without Foxglove: the /scene
triangles, the /robot glTF models turned +90° about X (what Foxglove does to every glTF) and
placed by the file's own /tf at one state, and both paths. Reads only the file.

    python docs/foxglove_preview.py run.mcap docs/img/foxglove-preview.png [state fraction]
"""

from __future__ import annotations

import io
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import trimesh  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from mcap_protobuf.decoder import DecoderFactory  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

TURN = Rotation.from_euler("x", 90, degrees=True).as_matrix()


def read(path):
    msgs: dict[str, list] = {}
    with open(path, "rb") as f:
        dec = DecoderFactory()
        for schema, channel, message in make_reader(f).iter_messages():
            if channel.message_encoding == "protobuf":
                msgs.setdefault(channel.topic, []).append(
                    dec.decoder_for("protobuf", schema)(message.data)
                )
    return msgs


def matrix(t, q):
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()
    T[:3, 3] = [t.x, t.y, t.z]
    return T


def main(src: str, out: str, fraction: float = 0.5) -> None:
    msgs = read(src)
    tfs = msgs["/tf"][int(fraction * (len(msgs["/tf"]) - 1))].transforms
    parent = {t.child_frame_id: t.parent_frame_id for t in tfs}
    local = {t.child_frame_id: matrix(t.translation, t.rotation) for t in tfs}

    def world(frame):
        return local[frame] if parent[frame] not in local else world(parent[frame]) @ local[frame]

    fig = plt.figure(figsize=(10, 6), dpi=110)
    ax = fig.add_subplot(projection="3d")
    for tri in msgs["/scene"][0].entities[0].triangles:
        p = np.array([[q.x, q.y, q.z] for q in tri.points])
        faces = p[np.asarray(tri.indices).reshape(-1, 3)]
        c = (tri.color.r, tri.color.g, tri.color.b, 0.35)
        ax.add_collection3d(Poly3DCollection(faces, facecolor=c, edgecolor=(0, 0, 0, 0.08)))
    robot_pts = []
    for e in msgs["/robot"][0].entities:
        scene = trimesh.load(io.BytesIO(e.models[0].data), file_type="glb", force="scene")
        mesh = scene.to_geometry()
        T = world(e.frame_id)
        v = (np.asarray(mesh.vertices) @ TURN.T) @ T[:3, :3].T + T[:3, 3]
        robot_pts.append(v)
        ax.add_collection3d(
            Poly3DCollection(v[mesh.faces], facecolor=(0.25, 0.25, 0.3, 1.0), linewidth=0)
        )
    for topic, color in (("/global_path", "#3070ff"), ("/local_path", "#ff3030")):
        p = np.array([[q.position.x, q.position.y, q.position.z] for q in msgs[topic][0].poses])
        ax.plot(p[:, 0], p[:, 1], p[:, 2], color=color, linewidth=1.5)
    r = np.concatenate(robot_pts)
    centre, half = r.mean(axis=0), 0.6
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half * 0.6, centre[2] + half * 0.6)
    ax.set_box_aspect((1, 1, 0.6))
    ax.view_init(elev=20, azim=-60)
    name = Path(src).name
    ax.set_title(f"{name}: /robot glTF turned +90° about X, posed by /tf (state {fraction:g})")
    fig.tight_layout()
    fig.savefig(out)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], float(sys.argv[3]) if len(sys.argv) > 3 else 0.5)
