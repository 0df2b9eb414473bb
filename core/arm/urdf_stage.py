"""The arm stage for a URDF arm (core.arm.urdf): the same steps and the same result as
core.arm.pipeline.follow for the D-H presets, on pinocchio's model and the URDF's collision
geometry.

working radius -> IK along the path (numerical, each pose seeded from the previous one) ->
timing (toppra, core.arm.timing) -> whole-arm collision and clearance along the executed path
(python-fcl, certified between samples by the arm's motion bound) -> energy (pinocchio RNEA on
the URDF's inertias). The grasp check (Eqs. 3, 4, 6) needs the jaw data of the D-H presets and is
not made (`grasp_ok` null); the part's mass is carried in the torques.
"""

from __future__ import annotations

import math
import time

import numpy as np

from core.arm import kinematics
from core.arm.urdf import DistanceFailure, UrdfArm, UrdfCollision, box_obstacles

MAX_REFINE = 12
# check_path measures a path's samples exactly only where their lower bounds leave it open when an
# exact distance costs at least this many lower bounds (a third to a half of the samples need
# one near the obstacles of the UR5 scenes).
BOUND_PAYS = 3.0


def _cm(p) -> str:
    return "(" + ", ".join(f"{v * 100:.3g}" for v in p) + ") cm"


def obstacles_in_base(scenario) -> list:
    """The scenario's obstacles (boxes, and meshes where core.mesh gives them) as fcl
    (name, geometry, pose) in the arm's base frame; not inflated (the arm's geometry is real)."""
    from core.arm.collision import origin_in_base

    o = np.asarray(origin_in_base(scenario))
    out = box_obstacles(
        [(b.name, np.asarray(b.min) + o, np.asarray(b.max) + o) for b in scenario.obstacles]
    )
    meshes = getattr(scenario, "meshes", ())
    if meshes:
        from core.mesh import fcl_obstacles

        out += fcl_obstacles(meshes, np.asarray(origin_in_base(scenario)))
    return out


def follow(scenario, path: np.ndarray, arm: UrdfArm):
    """The arm stage on a gripper path (P, 3), workspace frame, metres -> ArmResult."""
    from core.arm import timing
    from core.arm.collision import origin_in_base
    from core.arm.energy import energy
    from core.arm.pipeline import PATH_STEP, ArmResult, resample, time_along

    t0 = time.perf_counter()
    origin = np.asarray(origin_in_base(scenario))
    res = ArmResult(False, "")
    res.details["arm"] = arm.name
    res.details["joint_names"] = list(arm.joint_names)

    def done(ok: bool, message: str):
        res.ok, res.message = ok, message
        res.seconds = time.perf_counter() - t0
        return res

    pts_ws = resample(np.asarray(path, dtype=np.float64), PATH_STEP)
    pts = pts_ws + origin
    radius = np.linalg.norm(pts, axis=1)
    if np.any(radius > arm.working_radius):
        k = int(np.argmax(radius > arm.working_radius))
        return done(False, f"the path leaves the arm's reach at {_cm(pts_ws[k])}")
    seg = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))]
    rots = kinematics.orientations(
        scenario.start.orientation_rpy, scenario.goal.orientation_rpy, seg / seg[-1]
    )
    u, q, bad = arm.solve_path(pts, rots)
    if bad is not None:
        return done(
            False,
            f"the arm cannot follow the path at {_cm(pts_ws[bad])}: no joint solution within "
            "the limits on a continuous branch",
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

    col = UrdfCollision(arm, obstacles_in_base(scenario))
    failed = None
    try:
        hit, clearance = check_path(col, arm, spline, grid)
        # The executed samples themselves, checked too (the timed trajectory is what runs).
        for qk in tm.q:
            h = col.check(qk)
            if h is not None:
                hit = (h.body, h.obstacle, None)
                break
    except DistanceFailure as e:  # fail closed: a distance fcl cannot give is a hit
        hit, clearance, failed = (e.hit.body, e.hit.obstacle, None), 0.0, e
    if hit is None and not (0.0 <= clearance):
        hit, failed = ("?", "?", None), "the least clearance is not a number"
    res.min_clearance = clearance if hit is None else 0.0
    res.collision_free = hit is None
    if failed is not None:
        return done(False, f"{failed}: counted as a hit, not a success")
    if hit is not None:
        return done(False, f"the arm's {hit[0]} hits obstacle {hit[1]}: not a success")
    payload = scenario.part.mass_kg if scenario.part is not None else 0.0
    tau = arm.torques(tm.q, tm.qd, tm.qdd, payload)
    res.energy = energy(tm.t, tau, tm.qd)
    res.details["peak_torque_nm"] = [round(float(v), 3) for v in np.max(np.abs(tau), axis=0)]
    if not res.energy <= arm.max_energy:  # NaN fails too: E_max is never bypassed
        return done(
            False, f"energy {res.energy:.1f} J exceeds E_max = {arm.max_energy:g} J (Eq. 5)"
        )
    return done(True, "path found; the arm follows it")


def check_path(col: UrdfCollision, arm: UrdfArm, spline, grid):
    """(None or (body, obstacle, s), least clearance) along q(s) over `grid`: each sample is
    checked, then every interval whose end clearances do not exceed how far any point of the
    arm can move across it (sum |dq_i| rho_i) is halved until they do (or MAX_REFINE).

    The exact (mesh) distance of a sample is asked for only where it can change the answer:
    each sample first gets the cheap `UrdfCollision.lower_bound`; an interval whose ends' bounds
    already exceed its motion needs no halving (nor did it with the exact distances, which are
    no smaller), so only the ends of the others are measured exactly; and the least clearance
    takes the samples in order of their bounds, stopping at the first bound at or above the
    least exact distance so far. Same hits, same intervals halved, same least clearance as with
    every sample measured exactly (tests/arm/test_urdf.py), at a few exact queries instead of
    one per sample.

    Where the exact query is cheap anyway (obstacles far from the arm's meshes, which fcl's
    broad phase then skips, or small meshes) the bounds cost more than they save: the first
    sample times both queries, and when the exact one is under BOUND_PAYS times the bound's,
    the path is checked as `check_path_exact` does. Only the time taken depends on that
    choice, never the answer."""
    qs = spline(grid)
    rho = arm.motion_bound()
    n = len(grid)
    if not col.has_obstacles or n == 0:
        return check_path_exact(col, arm, spline, grid)
    col.place(qs[0])
    t0 = time.perf_counter()
    try:
        col.distance()
    except DistanceFailure:
        pass  # only timed here: the loop below meets this sample's hit and names it
    t1 = time.perf_counter()
    col.lower_bound()
    t2 = time.perf_counter()
    if t1 - t0 < BOUND_PAYS * (t2 - t1):
        return check_path_exact(col, arm, spline, grid)
    bound = np.empty(n)
    for k in range(n):
        col.place(qs[k])
        h = col.hit()
        if h is not None:
            return (h.body, h.obstacle, grid[k]), 0.0
        bound[k] = col.lower_bound()
    dist = np.full(n, np.nan)

    def exact(k: int) -> float:
        if np.isnan(dist[k]):
            col.place(qs[k])
            dist[k] = col.distance()
        return float(dist[k])

    delta = np.abs(np.diff(qs, axis=0)) @ rho
    for k in np.nonzero(np.maximum(bound[:-1], bound[1:]) <= delta)[0]:
        exact(k)
        exact(k + 1)
    best = math.inf if np.all(np.isnan(dist)) else float(np.nanmin(dist))
    for k in np.argsort(bound, kind="stable"):
        if bound[k] >= best:
            break
        best = min(best, exact(int(k)))
    with np.errstate(invalid="ignore"):  # NaN (not measured): those intervals need no halving
        halve = np.maximum(dist[:-1], dist[1:]) <= delta
    todo = [(grid[k], grid[k + 1], dist[k], dist[k + 1], 0) for k in np.nonzero(halve)[0]]
    return _halve(col, spline, rho, todo, best)


def _halve(col: UrdfCollision, spline, rho, todo: list, best: float):
    """The intervals of `todo` ((a, b, clearance at a, at b, depth)) halved until each end's
    clearance exceeds the interval's motion bound (or MAX_REFINE): (hit or None, least
    clearance, starting from `best`)."""
    while todo:
        a, b, da, db, depth = todo.pop()
        m = 0.5 * (a + b)
        col.place(spline(m))
        h = col.hit()
        if h is not None:
            return (h.body, h.obstacle, m), 0.0
        dm = col.distance()
        best = min(best, dm)
        if depth >= MAX_REFINE:
            continue
        for lo, hi, d0, d1 in ((a, m, da, dm), (m, b, dm, db)):
            if max(d0, d1) <= np.abs(spline(hi) - spline(lo)) @ rho:
                todo.append((lo, hi, d0, d1, depth + 1))
    return None, best


def check_path_exact(col: UrdfCollision, arm: UrdfArm, spline, grid):
    """`check_path` with every sample measured exactly (no lower bounds): the reference the
    tests compare it with, and what `scripts/bench_arm.py --urdf` times it against."""
    qs = spline(grid)
    rho = arm.motion_bound()
    dist = np.empty(len(grid))
    for k in range(len(grid)):
        col.place(qs[k])
        h = col.hit()
        if h is not None:
            return (h.body, h.obstacle, grid[k]), 0.0
        dist[k] = col.distance()
    if not np.all(np.isfinite(dist)):
        return None, math.inf
    best = float(dist.min())
    delta = np.abs(np.diff(qs, axis=0)) @ rho
    todo = [
        (grid[k], grid[k + 1], dist[k], dist[k + 1], 0)
        for k in np.nonzero(np.maximum(dist[:-1], dist[1:]) <= delta)[0]
    ]
    return _halve(col, spline, rho, todo, best)


def check_ends(scenario, arm: UrdfArm) -> str | None:
    """Why the arm cannot take the start or the goal pose, or None (one line)."""
    from core.arm.collision import origin_in_base

    origin = np.asarray(origin_in_base(scenario))
    col = None
    for what, p in (("start", scenario.start), ("goal", scenario.goal)):
        pb = np.asarray(p.position) + origin
        where = f"no path: the arm cannot take the {what} {_cm(p.position)}"
        if np.linalg.norm(pb) > arm.working_radius:
            return f"{where}: out of reach"
        T = kinematics.pose_rpy(pb, p.orientation_rpy)
        q = arm.ik_nearest(T, np.asarray(arm.home))
        if q is None:
            return f"{where}: no joint solution within the limits"
        col = col or UrdfCollision(arm, obstacles_in_base(scenario))
        h = col.check(q)
        if h is not None:
            return f"{where}: its {h.body} hits {h.obstacle}"
    return None
