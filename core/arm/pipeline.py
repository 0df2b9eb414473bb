"""The arm stage of every plan (path -> arm -> trajectory; docs/architecture.md).

`follow(scene, path)` turns a gripper path (workspace frame, metres) into a checked, timed joint
trajectory for the scene's arm, whatever arm it is (core.interfaces.Arm: the same steps for the
paper's D-H arm and a URDF arm): working radius (Eqs. 7-8) -> IK along the path, one branch ->
timing (toppra) -> whole-arm collision and clearance along the executed path (fcl, Eq. 2) ->
energy (pinocchio, Eq. 5) -> grasp (pymunk, Eqs. 3, 4, 6). The first check that fails gives the
one-line reason. The scene (core.arm.scene.Scene: the arm, the obstacles in its base frame, its
colliders) is built once by core.pipeline and handed down.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from core.arm import energy as en
from core.arm import kinematics
from core.arm.collision import Hit
from core.arm.grasp import check_grasp
from core.arm.scene import arm_of  # noqa: F401 (the faces' entry to a scenario's arm)

PATH_STEP = 0.002  # m: the gripper path is resampled at least this densely before IK
CHECK_STEP = 0.001  # m of gripper path between collision samples (then certified or halved)
MAX_REFINE = 12  # halvings allowed where the collision check cannot certify an interval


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
        names = self.details.get("joint_names")  # the arm's own (`follow`)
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


def motion_bound(arm) -> np.ndarray:
    """rho (n,): a change dq moves no point of the arm by more than sum_i |dq_i| rho_i
    (`Arm.motion_bound`)."""
    return arm.motion_bound()


def follow(scene, path: np.ndarray) -> ArmResult:
    """Run the whole arm stage on a gripper path (P, 3), workspace frame, metres, for the
    scene's arm (`core.arm.scene.Scene`): the same steps for every arm (core.interfaces.Arm)."""
    from core.arm import timing

    t0 = time.perf_counter()
    arm = scene.arm
    origin = scene.origin
    res = ArmResult(False, "")
    res.details["arm"] = arm.name
    res.details["joint_names"] = list(arm.joint_names)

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
        scene.start.orientation_rpy, scene.goal.orientation_rpy, seg / seg[-1]
    )
    u, q, bad = arm.solve_path(pts, rots)
    if bad is not None:
        return done(
            False,
            f"the arm cannot follow the path at {_cm(pts_ws[bad])}: no joint solution within "
            "the ranges on a continuous branch",
        )
    # FK(IK(p)) against p at every pose the IK solved (those on the path's samples and the
    # poses inserted between them).
    p_at_u = np.column_stack([np.interp(u, np.arange(len(pts)), pts[:, k]) for k in range(3)])
    res.details["ik_max_error_m"] = float(
        np.max(np.linalg.norm(arm.fk(q)[:, :3, 3] - p_at_u, axis=1))
    )
    s = np.interp(u, np.arange(len(pts)), seg)
    try:
        tm, spline, grid = time_along(arm, s, q, res)
    except timing.TimingError as e:
        return done(False, f"the path cannot be timed: {e}")

    # Whole-arm collision along the executed path: the joint spline through the IK poses,
    # sampled densely; intervals the clearance cannot certify are halved (see docs/arm.md).
    col = scene.collider()
    hit, clearance = check_path(col, arm, spline, grid)
    if hit is None:  # the executed samples themselves, checked too (the timed trajectory runs)
        _, _, h = col.sweep(tm.q)
        if h is not None:
            hit = (h, None)
    if hit is None and not (0.0 <= clearance):
        hit = (Hit("?", "?", "the least clearance is not a number"), None)
    res.min_clearance = clearance if hit is None else 0.0
    res.collision_free = hit is None
    if hit is not None:
        h, at = hit
        if h.why:
            return done(False, f"{h.why}: counted as a hit, not a success")
        where = (
            "" if at is None else f" with the gripper at {_cm(arm.fk(spline(at))[:3, 3] - origin)}"
        )
        return done(False, f"the arm's {h.body} hits obstacle {h.obstacle}{where}: not a success")
    payload = scene.part.mass_kg if scene.part is not None else 0.0
    tau = arm.torques(tm.q, tm.qd, tm.qdd, payload)
    res.energy = en.energy(tm.t, tau, tm.qd)
    res.details["peak_torque_nm"] = [round(float(v), 3) for v in np.max(np.abs(tau), axis=0)]
    if not res.energy <= arm.max_energy:  # NaN fails too: E_max is never bypassed
        return done(
            False, f"energy {res.energy:.1f} J exceeds E_max = {arm.max_energy:g} J (Eq. 5)"
        )
    if scene.part is not None and arm.jaws is not None:
        g = check_grasp(arm, scene.part.size, scene.part.mass_kg, res.peak_tcp_accel)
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


def check_path(col, arm, spline, grid, rho=None):
    """(None or (Hit, s), min clearance) along the curve q(s) over `grid` (`spline` is any
    callable that takes an array of s: toppra's spline for the plan, straight joint lines for
    the board's motion), for any arm's collider (core.interfaces.ArmCollider).

    Each grid sample is checked; then every interval whose end clearances do not exceed how far
    any point of the arm can move across it (sum |dq_i| rho_i) is halved until they do (or
    MAX_REFINE halvings). The halving goes level by level: the midpoints of all the intervals at
    one depth are placed at once and queried in one loop (`sweep`). Which intervals are halved
    depends only on each interval's ends, so the points checked, and the least clearance, are
    those of halving one interval after another (`_refine_in_order`); where one touches, that
    order is replayed to name the same contact."""
    rho = arm.motion_bound() if rho is None else rho
    qs = spline(grid)
    # Certify each interval: every point moves at most delta between its ends.
    delta = np.abs(np.diff(qs, axis=0)) @ rho
    dist, k, h = col.sweep(qs, delta=delta)
    if h is not None:
        return (h, grid[k]), 0.0
    best = float(dist.min())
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
            return _refine_in_order(col, spline, todo, rho, float(dist.min()), seen)
        best = min(best, float(dm.min()))
        if depth >= MAX_REFINE:
            break
        lo, hi = np.concatenate([a, m]), np.concatenate([m, b])
        d0, d1 = np.concatenate([da, dm]), np.concatenate([dm, db])
        keep = np.maximum(d0, d1) <= _moves(spline(hi) - spline(lo), rho)
        a, b, da, db = lo[keep], hi[keep], d0[keep], d1[keep]
    return None, best


_check_path = check_path  # its old name (scripts, tests)


def _moves(dq: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """|dq_k| @ rho for each row k, as one 1-D dot product per row: the stacked product
    (K, 6) @ (6,) rounds differently in the last bit, and a certification must not depend on
    how many intervals are halved together."""
    return np.array([row @ rho for row in np.abs(dq)])


def _refine_in_order(col, spline, todo, rho, best, seen):
    """The halving of `check_path` one interval at a time (last in, first out), its first
    contact named; `seen` holds the clearances already measured (a contact is measured again)."""
    while todo:
        a, b, da, db, depth = todo.pop()
        m = 0.5 * (a + b)
        dm = seen.get(m)
        if dm is None:
            h, dm = col.probe(spline(m))
            if h is not None:
                return (h, m), 0.0
        best = min(best, dm)
        if depth >= MAX_REFINE:
            continue
        for lo, hi, d0, d1 in ((a, m, da, dm), (m, b, dm, db)):
            dq = np.abs(spline(hi) - spline(lo)) @ rho
            if max(d0, d1) <= dq:
                todo.append((lo, hi, d0, d1, depth + 1))
    return None, best


def check_motion(scene, traj, path: slice):
    """The whole-arm check of a board motion (straight joint-space lines between its samples,
    as the board moves): (why not, or None; least clearance overall; over `path` only), metres.
    The same certified check as the planned path's (`check_path`)."""
    arm = scene.arm
    col = scene.collider()
    rho = arm.motion_bound()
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
        hit, clearance = check_path(col, arm, line, grid, rho)
        if hit is not None:
            h, at = hit
            if h.why:
                return f"{what}: {h.why} at t = {at:.3f} s: counted as a hit", 0.0, 0.0
            tcp = arm.fk(line(at))[:3, 3] - scene.origin
            return (
                f"{what}: the arm's {h.body} hits obstacle {h.obstacle} at t = {at:.3f} s with the "
                f"gripper at {_cm(tcp)}",
                0.0,
                0.0,
            )
        best = min(best, clearance)
        if sl is path:
            on_path = clearance
    return None, best, on_path


def ends_blocked(scene) -> str | None:
    """Why the scene's arm cannot take the start or the goal pose, or None (one line): the
    part's size and mass first (they need no trajectory), then for each end the working radius,
    an IK solution within the ranges, the whole arm clear."""
    from core.arm.grasp import check_size_and_mass
    from core.arm.mask import REASONS

    arm = scene.arm
    if arm is None:
        return None
    if scene.part is not None and arm.jaws is not None:
        bad = check_size_and_mass(arm, scene.part.size, scene.part.mass_kg)
        if bad is not None:
            return bad.message
    for what, p in (("start", scene.start), ("goal", scene.goal)):
        pb = scene.to_base(p.position)
        reason, detail = 0, ""
        if np.linalg.norm(pb) > arm.working_radius:
            reason, detail = 1, f" R_max = {arm.working_radius * 100:g} cm"
        else:
            T = kinematics.pose_rpy(pb, p.orientation_rpy)
            q = arm.ik_nearest(T, np.asarray(arm.home))
            if q is None:
                reason = 2
            else:
                h = scene.collider().check(q)
                if h is not None:
                    reason, detail = 3, f" (its {h.body} hits {h.obstacle})"
        if reason:
            return f"no path: the arm cannot take the {what} {_cm(p.position)}: {REASONS[reason]}{detail}"
    return None


def follow_result(problem, result, scene):
    """The planner's result with the arm stage's keys; not a success if the arm cannot follow.

    If the final (smoothed) path makes the arm collide, the planner's grid path, whose cells the
    arm can all take (the mask), is tried instead (`arm_path = "grid"`): smoothing pulls the
    path close to the boxes, where the gripper point is clear but the links may not be.
    """
    import dataclasses

    from core.geometry import path_length

    if scene is None or scene.arm is None:
        return result
    part = scene.part is not None
    if not result.success:
        result = null_arm_keys(scene, result)
        return dataclasses.replace(
            result, extra={**result.extra, "arm_mask_s": round(problem.arm_mask_s, 6)}
        )
    t0 = time.perf_counter()
    ar = follow(scene, result.path)
    path, arm_path, message = result.path, "planned", ar.message
    if not ar.ok and ar.collision_free is False and len(result.waypoints) >= 2:
        from core import smoothing  # numba's: loaded only for this fallback

        grid_path = smoothing.densify(result.waypoints, problem.grid.resolution / 4)
        if not np.array_equal(grid_path, result.path) and problem.checker.path_free(grid_path):
            ar2 = follow(scene, grid_path)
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


def null_arm_keys(scene, result):
    """A failed result with the arm's keys present and null (the JSON keeps one shape)."""
    import dataclasses

    from core.arm.grasp import check_size_and_mass

    if scene is None or scene.arm is None:
        return result
    arm, part = scene.arm, scene.part
    keys = ArmResult(False, "").to_json(part is not None)
    if part is not None and arm.jaws is not None:
        if check_size_and_mass(arm, part.size, part.mass_kg) is not None:
            keys["grasp_ok"] = False
    return dataclasses.replace(result, extra={**result.extra, **keys})
