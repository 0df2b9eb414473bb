"""The joint trajectory sent to the board for a planning result.

When the arm model has given the result a trajectory (`result.extra["joint_trajectory"]`, with
`t_s` and `q_deg`), that is what is sent, slowed to the board's limits and resampled as
`esaco hil stream --plan` does. Until then a *synthetic* one is derived from the path:
the gripper point is put in a base frame below the workspace, q1 is its azimuth and q2, q3 come
from a two-link planar inverse kinematics with made-up link lengths; q4 = q6 = 0 and q5 keeps the
gripper level. It is labelled as such everywhere: it exercises the board and the link, it is not
the arm's kinematics. Either way the trajectory starts at home (all zero, where `arm` puts the
arm) with an approach move, and is timed so that no joint exceeds half its speed limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

HOME_DEG = np.zeros(6)
GRIPPER_DEG = 45.0
SPEED_FRACTION = 0.5
MIN_STEP_S = 0.04
MAX_SAMPLES = 120


@dataclass(frozen=True)
class JointTrajectory:
    t_s: np.ndarray  # (N,)
    q_deg: np.ndarray  # (N, 6)
    source: str  # "arm model" or "synthetic (from the path, not the arm's IK)"

    @property
    def synthetic(self) -> bool:
        return self.source.startswith("synthetic")

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0])


def _limits():
    from hil.board import LIMITS  # the joint limits of the firmware (firmware/limits.csv)

    return LIMITS[:6]


def retime(
    q_deg: np.ndarray, start_deg: np.ndarray = HOME_DEG, dt_s: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Prefix the move from `start_deg` and give each step the time that keeps every joint
    within SPEED_FRACTION of its limit (at least MIN_STEP_S, and at least the step's own
    `dt_s` when the trajectory comes timed); times in whole milliseconds."""
    lim = _limits()
    vmax = np.array([j.max_speed_deg_s for j in lim]) * SPEED_FRACTION
    q = np.vstack([np.asarray(start_deg, float)[None, :], np.asarray(q_deg, float)])
    own = np.zeros(len(q) - 1) if dt_s is None else np.concatenate([[0.0], np.asarray(dt_s)])
    steps = []
    rows = [q[0]]
    for k, (a, b) in enumerate(zip(q[:-1], q[1:])):
        need = max(float(np.max(np.abs(b - a) / vmax)), float(own[k]))
        # a long move (the approach) is split so every segment stays within the board's 65 s
        n = max(1, math.ceil(need / 1.0))
        for i in range(1, n + 1):
            rows.append(a + (b - a) * i / n)
            steps.append(max(MIN_STEP_S, need / n))
    dt = np.ceil(np.array(steps) * 1000 - 1e-6) / 1000
    t = np.concatenate([[0.0], np.cumsum(dt)])
    return t, np.array(rows)


def synthetic_from_path(path_m: np.ndarray, scenario) -> np.ndarray:
    """Six joint angles (degrees) per path point; see the module docstring (not the arm's IK)."""
    lim = _limits()
    pts = np.asarray(path_m, float)
    if len(pts) > MAX_SAMPLES:
        idx = np.linspace(0, len(pts) - 1, MAX_SAMPLES).round().astype(int)
        pts = pts[idx]
    ws = scenario.workspace
    lo, hi = np.array(ws.min), np.array(ws.max)
    if ws.origin_in_base is not None:
        base = pts + np.array(ws.origin_in_base)
    else:  # the base under the middle of the workspace's near edge
        base = pts - np.array([(lo[0] + hi[0]) / 2, lo[1] - 0.1 * (hi[1] - lo[1]), lo[2]])
    reach = float(np.max(np.linalg.norm(base, axis=1))) * 1.1 + 1e-9
    l1 = l2 = reach / 2
    x, y, z = base[:, 0], base[:, 1], base[:, 2]
    q1 = np.degrees(np.arctan2(y, x)) - 90.0
    r = np.hypot(x, y)
    d = np.clip((r**2 + z**2 - l1**2 - l2**2) / (2 * l1 * l2), -1.0, 1.0)
    elbow = np.arccos(d)
    shoulder = np.arctan2(z, r) + np.arctan2(l2 * np.sin(elbow), l1 + l2 * np.cos(elbow))
    q2 = 90.0 - np.degrees(shoulder)
    q3 = np.degrees(elbow) - 90.0
    q5 = -(q2 + q3) * 0.5
    q = np.column_stack([q1, q2, q3, np.zeros_like(q1), q5, np.zeros_like(q1)])
    lo_j = np.array([j.min_deg for j in lim]) * 0.9
    hi_j = np.array([j.max_deg for j in lim]) * 0.9
    return np.clip(q, lo_j, hi_j)


def _from_arm_model(t: np.ndarray, q: np.ndarray) -> JointTrajectory:
    """The arm's trajectory as `esaco hil stream --plan` sends it (hil.board.slow_to_limits,
    then resample at one servo frame), after an approach move from home at half speed."""
    from hil.board import resample, slow_to_limits

    t, _ = slow_to_limits(t, q)
    t, q = resample(t, q, 0.02)
    t_in, q_in = retime(q[:1])  # home -> the first sample
    t_out = np.concatenate([t_in, t_in[-1] + (t[1:] - t[0])])
    q_out = np.vstack([q_in, q[1:]])
    t_out = np.round(t_out * 1000) / 1000  # whole milliseconds, as the board counts
    return JointTrajectory(t_out, q_out, "arm model")


def for_result(result, scenario) -> JointTrajectory:
    """The trajectory to send for a result: the arm model's if it has one, else synthetic."""
    traj = getattr(result, "trajectory", None)
    jt = None if traj is None else traj.to_json()
    if jt:
        return _from_arm_model(np.asarray(jt["t_s"], float), np.asarray(jt["q_deg"], float))
    if len(result.path) < 2:
        raise ValueError("this result has no path to send")
    t, q = retime(synthetic_from_path(result.path, scenario))
    return JointTrajectory(t, q, "synthetic (from the path, not the arm's IK)")
