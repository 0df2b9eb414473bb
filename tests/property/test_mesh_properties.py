"""Mesh obstacles: every reported success keeps out of the meshes, checked independently.

The scenes are random: a closed mesh made by trimesh (sphere, torus, cylinder, capsule, box),
written as STL, OBJ or PLY, placed at a random position, rotation and scale beside a box; the
planner (ESACO, point only) plans across it. The check shares no code with core.mesh: trimesh's
signed distance (its own closest-point search, not python-fcl) at points sampled densely along
the final path, which must all be outside the mesh by at least the clearance.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from core import scenario as sc
from core.mesh import MeshError, load_mesh

ROOT = Path(__file__).resolve().parents[2]
SHAPES = ("sphere", "torus", "cylinder", "capsule", "box")


def make_mesh(shape: str) -> trimesh.Trimesh:
    if shape == "sphere":
        return trimesh.creation.icosphere(subdivisions=2, radius=3.0)
    if shape == "torus":
        return trimesh.creation.torus(major_radius=4.0, minor_radius=1.2)
    if shape == "cylinder":
        return trimesh.creation.cylinder(radius=2.5, height=8.0)
    if shape == "capsule":
        return trimesh.creation.capsule(height=6.0, radius=2.0)
    return trimesh.creation.box(extents=(4.0, 7.0, 5.0))


def scene_text(mesh_file: str, pos, rpy, scale, seed: int) -> str:
    return f"""
format = "esaco-scenario/1"
name = "random-mesh"
units = "cm"
[workspace]
min = [0, 0, 0]
max = [24, 24, 18]
resolution = 1.5
clearance = 0.6
[start]
position = [1.5, 1.5, 1.5]
[goal]
position = [22.5, 22.5, 16.5]
[[obstacles]]
name = "fixture"
mesh = "{mesh_file}"
position = [{pos[0]}, {pos[1]}, {pos[2]}]
rpy_deg = [{rpy[0]}, {rpy[1]}, {rpy[2]}]
scale = {scale}
[[obstacles]]
name = "box"
min = [16, 4, 0]
max = [20, 9, 9]
[planner]
algorithm = "esaco"
ants = 12
iterations = 12
seed = {seed}
[arm]
preset = "none"
"""


def dense(path: np.ndarray, step: float) -> np.ndarray:
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, math.ceil(np.linalg.norm(b - a) / step))
        out.append(a + (b - a) * (np.arange(1, n + 1)[:, None] / n))
    return np.vstack(out)


@settings(
    max_examples=12,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(
    shape=st.sampled_from(SHAPES),
    ext=st.sampled_from((".stl", ".obj", ".ply")),
    pos=st.tuples(st.floats(7, 17), st.floats(7, 17), st.floats(4, 12)),
    rpy=st.tuples(st.floats(-180, 180), st.floats(-90, 90), st.floats(-180, 180)),
    scale=st.floats(0.6, 1.6),
    seed=st.integers(0, 1000),
)
def test_every_success_is_clear_of_the_mesh_by_an_independent_check(
    tmp_path_factory, shape, ext, pos, rpy, scale, seed
):
    from core.planners import plan

    folder = tmp_path_factory.mktemp("mesh")
    make_mesh(shape).export(folder / f"fixture{ext}")
    f = folder / "scene.toml"
    f.write_text(scene_text(f"fixture{ext}", pos, rpy, scale, seed))
    try:
        s = sc.load(f)
    except sc.ScenarioError as e:  # a random placement over the start or goal: not a scene
        assert any("mesh fixture" in line for line in e.lines()), e
        return
    r = plan(s, arm=False)
    if not r.success:
        return
    # The mesh as placed, rebuilt here from the file with trimesh alone.
    m = trimesh.load(folder / f"fixture{ext}", force="mesh")
    T = trimesh.transformations.euler_matrix(*np.radians(rpy), axes="sxyz")
    m.apply_scale(scale)
    m.apply_transform(T)
    m.apply_translation(pos)
    clearance_cm = 0.6
    pts_cm = dense(r.path * 100, 0.05)
    sd = trimesh.proximity.signed_distance(m, pts_cm)  # > 0 inside, < 0 outside
    assert np.all(sd < 0), "a point of the path is inside the mesh"
    # the path keeps more than the clearance (less the sampling's own half step)
    assert np.min(-sd) >= clearance_cm - 1e-6, np.min(-sd)


def test_the_shipped_mesh_scene_plans_clear_of_its_stl_fixture():
    from core.planners import plan

    s = sc.load(ROOT / "scenarios" / "mesh-fixture.toml")
    assert [mo.name for mo in s.meshes] == ["ring"]
    r = plan(s, arm=False)
    assert r.success, r.message
    m = trimesh.load(ROOT / "scenarios" / "meshes" / "fixture.stl", force="mesh")
    m.apply_translation([12, 12, 0])
    sd = trimesh.proximity.signed_distance(m, dense(r.path * 100, 0.05))
    assert np.all(sd < 0) and np.min(-sd) >= 0.5 - 1e-6


def test_touching_the_clearance_of_a_mesh_is_a_collision():
    from core.planners import make_problem

    s = sc.load(ROOT / "scenarios" / "mesh-fixture.toml")
    c = make_problem(s, arm=False).checker
    # the ring's lowest point is at z = 1.5 cm below (12, 12); clearance 0.5 cm
    z_touch = 0.015 - 0.005
    assert not c.points_free(np.array([[0.12, 0.12, z_touch]]))[0]
    assert c.points_free(np.array([[0.12, 0.12, z_touch - 1e-5]]))[0]
    assert not c.segment_free([0.12, 0.05, z_touch], [0.12, 0.14, z_touch])
    assert c.segment_free([0.12, 0.05, z_touch - 1e-5], [0.12, 0.14, z_touch - 1e-5])
    # through the ring's hole (radius 3 cm, less the clearance), along its axis
    assert c.segment_free([0.12, 0.0, 0.075], [0.12, 0.15, 0.075])
    assert not c.segment_free([0.12, 0.0, 0.05], [0.12, 0.15, 0.05])
    # a segment wholly inside the ring's tube (never near its surface) is not free either
    assert not c.segment_free([0.12, 0.1199, 0.03], [0.12, 0.1201, 0.03])


def _open_box() -> trimesh.Trimesh:
    box = trimesh.creation.box(extents=(4, 4, 4))
    return trimesh.Trimesh(box.vertices, box.faces[1:], process=False)  # one triangle missing


def _write_scene(tmp_path: Path, mesh_file: str) -> Path:
    f = tmp_path / "scene.toml"
    f.write_text(scene_text(mesh_file, (12, 12, 8), (0, 0, 0), 1.0, 1))
    return f


@pytest.mark.parametrize(
    "what,make,words",
    [
        ("open", lambda p: _open_box().export(p), "not closed"),
        ("empty", lambda p: p.write_text("solid empty\nendsolid empty\n"), "empty"),
        ("garbage", lambda p: p.write_bytes(b"\x00\x01 not a mesh at all" * 3), "fixture.stl"),
        ("missing", lambda p: None, "no such file"),
    ],
)
def test_a_bad_mesh_is_one_error_naming_the_file(tmp_path, what, make, words):
    make(tmp_path / "fixture.stl")
    f = _write_scene(tmp_path, "fixture.stl")
    with pytest.raises(sc.ScenarioError) as e:
        sc.load(f)
    lines = e.value.lines()
    assert len(lines) == 1, lines
    assert "obstacles[0] (fixture).mesh" in lines[0] and "fixture.stl" in lines[0]
    assert words in lines[0], lines[0]


def test_load_mesh_refuses_an_unknown_extension(tmp_path):
    (tmp_path / "f.step").write_text("x")
    with pytest.raises(MeshError, match="not a mesh file"):
        load_mesh(tmp_path / "f.step")


def test_a_mesh_scene_saved_elsewhere_loads_back_equal_with_the_same_mesh(tmp_path):
    s = sc.load(ROOT / "scenarios" / "mesh-fixture.toml")
    out = tmp_path / "copy.toml"
    sc.save(s, out)
    back = sc.load(out)
    assert back == s
    # the saved file names the mesh relative to its own folder
    assert (
        back.meshes[0].path.resolve() == (ROOT / "scenarios" / "meshes" / "fixture.stl").resolve()
    )
    assert not Path(back.meshes[0].file).is_absolute()
