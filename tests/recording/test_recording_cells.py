"""Recordings of real arms and cells: a URDF arm's collision meshes move with its joints, and
mesh obstacles are drawn as meshes; read back from the real .rrd with rerun's reader."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from core import scenario as sc
from core.arm import urdf
from core.interfaces import ArmTrajectory
from core.recording import Recorder
from tests.recording import readback

REPO = Path(__file__).resolve().parents[2]


def test_a_urdf_arm_is_recorded_as_its_meshes_moving_with_the_joints(tmp_path):
    from core.arm.pipeline import arm_of

    scene = sc.load(REPO / "scenarios" / "panda-shelf.toml")
    arm = arm_of(scene)
    rng = np.random.default_rng(2)
    t = np.linspace(0.0, 1.0, 9)
    q = np.asarray(arm.home) + np.cumsum(rng.normal(scale=0.05, size=(9, arm.n)), axis=0)
    q = np.clip(q, arm.lower, arm.upper)
    traj = ArmTrajectory(t, q, arm.joint_names)
    path = tmp_path / "panda.rrd"
    with Recorder(path) as rec:
        run = rec.new_run("esaco", 1)
        rec.arm_trajectory(run, traj, scene)
    got = readback.entities(path)
    names = [n for n, _, _ in urdf.display_meshes(arm)]
    assert {f"/runs/{run}/arm/{n}" for n in names} <= got
    assert {f"/runs/{run}/joints/{n}" for n in arm.joint_names} <= got
    origin = np.asarray(scene.workspace.origin_in_base)
    poses = urdf.display_poses(arm, q)
    for g, n in enumerate(names):
        times, tr = readback.rows(path, f"/runs/{run}/arm/{n}", "Transform3D:translation", "time")
        assert np.allclose(times, t)
        want = (poses[:, g, :3, 3] - origin) * 100
        assert np.allclose(np.asarray(tr).reshape(-1, 3), want, atol=1e-4)
        _, verts = readback.rows(path, f"/runs/{run}/arm/{n}", "Mesh3D:vertex_positions")
        assert len(verts) == 1 and len(verts[0]) == len(urdf.display_meshes(arm)[g][1])
    _, q1 = readback.scalars(path, f"/runs/{run}/joints/{arm.joint_names[0]}", "time")
    assert np.allclose(q1, np.degrees(q[:, 0]), atol=1e-4)


def test_a_mesh_obstacle_is_recorded_as_its_placed_mesh(tmp_path):
    scene = sc.load(REPO / "scenarios" / "mesh-fixture.toml")
    path = tmp_path / "mesh.rrd"
    with Recorder(path) as rec:
        rec.cell(scene)
    _, verts = readback.rows(path, "/cell/meshes/ring", "Mesh3D:vertex_positions")
    m = scene.meshes[0].mesh()
    assert np.allclose(np.asarray(verts[0]).reshape(-1, 3), m.vertices * 100, atol=1e-4)
