"""Time-optimal timing of a joint path with toppra (TOPP-RA), then a check by arithmetic.

The joint path q(s) is a cubic spline (toppra's `SplineInterpolator`) through the IK
configurations, with s the gripper's arc length in metres. A seventh path coordinate equal to s
carries the gripper's Cartesian limits: its speed is the TCP speed (6.2 m/s at most) and its
acceleration the tangential TCP acceleration. Joint speed and acceleration limits come from the
preset. toppra solves on a dense grid (`GRID_POINTS`; with toppra's default grid the acceleration
limit was overshot by about 23% between grid points) with the constant-acceleration
parametrizer.

Then the trajectory is sampled every `DT` seconds and the speeds and accelerations are computed
from the samples by finite differences (the same arithmetic a reader of `joint_trajectory` does),
together with the TCP's speed and acceleration by FK. If any exceeds its limit (toppra
interpolates between grid points; the spline may ring at a sharp corner), the whole trajectory is
slowed uniformly by the factor that brings the worst one back within its limit (time scaling by
k divides speeds by k and accelerations by k^2), so the samples always respect every limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

GRID_POINTS = 1000
DT = 0.005  # s, the sampling of the output trajectory


# Peak bytes a plan takes per trajectory sample (every DT): the timed arrays, the whole-arm
# check's grid, the board motion with its approach and return, the JSON `joint_trajectory` and a
# recording, all Python floats at their peak; an upper estimate (docs/limits.md), several times
# the slope measured as the peak resident memory of `esaco plan --json` of one scene at two TCP
# speed limits (the same path, its samples in proportion). With the memory budget of
# core.scenario (2 GiB) a motion may have 524,288 samples, 43 minutes.
BYTES_PER_SAMPLE = 4096


class TimingError(RuntimeError):
    pass


def max_samples() -> int:
    """The most samples a timed motion may have: the memory budget over BYTES_PER_SAMPLE."""
    from core.scenario import memory_budget

    return max(memory_budget() // BYTES_PER_SAMPLE, 1)


def check_duration(T: float, what: str = "the timed path") -> int:
    """The samples (every DT) of a motion of T seconds; TimingError, before anything is
    allocated, when T is not finite or they exceed `max_samples()`."""
    if not (T >= 0 and math.isfinite(T)):
        raise TimingError(f"{what} has no finite duration ({T!r} s)")
    n = int(math.ceil(T / DT))
    if n > max_samples():
        raise TimingError(
            f"{what} takes {T:.4g} s, {n:,} samples at {DT * 1000:g} ms; at most "
            f"{max_samples():,} fit the memory budget (raise the arm's speed or acceleration "
            "limits, or ESACO_MEMORY_BUDGET)"
        )
    return n


def motion_estimate(arm, diagonal: float) -> tuple[float, str]:
    """(seconds, what limits it) of the slowest simple motion the arm's limits allow: the TCP
    across `diagonal` metres at its speed and acceleration limits, or one joint through its whole
    range at its own (a trapezoid: distance / speed + speed / acceleration). Checked at load
    (core.scenario) against the same memory budget as the grid, before any work starts."""
    out = (
        diagonal / arm.max_tcp_speed + arm.max_tcp_speed / arm.max_tcp_accel,
        "max_tcp_speed_m_s",
    )
    lo, hi = arm.lower, arm.upper
    v, a = np.asarray(arm.max_speed, float), np.asarray(arm.max_accel, float)
    joint = (hi - lo) / v + v / a
    k = int(np.argmax(joint))
    if joint[k] > out[0]:
        out = (float(joint[k]), f"joint {k + 1}")
    return out


@dataclass(frozen=True, eq=False)
class Timed:
    t: np.ndarray  # (K,) s
    q: np.ndarray  # (K, 6) rad
    qd: np.ndarray  # (K, 6) rad/s, from the samples (central differences)
    qdd: np.ndarray  # (K, 6) rad/s^2, from the samples (second differences)
    tcp: np.ndarray  # (K, 3) m, TCP positions by FK
    tcp_acc: np.ndarray  # (K,) m/s^2, magnitude of the TCP acceleration, from the samples
    duration: float
    scale: float  # the uniform slow-down applied after toppra (1 = none)
    toppra_duration: float


def finite_differences(t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Speeds of each interval (K-1, ...) and second divided differences (K-2, ...) times 2:
    for a smooth x, each is x' or x'' at some instant inside the interval (mean value theorem)."""
    dt = np.diff(t)
    shape = (-1,) + (1,) * (x.ndim - 1)
    v = np.diff(x, axis=0) / dt.reshape(shape)
    a = 2 * (v[1:] - v[:-1]) / (t[2:] - t[:-2]).reshape(shape)
    return v, a


def time_path(arm, s: np.ndarray, q: np.ndarray) -> Timed:
    """Time the joint path q (M, n) at TCP arc lengths s (M,) (strictly increasing)."""
    from core.lazy import toppra

    ta = toppra()  # without loading matplotlib.pyplot (core/lazy.py)
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    ta.setup_logging("WARNING")
    if len(s) < 2 or s[-1] - s[0] <= 0:
        raise TimingError("the path has no length")
    way = np.column_stack([q, s])
    path = ta.SplineInterpolator(s, way)
    vlim = np.concatenate([arm.max_speed, [arm.max_tcp_speed]])
    alim = np.concatenate([arm.max_accel, [arm.max_tcp_accel]])
    pc_v = constraint.JointVelocityConstraint(np.column_stack([-vlim, vlim]))
    pc_a = constraint.JointAccelerationConstraint(np.column_stack([-alim, alim]))
    grid = np.linspace(s[0], s[-1], max(GRID_POINTS, 2 * len(s)))
    inst = algo.TOPPRA([pc_v, pc_a], path, gridpoints=grid, parametrizer="ParametrizeConstAccel")
    traj = inst.compute_trajectory(0, 0)
    if traj is None:
        raise TimingError("toppra found no feasible timing of the path")
    T = float(traj.duration)
    n = max(check_duration(T), 4)
    t = np.linspace(0.0, T, n + 1)
    qs = np.asarray(traj(t))[:, : q.shape[1]]
    tcp = arm.fk(qs)[:, :3, 3]
    v, a = finite_differences(t, qs)
    tv, ta_ = finite_differences(t, tcp)
    ratios = [
        np.max(np.abs(v) / arm.max_speed),
        np.sqrt(np.max(np.abs(a) / arm.max_accel)),
        np.max(np.linalg.norm(tv, axis=1)) / arm.max_tcp_speed,
        np.sqrt(np.max(np.linalg.norm(ta_, axis=1)) / arm.max_tcp_accel),
    ]
    k = max(1.0, *[float(r) for r in ratios])
    if not np.isfinite(k):
        raise TimingError("the timed path has an infinite speed or acceleration")
    t = t * k
    v, a = finite_differences(t, qs)
    tv, ta_ = finite_differences(t, tcp)
    qd = np.vstack([v[:1], 0.5 * (v[1:] + v[:-1]), v[-1:]])
    qdd = np.vstack([a[:1], a, a[-1:]])
    tcp_acc = np.linalg.norm(np.vstack([ta_[:1], ta_, ta_[-1:]]), axis=1)
    return Timed(t, qs, qd, qdd, tcp, tcp_acc, float(t[-1]), k, T)
