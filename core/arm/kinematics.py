"""Forward (Eq. 10) and inverse kinematics of a standard-D-H 6R arm with a spherical wrist.

FK multiplies the D-H transforms T_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i) (vectorised over many
configurations with numpy). IK is analytic (Pieper): the wrist centre (axes 4-6 meet there)
fixes q1..q3 by the arm's planar two-link geometry, and the wrist's R36 = Rz(q4) Ry(q5) Rz(q6)
is a ZYZ Euler decomposition for this table's twists (-90, +90). Written by hand because the
closed form is a few lines, exact and fast, where a general IK library would be numeric; every
solution is checked against the joint ranges, and `solve_path` keeps one branch continuous
along a path (nearest solution to the previous configuration). docs/arm.md derives it.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from core.arm.preset import ArmPreset

if TYPE_CHECKING:
    from scipy.spatial.transform import Rotation

# Gripper pointing down (tool z axis along -z of the base), jaws closing along the base's y:
# roll 180 deg, yaw 90 deg.
DOWN_RPY = (math.pi, 0.0, math.pi / 2)
_SINGULAR = 1e-9
_LIMIT_TOL = 1e-9


class Unreachable(ValueError):
    """A pose the arm cannot take (out of reach or outside the joint ranges)."""


def dh(theta, d: float, a: float, alpha: float) -> np.ndarray:
    """Standard D-H transform(s): Rz(theta) Tz(d) Tx(a) Rx(alpha); theta may be an array."""
    th = np.asarray(theta, dtype=np.float64)
    ct, st = np.cos(th), np.sin(th)
    ca, sa = math.cos(alpha), math.sin(alpha)
    T = np.zeros(th.shape + (4, 4))
    T[..., 0, 0] = ct
    T[..., 0, 1] = -st * ca
    T[..., 0, 2] = st * sa
    T[..., 0, 3] = a * ct
    T[..., 1, 0] = st
    T[..., 1, 1] = ct * ca
    T[..., 1, 2] = -ct * sa
    T[..., 1, 3] = a * st
    T[..., 2, 1] = sa
    T[..., 2, 2] = ca
    T[..., 2, 3] = d
    T[..., 3, 3] = 1.0
    return T


def tool_transform(arm: ArmPreset) -> np.ndarray:
    T = np.eye(4)
    T[2, 3] = arm.gripper.length
    return T


_DH_TERMS: dict = {}  # the D-H table's constant parts, keyed by every number they are made of


def _dh_terms(arm: ArmPreset) -> tuple[np.ndarray, np.ndarray]:
    """(M (6, 3, 16), the tool transform (4, 4)): joint i's D-H transform, flattened, is
    (cos q_i, sin q_i, 1) @ M_i.

    Every entry of `dh` is one of those three terms alone (the other two are exact zeros), so
    the product gives `dh`'s numbers exactly, for all joints and configurations in one call."""
    key = (arm.d.tobytes(), arm.a.tobytes(), arm.alpha.tobytes(), arm.gripper.length)
    terms = _DH_TERMS.get(key)
    if terms is None:
        M = np.zeros((6, 3, 4, 4))
        for i, lk in enumerate(arm.links):
            ca, sa = math.cos(lk.alpha), math.sin(lk.alpha)
            M[i, 0, 0, 0], M[i, 1, 0, 1], M[i, 1, 0, 2], M[i, 0, 0, 3] = 1.0, -ca, sa, lk.a
            M[i, 1, 1, 0], M[i, 0, 1, 1], M[i, 0, 1, 2], M[i, 1, 1, 3] = 1.0, ca, -sa, lk.a
            M[i, 2, 2, 1], M[i, 2, 2, 2], M[i, 2, 2, 3], M[i, 2, 3, 3] = sa, ca, lk.d, 1.0
        terms = _DH_TERMS[key] = (M.reshape(6, 3, 16), tool_transform(arm))
    return terms


def frames(arm: ArmPreset, q) -> np.ndarray:
    """All frames 0..6 and the TCP: shape (..., 8, 4, 4) for q of shape (..., 6).

    Vectorised over the configurations: the six D-H transforms of all of them are built in one
    product (`_dh_terms`) and chained with five stacked matrix products, so a whole sampled path
    costs little more than one configuration. The numbers are those of multiplying `dh` one
    joint at a time (tests/arm/test_kinematics.py checks it, bit for bit)."""
    q = np.asarray(q, dtype=np.float64)
    lead = q.shape[:-1]
    M, tool = _dh_terms(arm)
    qt = q.reshape(-1, 6).T
    n = qt.shape[1]
    cs = np.empty((6, n, 3))
    cs[..., 0] = np.cos(qt)
    cs[..., 1] = np.sin(qt)
    cs[..., 2] = 1.0
    D = (cs @ M).reshape(6, n, 4, 4)  # joint, configuration, 4 x 4
    out = np.empty((n, 8, 4, 4))
    out[:, 0] = np.eye(4)
    T = out[:, 1] = D[0]  # the base frame is the identity: T_1 = D_1
    for i in range(1, 6):
        T = out[:, i + 1] = T @ D[i]
    out[:, 7] = T @ tool
    return out.reshape(lead + (8, 4, 4))


def fk(arm: ArmPreset, q) -> np.ndarray:
    """The TCP pose (..., 4, 4) in the base frame (Eq. 10 times the tool offset)."""
    return frames(arm, q)[..., 7, :, :]


def within_limits(arm: ArmPreset, q) -> np.ndarray:
    q = np.asarray(q)
    return np.all((q >= arm.lower - _LIMIT_TOL) & (q <= arm.upper + _LIMIT_TOL), axis=-1)


def _wrap(a):
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


def _candidates(
    arm: ArmPreset, R: np.ndarray, p: np.ndarray, q4_ref
) -> tuple[np.ndarray, np.ndarray]:
    """The 8 closed-form solutions (shoulder x elbow x wrist flip) of N poses, vectorised.

    R (N, 3, 3), p (N, 3) -> q (N, 8, 6) with every angle in (-pi, pi], and valid (N, 8): the
    wrist centre is within reach for that shoulder (joint ranges are not applied here).
    """
    _check_structure(arm)
    lk = arm.links
    d1, a1, a2, a3, d4, d6 = lk[0].d, lk[0].a, lk[1].a, lk[2].a, lk[3].d, lk[5].d
    n = len(p)
    z = R[:, :, 2]
    pw = p - (arm.gripper.length + d6) * z  # the wrist centre
    L3 = math.hypot(a3, d4)
    beta = math.atan2(d4, a3)
    q = np.zeros((n, 8, 6))
    valid = np.zeros((n, 8), bool)
    phi0 = np.arctan2(pw[:, 1], pw[:, 0])
    q4_ref = np.broadcast_to(np.asarray(q4_ref, dtype=np.float64), (n,))
    k = 0
    for q1 in (phi0, phi0 + math.pi):
        c1, s1 = np.cos(q1), np.sin(q1)
        r = pw[:, 0] * c1 + pw[:, 1] * s1 - a1
        zz = pw[:, 2] - d1
        D = (r * r + zz * zz - a2 * a2 - L3 * L3) / (2 * a2 * L3)
        ok = np.abs(D) <= 1 + 1e-12
        Dc = np.clip(D, -1.0, 1.0)
        for sign in (1.0, -1.0):
            gamma = sign * np.arccos(Dc)
            q2 = np.arctan2(zz, r) - np.arctan2(L3 * np.sin(gamma), a2 + L3 * np.cos(gamma))
            q3 = gamma + beta
            T03 = dh(q1, lk[0].d, lk[0].a, lk[0].alpha)
            T03 = T03 @ dh(q2, lk[1].d, lk[1].a, lk[1].alpha)
            T03 = T03 @ dh(q3, lk[2].d, lk[2].a, lk[2].alpha)
            R36 = np.swapaxes(T03[:, :3, :3], 1, 2) @ R
            s5 = np.hypot(R36[:, 0, 2], R36[:, 1, 2])
            sing = s5 < _SINGULAR
            q5 = np.arctan2(s5, R36[:, 2, 2])
            q4 = np.arctan2(R36[:, 1, 2], R36[:, 0, 2])
            q6 = np.arctan2(R36[:, 2, 1], -R36[:, 2, 0])
            # At q5 = 0 only q4 + q6 is fixed: q4 takes q4_ref.
            phi = np.arctan2(R36[:, 1, 0], R36[:, 0, 0])
            q4 = np.where(sing, q4_ref, q4)
            q6 = np.where(sing, phi - q4_ref, q6)
            q5 = np.where(sing, 0.0, q5)
            for flip in (False, True):
                sol = np.stack(
                    [
                        q1,
                        q2,
                        q3,
                        q4 + math.pi if flip else q4,
                        -q5 if flip else q5,
                        q6 + math.pi if flip else q6,
                    ],
                    axis=1,
                )
                if flip:  # at the singularity the flip is the same configuration
                    sol[sing] = q[sing, k - 1]
                q[:, k] = _wrap(sol)
                valid[:, k] = ok
                k += 1
    return q, valid


def _turns(arm: ArmPreset, q: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """For joints whose range spans more than a turn, add the multiple of 2 pi that brings each
    angle nearest `ref` while staying in range (angles that fit no turn are left as they are)."""
    two_pi = 2 * math.pi
    k0 = np.round((ref - q) / two_pi)
    c = q[..., None] + (k0[..., None] + np.array([0.0, -1.0, 1.0])) * two_pi  # (..., 6, 3)
    lo, hi = arm.lower[:, None], arm.upper[:, None]
    inr = (c >= lo - _LIMIT_TOL) & (c <= hi + _LIMIT_TOL)
    d = np.where(inr, np.abs(c - ref[..., None]), np.inf)
    pick = np.argmin(d, axis=-1)
    best = np.take_along_axis(c, pick[..., None], axis=-1)[..., 0]
    return np.where(np.isfinite(np.min(d, axis=-1)), best, q)


def ik_batch(arm: ArmPreset, R: np.ndarray, p: np.ndarray, ref) -> tuple[np.ndarray, np.ndarray]:
    """For N poses, the solution within the ranges nearest `ref` (6,) or (N, 6): (q (N, 6), ok (N,))."""
    R = np.asarray(R, dtype=np.float64).reshape(-1, 3, 3)
    p = np.asarray(p, dtype=np.float64).reshape(-1, 3)
    ref = np.broadcast_to(np.asarray(ref, dtype=np.float64), (len(p), 6))
    q, valid = _candidates(arm, R, p, ref[:, 3])
    q = _turns(arm, q, ref[:, None, :])
    valid &= within_limits(arm, q)
    cost = np.where(valid, joint_distance(arm, q, ref[:, None, :]), np.inf)
    best = np.argmin(cost, axis=1)
    idx = np.arange(len(p))
    out = np.clip(q[idx, best], arm.lower, arm.upper)
    return out, np.isfinite(cost[idx, best])


def ik(arm: ArmPreset, T: np.ndarray, q4_ref: float = 0.0) -> np.ndarray:
    """Every solution (k, 6) within the joint ranges for the TCP pose T (4x4); k may be 0.

    At the wrist singularity (q5 = 0) q4 is set to `q4_ref` and q6 takes the rest.
    """
    T = np.asarray(T, dtype=np.float64)
    q, valid = _candidates(arm, T[None, :3, :3], T[None, :3, 3], q4_ref)
    sols = []
    for c in q[0][valid[0]]:
        variants = [c]
        for j in range(6):
            if arm.lower[j] > -math.pi and arm.upper[j] < math.pi:
                continue  # no other turn of this joint can be in range
            variants = [
                np.concatenate([v[:j], [v[j] + kk * 2 * math.pi], v[j + 1 :]])
                for v in variants
                for kk in (-1, 0, 1)
            ]
        for v in variants:
            if within_limits(arm, v):
                v = np.clip(v, arm.lower, arm.upper)
                if all(np.max(np.abs(v - w)) > 1e-9 for w in sols):
                    sols.append(v)
    return np.array(sols) if sols else np.zeros((0, 6))


def _check_structure(arm: ArmPreset) -> None:
    lk = arm.links
    ok = (
        abs(lk[1].d) < 1e-12
        and abs(lk[2].d) < 1e-12
        and abs(lk[1].alpha) < 1e-12
        and abs(lk[3].a) < 1e-12
        and abs(lk[4].a) < 1e-12
        and abs(lk[4].d) < 1e-12
        and abs(lk[5].a) < 1e-12
        and abs(abs(lk[0].alpha) - math.pi / 2) < 1e-12
        and abs(lk[2].alpha - math.pi / 2) < 1e-12
        and abs(lk[3].alpha + math.pi / 2) < 1e-12
        and abs(lk[4].alpha - math.pi / 2) < 1e-12
        and abs(lk[0].alpha - math.pi / 2) < 1e-12
    )
    if not ok:
        raise ValueError(
            f"arm {arm.name}: the analytic IK needs the paper's D-H structure (spherical wrist, "
            "twists 90, 0, 90, -90, 90, any; d2 = d3 = d5 = 0; a4 = a5 = a6 = 0)"
        )


def joint_distance(arm: ArmPreset, q, ref) -> np.ndarray:
    """Weighted joint-space distance: the time each joint needs at its top speed, summed."""
    return np.sum(np.abs(np.asarray(q) - np.asarray(ref)) / arm.max_speed, axis=-1)


def ik_nearest(arm: ArmPreset, T: np.ndarray, ref) -> np.ndarray | None:
    """The solution nearest `ref` (joint space), or None if the pose is unreachable."""
    T = np.asarray(T, dtype=np.float64)
    q, ok = ik_batch(arm, T[None, :3, :3], T[None, :3, 3], ref)
    return q[0] if ok[0] else None


def pose(position, rotation: Rotation) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rotation.as_matrix()
    T[:3, 3] = position
    return T


def pose_rpy(position, rpy) -> np.ndarray:
    """`pose(position, rotation_of(rpy))`, bit for bit, without scipy.spatial (`rpy_matrix`)."""
    T = np.eye(4)
    T[:3, :3] = rpy_matrix(rpy)
    T[:3, 3] = position
    return T


def rotation_of(rpy) -> Rotation:
    """Roll-pitch-yaw (radians, R = Rz(yaw) Ry(pitch) Rx(roll)); None means pointing down."""
    from scipy.spatial.transform import Rotation  # scipy.spatial costs 0.3 s: loaded when used

    return Rotation.from_euler("xyz", DOWN_RPY if rpy is None else rpy)


def rpy_matrix(rpy) -> np.ndarray:
    """The matrix of `rotation_of(rpy)`, bit for bit, without importing scipy.spatial.

    Written by hand so that building a grid (the tool boxes, `esaco check`) needs no
    scipy.spatial, whose package import (k-d tree, qhull, distance, scipy.sparse) costs about
    0.3 s. It follows scipy's arithmetic step for step: the three elementary quaternions
    (x, y, z, w) composed extrinsically (q_z * q_y * q_x), then scipy's quaternion-to-matrix
    formula; tests/unit/test_import_cost.py checks it against scipy on random angles."""
    r = DOWN_RPY if rpy is None else rpy
    q = (0.0, 0.0, 0.0, 1.0)
    for axis, angle in enumerate(r):
        e = [0.0, 0.0, 0.0, math.cos(angle / 2)]
        e[axis] = math.sin(angle / 2)
        # e * q (extrinsic: each new rotation on the left)
        px, py, pz, pw = e
        qx, qy, qz, qw = q
        if axis == 0:
            q = tuple(e)
            continue
        cx, cy, cz = py * qz - pz * qy, pz * qx - px * qz, px * qy - py * qx
        q = (
            pw * qx + qw * px + cx,
            pw * qy + qw * py + cy,
            pw * qz + qw * pz + cz,
            pw * qw - (px * qx + py * qy + pz * qz),
        )
    x, y, z, w = q
    x2, y2, z2, w2 = x * x, y * y, z * z, w * w
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    return np.array(
        [
            [x2 - y2 - z2 + w2, 2 * (xy - zw), 2 * (xz + yw)],
            [2 * (xy + zw), -x2 + y2 - z2 + w2, 2 * (yz - xw)],
            [2 * (xz - yw), 2 * (yz + xw), -x2 - y2 + z2 + w2],
        ]
    )


def orientations(start_rpy, goal_rpy, fractions: np.ndarray) -> Rotation:
    """The gripper orientation along a path: slerp from the start's to the goal's."""
    from scipy.spatial.transform import Rotation, Slerp

    key = Rotation.concatenate([rotation_of(start_rpy), rotation_of(goal_rpy)])
    return Slerp([0.0, 1.0], key)(np.clip(fractions, 0.0, 1.0))


def solve_path(
    arm: ArmPreset,
    points: np.ndarray,
    rots: Rotation,
    q_start=None,
    max_jump: float = 0.1,
    max_depth: int = 8,
) -> tuple[np.ndarray, np.ndarray, int | None]:
    """Joint configurations for TCP points (P, 3) with orientations `rots`, one branch kept
    continuous: each pose takes the solution nearest the previous configuration. Where a joint
    would move more than `max_jump` rad between two poses (near the wrist singularity q4 and q6
    turn fast), poses are inserted between them (position lerp, orientation slerp), up to
    `max_depth` halvings.

    Returns (u, q, bad): u (M,) the position of each configuration along the input as a
    fractional index (0 .. P-1), q (M, 6), and bad = None or the index of the first input point
    that cannot be reached on this branch (then u and q stop before it).
    """
    mats = rots.as_matrix()
    ref = np.asarray(arm.home if q_start is None else q_start, dtype=np.float64)

    def solve(T, seed):
        return ik_nearest(arm, T, seed)

    # All closed-form candidates at once; the pass along the path only picks among them.
    cand, valid = _candidates(arm, mats, np.asarray(points, dtype=np.float64), ref[3])
    us: list[float] = []
    qs: list[np.ndarray] = []
    n, i, prev = len(points), 0, ref
    guess = np.zeros((0, 6))
    while i < n:
        # Each pose takes the candidate nearest the configuration before it. That is a chain,
        # but a guessed chain can be checked all at once: pick every pose of a window from the
        # guess's configuration before it. Up to the first pick that differs from the guess,
        # and that pick too, the picks are the chain's own (each was picked from the chain's
        # configuration before it). A pass confirms at least one pose; along a smooth path, the
        # whole window. The first guess picks every pose from the configuration before the window.
        w = min(n - i, _WINDOW)
        if len(guess) < w:
            start = guess[-1] if len(guess) else prev
            rest, _ = _nearest(
                arm,
                cand[i + len(guess) : i + w],
                valid[i + len(guess) : i + w],
                np.broadcast_to(start, (w - len(guess), 6)),
            )
            guess = np.vstack([guess, rest])
        pick, has, sure = _confirm(arm, cand[i : i + w], valid[i : i + w], prev, guess[:w])
        guess = pick[sure:]  # the next pass's guess
        pick, has = pick[:sure], has[:sure]
        before = np.vstack([prev[None, :], pick[:-1]])
        regular = has & (np.max(np.abs(pick - before), axis=1) <= max_jump)
        if i == 0:
            regular[0] = has[0]  # the first pose has nothing to jump from
        r = sure if regular.all() else int(np.argmin(regular))
        us.extend(float(k) for k in range(i, i + r))
        qs.extend(pick[:r])
        if r == sure:
            i, prev = i + r, qs[-1]
            continue
        j = i + r  # no solution within the ranges, or a jump: refined as before
        if j == 0:
            return np.zeros(0), np.zeros((0, 6)), 0
        if not refine(solve, points, rots, j - 1.0, float(j), qs, us, max_jump, max_depth):
            return np.array(us), np.array(qs), j
        i, prev, guess = j + 1, qs[-1], np.zeros((0, 6))
    return np.array(us), np.array(qs), None


_WINDOW = 64  # poses picked per pass of `solve_path` (a pass costs about one pose's numpy calls)


def _confirm(arm: ArmPreset, cand, valid, prev, guess) -> tuple[np.ndarray, np.ndarray, int]:
    """Each of W poses picked (`_nearest`) from the guess's configuration before it (`prev` for
    the first): (picks (W, 6), found (W,), how many of the picks are the chain's own: up to the
    first that differs from the guess, and that one)."""
    before = np.vstack([prev[None, :], guess[:-1]])
    pick, has = _nearest(arm, cand, valid, before)
    differs = np.nonzero(np.any(pick != guess, axis=1))[0]
    return pick, has, int(differs[0]) + 1 if len(differs) else len(pick)


def _nearest(arm: ArmPreset, cand, valid, before) -> tuple[np.ndarray, np.ndarray]:
    """For W poses' candidates (W, 8, 6), the one within the ranges nearest `before` (W, 6)
    (the turn of each joint nearest it, `_turns`), clipped to the ranges: (q (W, 6), found (W,))."""
    c = _turns(arm, cand, before[:, None, :])
    ok = valid & within_limits(arm, c)
    cost = np.where(ok, joint_distance(arm, c, before[:, None, :]), np.inf)
    q = c[np.arange(len(c)), np.argmin(cost, axis=1)]
    return np.clip(q, arm.lower, arm.upper), ok.any(axis=1)


def refine(solve, points, rots, u0, u1, qs, us, max_jump, depth) -> bool:
    """Append the configuration at u1 (fractional index along `points`), halving from u0 where
    a joint would jump more than `max_jump` or there is no solution (up to `depth` halvings).
    `solve(T, seed)` is the arm's IK near a seed (every arm's `solve_path` refines with this)."""
    i = int(np.floor(u1)) if u1 < len(points) - 1 else len(points) - 2
    i = max(0, min(i, len(points) - 2))
    t = u1 - i
    p = (1 - t) * points[i] + t * points[i + 1]
    from scipy.spatial.transform import Rotation, Slerp

    R = Slerp([0.0, 1.0], Rotation.concatenate([rots[i], rots[i + 1]]))([t])[0]
    q = solve(pose(p, R), qs[-1])
    if q is not None and np.max(np.abs(q - qs[-1])) <= max_jump:
        qs.append(q)
        us.append(u1)
        return True
    if depth == 0:
        return False
    mid = 0.5 * (u0 + u1)
    return refine(solve, points, rots, u0, mid, qs, us, max_jump, depth - 1) and refine(
        solve, points, rots, mid, u1, qs, us, max_jump, depth - 1
    )
