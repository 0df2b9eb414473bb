"""The arm stage's batched arithmetic against the one-configuration-at-a-time arithmetic it
replaces: forward kinematics, envelope placements, fcl queries, the certified check of a curve and
of a straight joint-space move. Every comparison is exact (bit for bit), because a certification
decision must not depend on how many configurations are computed together."""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from core import pipeline
from core import scenario as sc
from core.arm import kinematics, motion
from core.arm import pipeline as arm_pipeline
from core.arm.collision import ArmCollision, obstacles_in_base
from core.arm.preset import load_preset

ROOT = Path(__file__).resolve().parents[2]
ARM = load_preset()
SCENE = sc.load(ROOT / "scenarios" / "paper-3-obstacles.toml")
SCENE_ARM = arm_pipeline.arm_of(SCENE)

angles = st.floats(-2 * math.pi, 2 * math.pi, allow_nan=False)
configs = arrays(np.float64, st.tuples(st.integers(1, 12), st.just(6)), elements=angles)


def _frames_one_joint_at_a_time(arm, q):
    """The D-H chain multiplied joint by joint with `kinematics.dh` (the former `frames`)."""
    out = [np.eye(4)]
    T = np.eye(4)
    for i, lk in enumerate(arm.links):
        T = T @ kinematics.dh(q[i], lk.d, lk.a, lk.alpha)
        out.append(T)
    out.append(T @ kinematics.tool_transform(arm))
    return np.array(out)


def _poses_one_at_a_time(arm, F):
    """Each envelope's rotation and centre from one configuration's frames, written out body by
    body (the former `ArmCollision.poses` on one configuration)."""
    R, o, g = F[:, :3, :3], F[:, :3, 3], arm.gripper

    def along_x(Ri):
        return np.stack([Ri[:, 1], Ri[:, 2], Ri[:, 0]], axis=-1)

    foot = np.array([0.0, 0.0, arm.links[0].d])
    z6 = R[6][:, 2]
    rows = [
        (np.eye(3), foot / 2),
        (along_x(R[1]), (foot + o[1]) / 2),
        (along_x(R[2]), (o[1] + o[2]) / 2),
        (along_x(R[3]), (o[2] + o[3]) / 2),
        (R[3], (o[3] + o[4]) / 2),
        (np.eye(3), o[4]),
        (R[5], (o[5] + o[6]) / 2),
        (R[6], o[6] + z6 * ((g.length - g.finger_length) / 2)),
        (R[6], o[7] - z6 * (g.finger_radius + (g.finger_length - g.finger_radius) / 2)),
    ]
    return np.array([np.column_stack([Rk, ck]) for Rk, ck in rows])


@settings(max_examples=60, deadline=None)
@given(configs)
def test_batched_frames_equal_the_joint_by_joint_chain_of_each_configuration(q):
    F = kinematics.frames(ARM, q)
    assert F.shape == (len(q), 8, 4, 4)
    for k in range(len(q)):
        one = kinematics.frames(ARM, q[k])
        assert np.array_equal(one, F[k])
        assert np.array_equal(one, _frames_one_joint_at_a_time(ARM, q[k]))
    # any leading shape
    assert np.array_equal(kinematics.frames(ARM, q[None, :, :])[0], F)


def test_frames_of_no_configuration_have_the_right_shape():
    assert kinematics.frames(ARM, np.zeros((0, 6))).shape == (0, 8, 4, 4)


@settings(max_examples=60, deadline=None)
@given(configs)
def test_batched_placements_equal_each_configurations_own(q):
    col = ArmCollision(ARM, [])
    F = kinematics.frames(ARM, q)
    P = col.poses(F)
    assert P.shape == (len(q), 9, 3, 4)
    for k in range(len(q)):
        assert np.array_equal(col.poses(F[k]), P[k])
        assert np.array_equal(_poses_one_at_a_time(ARM, F[k]), P[k])


@functools.cache
def _planned() -> pipeline.PipelineResult:
    return pipeline.run(SCENE)


@pytest.fixture(scope="module")
def shaken():
    """Configurations along the paper scene's planned path, shaken: free ones near the boxes and
    some that touch them."""
    q = _planned().trajectory.q
    q = q[:: max(1, len(q) // 60)]
    return q + np.random.default_rng(3).normal(0.0, 0.15, q.shape)


@pytest.mark.parametrize("stop", [True, False])
def test_a_sweep_gives_the_clearance_and_the_first_contact_of_one_query_at_a_time(shaken, stop):
    col = ArmCollision(SCENE_ARM, obstacles_in_base(SCENE))
    one = [col.clearance(q) for q in shaken]
    hits = [k for k, q in enumerate(shaken) if col.check(q) is not None]
    assert hits and len(hits) < len(shaken)  # both kinds are in the sample
    dist, first, hit = col.sweep(shaken, stop=stop)
    assert first == hits[0] and hit == col.check(shaken[first])
    if stop:
        assert np.array_equal(dist, one[: hits[0]])
    else:
        assert np.array_equal(dist, one)
        assert np.all(dist[hits] == 0.0)


def _in_order(col, arm, spline, grid, rho):
    """`_check_path` with the halving done one interval at a time (its former shape)."""
    qs = spline(grid)
    dist = np.empty(len(grid))
    for k in range(len(grid)):
        col.place(kinematics.frames(arm, qs[k]))
        h = col.hit()
        if h is not None:
            return (h.body, h.obstacle, grid[k]), 0.0
        dist[k] = col.distance()[0]
    best = float(dist.min())
    delta = np.abs(np.diff(qs, axis=0)) @ rho
    todo = [
        (grid[k], grid[k + 1], dist[k], dist[k + 1], 0)
        for k in np.nonzero(np.maximum(dist[:-1], dist[1:]) <= delta)[0]
    ]
    while todo:
        a, b, da, db, depth = todo.pop()
        m = 0.5 * (a + b)
        col.place(kinematics.frames(arm, spline(m)))
        h = col.hit()
        if h is not None:
            return (h.body, h.obstacle, m), 0.0
        dm = col.distance()[0]
        best = min(best, dm)
        if depth >= arm_pipeline.MAX_REFINE:
            continue
        for lo, hi, d0, d1 in ((a, m, da, dm), (m, b, dm, db)):
            if max(d0, d1) <= np.abs(spline(hi) - spline(lo)) @ rho:
                todo.append((lo, hi, d0, d1, depth + 1))
    return None, best


def _named(checked):
    """`check_path`'s answer with its hit as (body, obstacle, s), as `_in_order` gives it."""
    hit, clearance = checked
    return (None if hit is None else (hit[0].body, hit[0].obstacle, hit[1])), clearance


def _line(t, q):
    def line(s):
        s = np.asarray(s, float)
        out = np.column_stack([np.interp(np.atleast_1d(s), t, q[:, j]) for j in range(6)])
        return out if s.ndim else out[0]

    return line


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**31), st.floats(0.0, 0.08))
def test_the_level_by_level_check_finds_what_the_one_by_one_check_finds(seed, shake):
    """Straight joint lines through a shaken copy of the planned path: free ones (the least
    clearance must be equal) and colliding ones (the same contact, at the same place)."""
    rng = np.random.default_rng(seed)
    q = _planned().trajectory.q[::6]
    q = q + rng.normal(0.0, shake, q.shape)
    t = np.linspace(0.0, 1.0, len(q))
    rho = arm_pipeline.motion_bound(SCENE_ARM)
    col = ArmCollision(SCENE_ARM, obstacles_in_base(SCENE))
    line = _line(t, q)
    got = _named(arm_pipeline.check_path(col, SCENE_ARM, line, t, rho))
    want = _in_order(col, SCENE_ARM, line, t, rho)
    assert got == want


def test_the_planned_path_and_the_motion_check_the_same_as_one_by_one():
    pr = _planned()
    assert pr.motion is not None
    rho = arm_pipeline.motion_bound(SCENE_ARM)
    col = ArmCollision(SCENE_ARM, obstacles_in_base(SCENE))
    traj = pr.motion.trajectory
    line = _line(traj.t, traj.q)
    got = _named(arm_pipeline.check_path(col, SCENE_ARM, line, traj.t, rho))
    assert got == _in_order(col, SCENE_ARM, line, traj.t, rho)
    assert got[0] is None and got[1] == pytest.approx(pr.motion.min_clearance, abs=0)


def _edge_in_order(free, a, b):
    """`_Free.edge` halving one interval at a time (last in, first out), as it was written."""
    todo = [(a, b, free.col.clearance(a), free.col.clearance(b))]
    if min(todo[0][2], todo[0][3]) <= free.margin:
        return False
    while todo:
        qa, qb, da, db = todo.pop()
        if np.abs(qb - qa) @ free.rho < da + db - 2 * free.margin:
            continue
        qm = 0.5 * (qa + qb)
        dm = free.col.clearance(qm)
        if dm <= free.margin or np.abs(qb - qa).max() < 1e-6:
            return False
        todo += [(qa, qm, da, dm), (qm, qb, dm, db)]
    return True


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31))
def test_a_certified_straight_move_is_certified_as_one_by_one(seed):
    col = ArmCollision(SCENE_ARM, obstacles_in_base(SCENE))
    free = motion._Free(col, SCENE_ARM)
    rng = np.random.default_rng(seed)
    a = np.asarray(SCENE_ARM.home) + rng.normal(0.0, 0.4, 6)
    b = a + rng.normal(0.0, 0.3, 6)
    assert free.edge(a, b) == _edge_in_order(free, a, b)
    # the clearances it keeps are the ones measured
    for key, d in list(free._seen.items())[:5]:
        assert d == col.clearance(np.frombuffer(key))


def test_certified_moves_of_both_kinds_are_in_the_sample():
    col = ArmCollision(SCENE_ARM, obstacles_in_base(SCENE))
    free = motion._Free(col, SCENE_ARM)
    rng = np.random.default_rng(0)
    seen = set()
    for _ in range(40):
        a = np.asarray(SCENE_ARM.home) + rng.normal(0.0, 0.4, 6)
        b = a + rng.normal(0.0, 0.3, 6)
        seen.add(free.edge(a, b))
    assert seen == {True, False}


def _solve_path_pose_by_pose(arm, points, rots, q_start=None, max_jump=0.1, max_depth=8):
    """`kinematics.solve_path` picking one pose after another (its former loop)."""
    K = kinematics
    mats = rots.as_matrix()
    ref = np.asarray(arm.home if q_start is None else q_start, dtype=np.float64)
    cand, valid = K._candidates(arm, mats, np.asarray(points, dtype=np.float64), ref[3])
    us, qs = [], []
    for i in range(len(points)):
        prev = ref if i == 0 else qs[-1]
        c = K._turns(arm, cand[i], prev[None, :])
        ok = valid[i] & K.within_limits(arm, c)
        q = None
        if ok.any():
            cost = np.where(ok, K.joint_distance(arm, c, prev), np.inf)
            q = np.clip(c[int(np.argmin(cost))], arm.lower, arm.upper)
        if i == 0:
            if q is None:
                return np.zeros(0), np.zeros((0, 6)), 0
            us.append(0.0)
            qs.append(q)
        elif q is not None and np.max(np.abs(q - prev)) <= max_jump:
            us.append(float(i))
            qs.append(q)
        elif not K.refine(
            lambda T, seed: K.ik_nearest(arm, T, seed), points, rots, i - 1.0, float(i), qs, us,
            max_jump, max_depth,
        ):  # fmt: skip
            return np.array(us), np.array(qs), i
    return np.array(us), np.array(qs), None


@settings(max_examples=80, deadline=None)
@given(
    st.integers(0, 2**31),
    st.integers(2, 200),
    st.floats(0.0, 0.006),
    st.booleans(),
    st.booleans(),
)
def test_solve_path_picks_what_picking_pose_by_pose_picks(seed, n, noise, down, from_home):
    """Lines through the reach with noise, pointing down and turning or between random
    orientations: paths that are followed whole, refined near the wrist singularity (a joint
    jumps), or that stop where a pose has no solution on the branch."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    a, b = rng.uniform([0.1, -0.4, -0.1], [0.6, 0.4, 0.6], (2, 3))
    pts = a + (b - a) * np.linspace(0, 1, n)[:, None] + rng.normal(0, noise, (n, 3))
    if down:
        turn = Rotation.from_rotvec(np.outer(np.linspace(0, 1, n), rng.normal(0, 0.5, 3)))
        rots = kinematics.rotation_of(None) * turn
    else:
        ra, rb = Rotation.random(2, random_state=int(rng.integers(2**31)))
        rots = kinematics.orientations(ra.as_euler("xyz"), rb.as_euler("xyz"), np.linspace(0, 1, n))
    arm = SCENE_ARM
    q0 = None
    if not from_home:
        q0 = np.clip(np.asarray(arm.home) + rng.normal(0, 0.5, 6), arm.lower, arm.upper)
    got = kinematics.solve_path(arm, pts, rots, q_start=q0)
    want = _solve_path_pose_by_pose(arm, pts, rots, q_start=q0)
    assert got[2] == want[2]
    assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])


def test_solve_path_along_the_plans_picks_what_picking_pose_by_pose_picks():
    for name in ("paper-3-obstacles", "paper-scenario-2"):
        s = sc.load(ROOT / "scenarios" / f"{name}.toml")
        arm = arm_pipeline.arm_of(s)
        r = pipeline.run(s, motion=False).result
        from core.arm.collision import origin_in_base

        pts = arm_pipeline.resample(np.asarray(r.path), arm_pipeline.PATH_STEP)
        pts = pts + np.asarray(origin_in_base(s))
        seg = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))]
        rots = kinematics.orientations(
            s.start.orientation_rpy, s.goal.orientation_rpy, seg / seg[-1]
        )
        got = kinematics.solve_path(arm, pts, rots)
        want = _solve_path_pose_by_pose(arm, pts, rots)
        assert got[2] is None and want[2] is None and len(got[0]) > kinematics._WINDOW
        assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])


@pytest.mark.parametrize("turns", [0.75, 1.5, 2.5])
def test_solve_path_follows_the_gripper_turning_about_its_axis(turns):
    """The gripper turns about its own axis by more than half a turn: which turn of q6 is
    nearest depends on the configuration just before, so a pick made from any other (the guess
    of a window) is wrong there and must not be kept."""
    from scipy.spatial.transform import Rotation

    n = int(turns * 2 * math.pi / 0.05) + 2
    pts = np.array([0.35, 0.0, 0.15]) + np.linspace(0, 1, n)[:, None] * [0.05, 0.05, 0.0]
    spin = Rotation.from_rotvec(np.outer(np.linspace(0, turns * 2 * math.pi, n), [0, 0, 1]))
    rots = kinematics.rotation_of(None) * spin
    got = kinematics.solve_path(SCENE_ARM, pts, rots)
    want = _solve_path_pose_by_pose(SCENE_ARM, pts, rots)
    assert got[2] == want[2]
    assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
    # q6 unwinds continuously as far as its range allows
    assert np.ptp(want[1][:, 5]) > min(turns, 1.9) * 2 * math.pi * 0.9 or want[2] is not None


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31), st.floats(0.0, 1.0))
def test_a_window_confirms_only_the_picks_of_the_chain_whatever_the_guess(seed, wrong):
    """`solve_path`'s window check against the chain built pose by pose, with guesses that are
    right, slightly off or garbage: the confirmed picks are the chain's, and at least one is."""
    rng = np.random.default_rng(seed)
    arm = SCENE_ARM
    n = 40
    a, b = rng.uniform([0.15, -0.3, 0.0], [0.5, 0.3, 0.4], (2, 3))
    pts = a + (b - a) * np.linspace(0, 1, n)[:, None]
    turn = np.outer(np.linspace(0, 1, n), rng.normal(0, 4.0, 3))
    from scipy.spatial.transform import Rotation

    rots = kinematics.rotation_of(None) * Rotation.from_rotvec(turn)
    ref = np.asarray(arm.home)
    cand, valid = kinematics._candidates(arm, rots.as_matrix(), pts, ref[3])
    chain, prev = [], ref
    for k in range(n):  # the chain of nearest picks, one pose after another
        q, _ = kinematics._nearest(arm, cand[k : k + 1], valid[k : k + 1], prev[None, :])
        chain.append(q[0])
        prev = q[0]
    chain = np.array(chain)
    guess = chain.copy()
    bad = rng.random(n) < wrong
    guess[bad] = rng.uniform(arm.lower, arm.upper, (int(bad.sum()), 6))
    pick, _, sure = kinematics._confirm(arm, cand, valid, ref, guess)
    assert 1 <= sure <= n
    assert np.array_equal(pick[:sure], chain[:sure])
    if not bad.any():
        assert sure == n
