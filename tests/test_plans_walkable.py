"""Plans a real robot could walk: every built-in robot up stairs10, go1 through a doorway, and
a real-mesh floor of double-sided and downward-facing triangles, each path replayed by the
independent validator (no non-foot shape more than 5 mm in the scene, >= 3 feet down), and
every state's centre of mass 1 cm inside its standing feet with no standing joint jumping."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import trimesh
from path_validator import PathValidator, states_document
from scipy.spatial import ConvexHull

from hyperguider import Session
from hyperguider.robot import list_robots, package_share_dir


def _validate(session):
    mesh = session.world.mesh
    v = PathValidator(
        str(session.robot.urdf_path), [str(package_share_dir())], mesh.vertices, mesh.faces
    )
    docs, names = states_document(session.robot, session.result.states)
    return v.check(docs, names)


def _balance_and_continuity(robot, states):
    """(the smallest centre-of-mass margin inside the standing feet's polygon, the largest
    joint change of a leg standing in two consecutive states), from pinocchio's centre of
    mass over all links and scipy's hull, not the planner's own balance code."""
    data = robot.model.createData()
    margins, jumps = [], [0.0]
    for k, st in enumerate(states):
        standing = np.asarray(st.on_surface, bool).copy()
        if st.swing >= 0:
            standing[st.swing] = False
        assert standing.sum() >= 3, k
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = st.rotation, st.position
        com = pin.centerOfMass(robot.model, data, robot.configuration(T, st.joints))
        hull = ConvexHull(st.feet[standing, :2])
        margins.append(float(-(hull.equations[:, :2] @ com[:2] + hull.equations[:, 2]).max()))
        if k:
            prev = states[k - 1]
            both = standing & np.asarray(prev.on_surface, bool) & (np.arange(4) != prev.swing)
            jump = np.abs(np.asarray(st.joints) - prev.joints).max(axis=1)
            jumps.append(float(jump[both].max()) if both.any() else 0.0)
    return min(margins), max(jumps)


def _assert_walkable(session, result):
    its = result.iterations
    assert result.converged and its[-1].reached_goal, (
        [it.requests for it in its],
        its[-1].partial_reason,
    )
    report = _validate(session)
    assert not report.failures, [(f.index, f.worst_shape, f.penetration) for f in report.failures]
    assert report.min_support >= 3
    # Quasi-static: the centre of mass at least 1 cm inside the standing feet in every state,
    # and no standing leg's joint jumps (a knee flipping while its foot is planted).
    margin, jump = _balance_and_continuity(session.robot, session.result.states)
    assert margin >= 0.01 and jump <= 0.6, (margin, jump)


@pytest.mark.slow
@pytest.mark.parametrize("robot", [name for name, _ in list_robots()])
def test_every_builtin_robot_climbs_stairs10_soundly(robot):
    with Session("stairs10", robot, autoplan=False) as s:
        _assert_walkable(s, s.learn(10))


def test_go1_passes_a_045_m_doorway():
    with Session("doorway", autoplan=False) as s:
        result = s.learn(10)
        _assert_walkable(s, result)
        # It went through the doorway (y in [0.375, 0.825] at x = 0), not round the wall.
        trunk = np.array([st.position for st in s.result.states])
        at_wall = trunk[np.argmin(np.abs(trunk[:, 0]))]
        assert 0.375 < at_wall[1] < 0.825


def _sketchup_floor(path):
    """A floor of coincident triangle pairs with opposite normals, a 0.1 m step up to a
    platform modelled as single downward-facing triangles, and a double-sided riser."""

    def quad(x0, x1, y0, y1, z):
        v = np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]], dtype=float)
        return v, np.array([[0, 1, 2], [0, 2, 3]])

    floor_v, floor_f = quad(-1.5, 1.5, -1.2, 1.2, 0.0)
    plat_v, plat_f = quad(1.5, 3.0, -1.2, 1.2, 0.1)
    riser_v = np.array([[1.5, -1.2, 0], [1.5, 1.2, 0], [1.5, 1.2, 0.1], [1.5, -1.2, 0.1]])
    parts = [
        (floor_v, np.vstack([floor_f, floor_f[:, ::-1]])),
        (plat_v, plat_f[:, ::-1]),  # faces down only
        (riser_v, np.vstack([floor_f, floor_f[:, ::-1]])),
    ]
    verts, faces, off = [], [], 0
    for v, f in parts:
        verts.append(v)
        faces.append(f + off)
        off += len(v)
    mesh = trimesh.Trimesh(np.vstack(verts), np.vstack(faces), process=False)
    assert (mesh.face_normals[:, 2] < -0.99).sum() == 4  # two down on the floor, two on top
    mesh.export(path)


@pytest.mark.parametrize("ground", [False, True], ids=["mesh-only", "ground-coincides"])
def test_mesh_with_double_sided_floor_triangles_plans_and_converges(tmp_path, ground):
    _sketchup_floor(tmp_path / "floor.obj")
    slab = "[scene.ground]\nmin = [-1.5, -1.2]\nmax = [3.0, 1.2]\n" if ground else ""
    (tmp_path / "s.toml").write_text(
        f"""[scene]
voxel_size = 0.05
{slab}[scene.start]
position = [-0.8, 0.0, 0.28]
[scene.goal]
position = [2.4, 0.0, 0.38]
[[mesh]]
file = "floor.obj"
fill = false
"""
    )
    with Session(str(tmp_path / "s.toml"), autoplan=False) as s:
        result = s.learn(10)
        _assert_walkable(s, result)
        # The feet stood on the platform's downward-facing triangles at the end.
        assert np.allclose(s.result.states[-1].feet[:, 2], 0.1 + s.robot.sole_offset, atol=1e-6)


def test_exported_path_document_passes_the_validator(tmp_path):
    """`hyperguider plan --path` writes the states; the validator replays the file itself
    (legs in the document's order, joints by the document's joint names), with the operator's
    box as a solid box in its own copy of the scene."""
    import json

    from hyperguider.cli import main
    from hyperguider.robot import urdf_path
    from hyperguider.scene import load_scene

    out = tmp_path / "path.json"
    rc = main(["plan", "--scene", "stairs10", "--obstacle=-0.5,0.3,0.15,0.3,0.3,0.3",
               "--path", str(out)])  # fmt: skip
    assert rc in (0, None)
    doc = json.loads(out.read_text())
    assert doc["format"] == "hyperguider-path" and doc["legs"] == ["FL", "FR", "RL", "RR"]
    mesh = load_scene("stairs10").combined_mesh()
    boxes = [(b["center"], b["size"], b.get("yaw", 0.0)) for b in doc["obstacles"]]
    assert len(boxes) == 1
    v = PathValidator(
        str(urdf_path(doc["robot"])), [str(package_share_dir())], mesh.vertices, mesh.faces, boxes
    )
    report = v.check(doc["states"], doc["joint_names"])
    assert len(report.states) == len(doc["states"]) > 100
    assert not report.failures and report.min_support >= 3
