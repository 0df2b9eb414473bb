"""Forward kinematics against hand-multiplied D-H matrices; IK round trips (hypothesis)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from core.arm import kinematics as K
from core.arm.preset import load_preset

ARM = load_preset("paper-6dof")
# Table 3, written out again here (mm, degrees) so the test does not read the preset's numbers.
TABLE3 = [(335, 40, 90), (0, 280, 0), (0, 70, 90), (313, 0, -90), (0, 0, 90), (81, 0, 0)]
TOOL_MM = 100


def _hand_dh(theta, d, a, alpha_deg):
    """Rz(theta) Tz(d) Tx(a) Rx(alpha), multiplied out of the four elementary matrices."""
    ct, st_ = math.cos(theta), math.sin(theta)
    al = math.radians(alpha_deg)
    ca, sa = math.cos(al), math.sin(al)
    Rz = np.array([[ct, -st_, 0, 0], [st_, ct, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
    Tz = np.eye(4)
    Tz[2, 3] = d / 1000
    Tx = np.eye(4)
    Tx[0, 3] = a / 1000
    Rx = np.array([[1, 0, 0, 0], [0, ca, -sa, 0], [0, sa, ca, 0], [0, 0, 0, 1]])
    return Rz @ Tz @ Tx @ Rx


@pytest.mark.parametrize(
    "q_deg",
    [
        [0, 0, 0, 0, 0, 0],
        [30, 45, -60, 90, 30, -120],
        [-170, -70, 70, -180, -120, 360],
        [10, 100, -100, 45, 60, 200],
        [90, 20, 10, -30, -90, -300],
    ],
)
def test_fk_matches_hand_multiplied_dh_transforms(q_deg):
    q = np.radians(q_deg)
    T = np.eye(4)
    for qi, (d, a, al) in zip(q, TABLE3):
        T = T @ _hand_dh(qi, d, a, al)
    tool = np.eye(4)
    tool[2, 3] = TOOL_MM / 1000
    assert np.allclose(K.fk(ARM, q), T @ tool, atol=1e-12)


def test_fk_at_zero_puts_the_wrist_centre_where_table3_says():
    F = K.frames(ARM, np.zeros(6))
    # q = 0: upper arm horizontal along x, forearm hanging down by d4 at a1 + a2 + a3.
    assert np.allclose(F[4, :3, 3], [0.040 + 0.280 + 0.070, 0, 0.335 - 0.313], atol=1e-12)


def _random_q(draw_floats):
    lo, hi = ARM.lower, ARM.upper
    return lo + (hi - lo) * np.asarray(draw_floats)


unit = st.floats(0.0, 1.0, allow_nan=False)


@settings(max_examples=150, deadline=None)
@given(st.lists(unit, min_size=6, max_size=6))
def test_fk_of_ik_is_the_pose_and_every_solution_is_in_range(u):
    T = K.fk(ARM, _random_q(u))  # a reachable pose: it comes from a configuration in range
    sols = K.ik(ARM, T)
    assert len(sols) >= 1
    for q in sols:
        assert np.all(q >= ARM.lower) and np.all(q <= ARM.upper)
        Tq = K.fk(ARM, q)
        assert np.linalg.norm(Tq[:3, 3] - T[:3, 3]) < 1e-6
        angle = Rotation.from_matrix(Tq[:3, :3].T @ T[:3, :3]).magnitude()
        assert angle < 1e-6


@settings(max_examples=60, deadline=None)
@given(st.lists(unit, min_size=6, max_size=6))
def test_ik_batch_gives_the_nearest_solution_in_range(u):
    q0 = _random_q(u)
    T = K.fk(ARM, q0)
    q, ok = K.ik_batch(ARM, T[None, :3, :3], T[None, :3, 3], q0)
    assert ok[0]
    assert np.allclose(K.fk(ARM, q[0]), T, atol=1e-6)
    # q0 itself is a solution, so the nearest one is q0 (or one physically equal to it)
    assert np.allclose(K.fk(ARM, q[0]), K.fk(ARM, q0), atol=1e-9)


def test_an_out_of_reach_pose_has_no_solution():
    T = K.pose((1.5, 0.0, 0.3), K.rotation_of(None))
    assert len(K.ik(ARM, T)) == 0
    assert K.ik_nearest(ARM, T, ARM.home) is None


def test_solve_path_keeps_one_branch_without_jumps():
    pts = np.linspace([0.25, -0.1, 0.05], [0.45, 0.12, 0.2], 200)
    rots = K.orientations(None, (math.pi, 0.3, 0.5), np.linspace(0, 1, 200))
    u, q, bad = K.solve_path(ARM, pts, rots, max_jump=0.05)
    assert bad is None
    assert u[0] == 0 and u[-1] == len(pts) - 1 and np.all(np.diff(u) > 0)
    assert np.max(np.abs(np.diff(q, axis=0))) <= 0.05
    on = np.isclose(u, np.round(u))
    assert np.allclose(K.fk(ARM, q[on])[:, :3, 3], pts[np.round(u[on]).astype(int)], atol=1e-9)


def test_default_orientation_points_the_gripper_down():
    R = K.rotation_of(None).as_matrix()
    assert np.allclose(R[:, 2], [0, 0, -1])
    assert np.allclose(R[:, 0], [0, 1, 0])  # jaws close along y
