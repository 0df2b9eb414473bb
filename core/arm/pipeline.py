"""The arm stage of every plan (path -> arm -> trajectory; docs/architecture.md).

`follow(scenario, path)` turns a gripper path (workspace frame, metres) into a checked, timed joint
trajectory: working radius (Eqs. 7-8) -> IK along the path, one branch -> timing (toppra) ->
whole-arm collision and clearance along the executed path (fcl, Eq. 2) -> energy (pinocchio,
Eq. 5) -> grasp (pymunk, Eqs. 3, 4, 6). The first check that fails gives the one-line reason.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from core.arm import kinematics
from core.arm.preset import NONE, ArmPreset, load_preset

PATH_STEP = 0.002  # m: the gripper path is resampled at least this densely before IK
CHECK_STEP = 0.001  # m of gripper path between collision samples (then certified or halved)
MAX_REFINE = 12  # halvings allowed where the collision check cannot certify an interval


def arm_of(scenario) -> ArmPreset | None:
    """The scenario's arm (the default preset when it has no [arm] table); None for "none".

    When the arm file names the board's actuator profile, this is the arm with the tighter of the
    two sets of limits (core.arm.actuators.limited): everything downstream (the allowed-cell mask,
    IK, timing, energy, the motion) sees the limits of the motion the board runs."""
    from core.arm import actuators

    if scenario.arm is not None and scenario.arm.urdf is not None:  # a URDF arm (core.arm.urdf)
        from core.arm import urdf

        return urdf.load(scenario.arm.urdf)
    name = scenario.arm.preset if scenario.arm is not None else "paper-6dof"
    if name == NONE:
        return None
    arm = load_preset(name, relative_to=scenario.source)
    return actuators.limited(arm, actuators.profile_of(arm))


def preload() -> None:
    """Import the libraries the arm stage uses (scipy.spatial and scipy.interpolate, toppra
    without pyplot, pinocchio, python-fcl, pymunk), so that its first run does not pay for them
    (the app's planning process calls it before its first job)."""
    import fcl  # noqa: F401
    import pinocchio  # noqa: F401
    import pymunk  # noqa: F401
    import scipy.interpolate  # noqa: F401
    import scipy.spatial.transform  # noqa: F401

    from core.arm import energy, grasp, motion, timing  # noqa: F401
    from core.lazy import toppra

    toppra()  # with pyplot lazy, then the submodules timing uses
    import toppra.algorithm  # noqa: F401
    import toppra.constraint  # noqa: F401


def trajectory_of(result):
    """The `ArmTrajectory` of a result the arm stage timed, or None (no arm, or it failed)."""
    return getattr(result, "trajectory", None)


@dataclass
class ArmResult:
    ok: bool
    message: str
    collision_free: bool | None = None
    min_clearance: float | None = None  # m
    duration: float | None = None
    energy: float | None = None
    grasp_ok: bool | None = None
    t: np.ndarray | None = None
    q: np.ndarray | None = None
    peak_tcp_accel: float | None = None
    seconds: float = 0.0
    details: dict = field(default_factory=dict)

    def trajectory(self):
        from core.interfaces import ArmTrajectory

        if self.t is None:
            return None
        names = self.details.get("joint_names")  # a URDF arm's own (core.arm.urdf_stage)
        names = tuple(names or (f"q{i + 1}" for i in range(np.shape(self.q)[1])))
        return ArmTrajectory(self.t, self.q, names)

    def to_json(self, with_part: bool) -> dict:
        d = {
            "arm_collision_free": self.collision_free,
            "min_clearance_cm": None
            if self.min_clearance is None
            else round(self.min_clearance * 100, 6),
            "duration_s": None if self.duration is None else round(self.duration, 6),
            "energy_j": None if self.energy is None else round(self.energy, 6),
            "arm_s": round(self.seconds, 6),
        }
        if self.peak_tcp_accel is not None:
            d["peak_gripper_accel_m_s2"] = round(self.peak_tcp_accel, 6)
        if with_part:
            d["grasp_ok"] = self.grasp_ok
        d.update(self.details)
        return d


def _cm(p) -> str:
    return "(" + ", ".join(f"{v * 100:.3g}" for v in p) + ") cm"


def resample(path: np.ndarray, step: float) -> np.ndarray:
    """The path with points inserted so no segment is longer than `step` (vertices kept)."""
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(math.ceil(np.linalg.norm(b - a) / step)))
        out.append(a + (b - a) * (np.arange(1, n + 1)[:, None] / n))
    pts = np.vstack(out)
    keep = np.r_[True, np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-12]
    return pts[keep]


def motion_bound(arm: ArmPreset) -> np.ndarray:
    """rho_i (6,): no point of the arm's envelopes is farther than rho_i from joint i's axis, so
    a change dq moves every point by at most sum_i |dq_i| rho_i."""
    lk = arm.links
    g = arm.gripper
    rest = np.array([sum(abs(x.a) + abs(x.d) for x in lk[i:]) for i in range(6)])
    size = g.length + max(g.body_size) + max(x.radius for x in lk) + arm.base_radius
    return rest + size


def follow(scenario, path: np.ndarray, arm: ArmPreset | None = None) -> ArmResult:
    """Run the whole arm stage on a gripper path (P, 3), workspace frame, metres."""
    from core.arm import energy as en
    from core.arm import timing
    from core.arm.collision import ArmCollision, obstacles_in_base, origin_in_base
    from core.arm.grasp import check_grasp

    t0 = time.perf_counter()
    arm = arm or arm_of(scenario)
    if not isinstance(arm, ArmPreset):  # a URDF arm: the same stage on its own model
        from core.arm import urdf_stage

        return urdf_stage.follow(scenario, path, arm)
    origin = np.asarray(origin_in_base(scenario))
    res = ArmResult(False, "")

    def done(ok: bool, message: str) -> ArmResult:
        res.ok, res.message = ok, message
        res.seconds = time.perf_counter() - t0
        return res

    pts_ws = resample(np.asarray(path, dtype=np.float64), PATH_STEP)
    pts = pts_ws + origin
    radius = np.linalg.norm(pts, axis=1)
    if np.any(radius > arm.working_radius):
        k = int(np.argmax(radius > arm.working_radius))
        return done(
            False,
            f"the path leaves the working radius R_max = {arm.working_radius * 100:g} cm at "
            f"{_cm(pts_ws[k])} (Eqs. 7-8)",
        )
    seg = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))]
    rots = kinematics.orientations(
        scenario.start.orientation_rpy, scenario.goal.orientation_rpy, seg / seg[-1]
    )
    u, q, bad = kinematics.solve_path(arm, pts, rots)
    if bad is not None:
        return done(
            False,
            f"the arm cannot follow the path at {_cm(pts_ws[bad])}: no joint solution within "
            "the ranges on a continuous branch",
        )
    s = np.interp(u, np.arange(len(pts)), seg)
    try:
        tm, spline, grid = time_along(arm, s, q, res)
    except timing.TimingError as e:
        return done(False, f"the path cannot be timed: {e}")

    # Whole-arm collision along the executed path: the joint spline through the IK poses,
    # sampled densely; intervals the clearance cannot certify are halved (see docs/arm.md).
    col = ArmCollision(arm, obstacles_in_base(scenario))
    rho = motion_bound(arm)
    hit, clearance = _check_path(col, arm, spline, grid, rho)
    res.min_clearance = clearance
    res.collision_free = hit is None
    if hit is not None:
        body, obstacle, at = hit
        tcp = kinematics.fk(arm, spline(at))[:3, 3] - origin
        return done(
            False,
            f"the arm's {body} hits obstacle {obstacle} with the gripper at {_cm(tcp)}: not a success",
        )
    payload = scenario.part.mass_kg if scenario.part is not None else 0.0
    tau = en.torques(arm, tm.q, tm.qd, tm.qdd, payload)
    res.energy = en.energy(tm.t, tau, tm.qd)
    res.details["peak_torque_nm"] = [round(float(v), 3) for v in np.max(np.abs(tau), axis=0)]
    if res.energy > arm.max_energy:
        return done(
            False, f"energy {res.energy:.1f} J exceeds E_max = {arm.max_energy:g} J (Eq. 5)"
        )
    if scenario.part is not None:
        g = check_grasp(arm, scenario.part.size, scenario.part.mass_kg, res.peak_tcp_accel)
        res.grasp_ok = g.ok
        if not g.ok:
            return done(False, g.message)
    return done(True, "path found; the arm follows it")


def time_along(arm, s: np.ndarray, q: np.ndarray, res: ArmResult):
    """Time the joint path q(s) within the arm's limits (toppra) into `res`'s timing fields.

    Returns (the timed trajectory, the joint spline q(s) through the IK poses, the grid over s
    that the whole-arm collision check samples). Raises `core.arm.timing.TimingError`. Shared by
    the D-H and the URDF arm stages."""
    from core.arm import timing
    from core.lazy import toppra

    tm = timing.time_path(arm, s, q)
    res.t, res.q, res.duration = tm.t, tm.q, tm.duration
    res.peak_tcp_accel = float(np.max(tm.tcp_acc))
    res.details["time_scale"] = round(tm.scale, 6)
    spline = toppra().SplineInterpolator(s, q)  # without loading matplotlib.pyplot (core/lazy.py)
    grid = np.linspace(s[0], s[-1], max(int((s[-1] - s[0]) / CHECK_STEP) + 1, 2 * len(s)))
    return tm, spline, grid


def _check_path(col, arm, spline, grid, rho):
    """(None or (body, obstacle, s), min clearance) along the curve q(s) over `grid` (`spline`
    is any callable that takes an array of s: toppra's spline for the plan, straight joint lines
    for the board's motion).

    Each grid sample is checked; then every interval whose end clearances do not exceed how far
    any point of the arm can move across it (sum |dq_i| rho_i) is halved until they do (or
    MAX_REFINE halvings). The halving goes level by level: the midpoints of all the intervals at
    one depth are placed at once and queried in one loop (`ArmCollision.sweep`). Which intervals
    are halved depends only on each interval's ends, so the points checked, and the least
    clearance, are those of halving one interval after another (`_refine_in_order`); where one
    touches, that order is replayed to name the same contact."""
    qs = spline(grid)
    dist, k, h = col.sweep(qs)
    if h is not None:
        return (h.body, h.obstacle, grid[k]), 0.0
    best = float(dist.min())
    # Certify each interval: every point moves at most delta between its ends.
    delta = np.abs(np.diff(qs, axis=0)) @ rho
    first = np.nonzero(np.maximum(dist[:-1], dist[1:]) <= delta)[0]
    a, b, da, db = grid[first], grid[first + 1], dist[first], dist[first + 1]
    seen: dict[float, float] = {}  # midpoint s -> clearance, for the replay
    for depth in range(MAX_REFINE + 1):
        if not len(a):
            break
        m = 0.5 * (a + b)
        dm, k, h = col.sweep(spline(m))
        seen.update(zip(m[: len(dm)].tolist(), dm.tolist()))
        if h is not None:
            todo = [(grid[j], grid[j + 1], dist[j], dist[j + 1], 0) for j in first]
            return _refine_in_order(col, arm, spline, todo, rho, float(dist.min()), seen)
        best = min(best, float(dm.min()))
        if depth >= MAX_REFINE:
            break
        lo, hi = np.concatenate([a, m]), np.concatenate([m, b])
        d0, d1 = np.concatenate([da, dm]), np.concatenate([dm, db])
        keep = np.maximum(d0, d1) <= _moves(spline(hi) - spline(lo), rho)
        a, b, da, db = lo[keep], hi[keep], d0[keep], d1[keep]
    return None, best


def _moves(dq: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """|dq_k| @ rho for each row k, as one 1-D dot product per row: the stacked product
    (K, 6) @ (6,) rounds differently in the last bit, and a certification must not depend on
    how many intervals are halved together."""
    return np.array([row @ rho for row in np.abs(dq)])


def _refine_in_order(col, arm, spline, todo, rho, best, seen):
    """The halving of `_check_path` one interval at a time (last in, first out), its first
    contact named; `seen` holds the clearances already measured (a contact is measured again)."""
    while todo:
        a, b, da, db, depth = todo.pop()
        m = 0.5 * (a + b)
        dm = seen.get(m)
        if dm is None:
            col.place(kinematics.frames(arm, spline(m)))
            h = col.hit()
            if h is not None:
                return (h.body, h.obstacle, m), 0.0
            dm = col.distance()[0]
        best = min(best, dm)
        if depth >= MAX_REFINE:
            continue
        for lo, hi, d0, d1 in ((a, m, da, dm), (m, b, dm, db)):
            dq = np.abs(spline(hi) - spline(lo)) @ rho
            if max(d0, d1) <= dq:
                todo.append((lo, hi, d0, d1, depth + 1))
    return None, best


def check_motion(scenario, arm, traj, path: slice):
    """The whole-arm check of a board motion (straight joint-space lines between its samples,
    as the board moves): (why not, or None; least clearance overall; over `path` only), metres.
    The same certified check as the planned path's (`_check_path`)."""
    from core.arm.collision import ArmCollision, obstacles_in_base, origin_in_base

    col = ArmCollision(arm, obstacles_in_base(scenario))
    origin = np.asarray(origin_in_base(scenario))
    rho = motion_bound(arm)
    t, q = traj.t, traj.q

    def line(s):
        s = np.asarray(s, float)
        out = np.column_stack([np.interp(np.atleast_1d(s), t, q[:, j]) for j in range(q.shape[1])])
        return out if s.ndim else out[0]

    parts = (
        ("the approach from the current pose", slice(0, path.start + 1)),
        ("the planned path", path),
        ("the return", slice(path.stop - 1, len(t))),
    )
    best, on_path = math.inf, math.inf
    for what, sl in parts:
        grid = t[sl]
        if len(grid) < 2:
            continue
        hit, clearance = _check_path(col, arm, line, grid, rho)
        if hit is not None:
            body, obstacle, at = hit
            tcp = kinematics.fk(arm, line(at))[:3, 3] - origin
            return (
                f"{what}: the arm's {body} hits obstacle {obstacle} at t = {at:.3f} s with the "
                f"gripper at {_cm(tcp)}",
                0.0,
                0.0,
            )
        best = min(best, clearance)
        if sl is path:
            on_path = clearance
    return None, best, on_path


def check_ends(scenario) -> str | None:
    """Why the scenario's arm cannot take the start or the goal pose, or None (one line)."""
    return ends_blocked(scenario, arm_of(scenario))


def ends_blocked(scenario, arm) -> str | None:
    """`check_ends` for the arm the caller loaded (core.pipeline loads it once per run)."""
    from core.arm.collision import ArmCollision, obstacles_in_base, origin_in_base
    from core.arm.mask import REASONS

    if arm is None:
        return None
    if not isinstance(arm, ArmPreset):
        from core.arm import urdf_stage

        return urdf_stage.check_ends(scenario, arm)
    if scenario.part is not None:  # size and mass need no trajectory: say so before planning
        from core.arm.grasp import check_size_and_mass

        bad = check_size_and_mass(arm, scenario.part.size, scenario.part.mass_kg)
        if bad is not None:
            return bad.message
    origin = np.asarray(origin_in_base(scenario))
    col = None
    for what, p in (("start", scenario.start), ("goal", scenario.goal)):
        pb = np.asarray(p.position) + origin
        reason, detail = 0, ""
        if np.linalg.norm(pb) > arm.working_radius:
            reason, detail = 1, f" R_max = {arm.working_radius * 100:g} cm"
        else:
            T = kinematics.pose_rpy(pb, p.orientation_rpy)
            q = kinematics.ik_nearest(arm, T, np.asarray(arm.home))
            if q is None:
                reason = 2
            else:
                col = col or ArmCollision(arm, obstacles_in_base(scenario))
                h = col.check(q)
                if h is not None:
                    reason, detail = 3, f" ({h.body} with {h.obstacle})"
        if reason:
            return f"no path: the arm cannot take the {what} {_cm(p.position)}: {REASONS[reason]}{detail}"
    return None


def apply(problem, result):
    """`follow_result` with the scenario's arm."""
    return follow_result(problem, result, arm_of(problem.scenario))


def follow_result(problem, result, arm):
    """The planner's result with the arm stage's keys; not a success if the arm cannot follow.

    If the final (smoothed) path makes the arm collide, the planner's grid path, whose cells the
    arm can all take (the mask), is tried instead (`arm_path = "grid"`): smoothing pulls the
    path close to the boxes, where the gripper point is clear but the links may not be.
    """
    import dataclasses

    from core.geometry import path_length

    scenario = problem.scenario
    if arm is None:
        return result
    part = scenario.part is not None
    if not result.success:
        result = null_arm_keys(scenario, result, arm)
        return dataclasses.replace(
            result, extra={**result.extra, "arm_mask_s": round(problem.arm_mask_s, 6)}
        )
    t0 = time.perf_counter()
    ar = follow(scenario, result.path, arm)
    path, arm_path, message = result.path, "planned", ar.message
    if not ar.ok and ar.collision_free is False and len(result.waypoints) >= 2:
        from core import smoothing  # numba's: loaded only for this fallback

        grid_path = smoothing.densify(result.waypoints, problem.grid.resolution / 4)
        if not np.array_equal(grid_path, result.path) and problem.checker.path_free(grid_path):
            ar2 = follow(scenario, grid_path, arm)
            if ar2.ok:
                ar, path, arm_path = ar2, grid_path, "grid"
                message = (
                    "path found; the smoothed path made the arm collide "
                    f"({message.split(': not a success')[0]}), so the grid path is used"
                )
    ar.seconds = time.perf_counter() - t0
    keys = ar.to_json(part)
    keys["arm_mask_s"] = round(problem.arm_mask_s, 6)
    keys["arm_path"] = arm_path
    return dataclasses.replace(
        result,
        success=ar.ok,
        message=message if ar.ok else ar.message,
        path=path,
        path_length=path_length(path),
        extra={**result.extra, **keys},
        trajectory=ar.trajectory(),
    )


def without_arm(scenario, result):
    """`null_arm_keys` with the scenario's arm."""
    return null_arm_keys(scenario, result, arm_of(scenario))


def null_arm_keys(scenario, result, arm):
    """A failed result with the arm's keys present and null (the JSON keeps one shape)."""
    import dataclasses

    if arm is None:
        return result
    keys = ArmResult(False, "").to_json(scenario.part is not None)
    if scenario.part is not None and isinstance(arm, ArmPreset):
        from core.arm.grasp import check_size_and_mass

        if check_size_and_mass(arm, scenario.part.size, scenario.part.mass_kg) is not None:
            keys["grasp_ok"] = False
    return dataclasses.replace(result, extra={**result.extra, **keys})
