"""One arm interface (core.interfaces.Arm) for every arm: the paper's D-H arm and URDF arms
implement it, and what the stages ask of it means the same for each (hypothesis draws the
configurations): a collider's batched `sweep` is its one-configuration `probe`, `ik_batch` lands
on the poses it was given, and the motion bound bounds how far any point of the TCP moves."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from core import scenario as sc
from core.arm.scene import scene_of
from core.interfaces import Arm, ArmCollider

ROOT = Path(__file__).resolve().parents[2]
SCENES = ("paper-3-obstacles", "so100-desk", "ur5-pick-place", "panda-shelf")


@pytest.fixture(scope="module", params=SCENES)
def scene(request):
    return scene_of(sc.load(ROOT / "scenarios" / f"{request.param}.toml"))


def _configs(arm, data, k: int) -> np.ndarray:
    u = np.array(
        data.draw(st.lists(st.floats(0.0, 1.0), min_size=arm.dof * k, max_size=arm.dof * k))
    )
    return arm.lower + u.reshape(k, arm.dof) * (arm.upper - arm.lower)


def test_every_shipped_arm_is_an_arm_and_its_collider_a_collider(scene):
    assert isinstance(scene.arm, Arm)
    assert isinstance(scene.collider(), ArmCollider)
    assert len(scene.arm.joint_names) == scene.arm.dof == len(scene.arm.home)
    assert scene.arm.motion_bound().shape == (scene.arm.dof,)


@settings(
    max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.data())
def test_a_colliders_sweep_is_its_probe_one_configuration_at_a_time(scene, data):
    col = scene.collider()
    q = _configs(scene.arm, data, 4)
    dist, first, hit = col.sweep(q, stop=False)
    hits = []
    for k in range(len(q)):
        h, d = col.probe(q[k])
        assert dist[k] == d  # the same clearance, 0 where it touches
        if h is not None:
            hits.append(k)
    assert first == (hits[0] if hits else None)
    assert np.array_equal(col.hits(q, np.ones(len(q), bool)), np.isin(np.arange(len(q)), hits))


@settings(
    max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.data())
def test_ik_batch_lands_on_the_poses_fk_gives(scene, data):
    arm = scene.arm
    q = _configs(arm, data, 3)
    T = arm.fk(q)
    sol, ok = arm.ik_batch(T[:, :3, :3], T[:, :3, 3], q)  # seeded at the configurations
    for k in np.nonzero(ok)[0]:
        Tk = arm.fk(sol[k])
        assert np.linalg.norm(Tk[:3, 3] - T[k, :3, 3]) < 1e-6
        assert np.linalg.norm(Tk[:3, 2] - T[k, :3, 2]) < 1e-3  # the tool axis (5 joints: axis only)
        assert arm.within_limits(sol[k])
    assert ok.mean() >= 2 / 3  # seeded at a solution, the IK finds one


@settings(
    max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.data(), scale=st.floats(1e-4, 1e-2))
def test_the_motion_bound_bounds_how_far_the_tcp_moves(scene, data, scale):
    arm = scene.arm
    q0 = _configs(arm, data, 1)[0]
    dq = (_configs(arm, data, 1)[0] - q0) * scale
    moved = np.linalg.norm(arm.fk(q0 + dq)[:3, 3] - arm.fk(q0)[:3, 3])
    assert moved <= np.abs(dq) @ arm.motion_bound() + 1e-12
