"""Plans a real robot could walk: every built-in robot up stairs10, go1 through a doorway, and
a real-mesh floor of double-sided and downward-facing triangles, each path replayed by the
independent validator (no non-foot shape more than 5 mm in the scene, >= 3 feet down)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from path_validator import PathValidator, states_document

from hyperguider import Session
from hyperguider.robot import list_robots, package_share_dir


def _validate(session):
    mesh = session.world.mesh
    v = PathValidator(
        str(session.robot.urdf_path), [str(package_share_dir())], mesh.vertices, mesh.faces
    )
    docs, names = states_document(session.robot, session.result.states)
    return v.check(docs, names)


def _assert_walkable(session, result):
    its = result.iterations
    assert result.converged and its[-1].reached_goal, (
        [it.requests for it in its],
        its[-1].partial_reason,
    )
    report = _validate(session)
    assert not report.failures, [(f.index, f.worst_shape, f.penetration) for f in report.failures]
    assert report.min_support >= 3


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
