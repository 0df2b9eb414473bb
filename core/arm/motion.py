"""The last stage: from a planned `ArmTrajectory` to the verified `Motion` the board runs.

1. Approach and return: joint-space moves from the current pose (the arm's home by default) to
   the trajectory's first sample, and from its last sample back, planned when the straight move
   is not free (`joint_path`: RRT-Connect in joint space against the same whole-arm check, then
   shortcuts), each straight piece timed at the same (board-limited) speed and acceleration
   limits as the path, at rest at its ends.
2. The board's samples: each part resampled on the servo frame (20 ms), every angle rounded to the
   board's deci-degree and every time to its millisecond: exactly what is sent.
3. The board's own checks, in its integer arithmetic (joint range, speed per segment). If they
   fail, the whole motion is slowed uniformly and the factor is reported (`Motion.stretch`);
   with the pipeline timing at the tighter limits this should stay 1.
4. The whole arm (python-fcl, the same check as the path: `core.arm.pipeline.check_motion`)
   against the scene at every sample and, certified by the motion bound, between them along the
   straight joint-space lines the board moves on.
Only then is the `Motion` built (`core.interfaces`: nothing else can build one).
"""

from __future__ import annotations

import math

import numpy as np

from core.arm import actuators, kinematics
from core.interfaces import _VERIFIED, ArmTrajectory, Motion

FRAME_S = actuators.SERVO_FRAME_S
_MS = 0.001
MAX_STRETCH = 4.0  # beyond this a motion is refused, not slowed (something is wrong upstream)


class MotionRefused(Exception):
    """Why no Motion can be built; the message is one line."""


def line_move(arm, q0: np.ndarray, q1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Time-optimal straight joint-space move at rest at both ends under per-joint speed and
    acceleration limits: t (K,), q (K, 6) every 5 ms. Written by hand because on a straight line
    the optimum is the closed-form trapezoid (or triangle) in the path parameter, which is what
    toppra would return too, without its grid."""
    dq = np.asarray(q1, float) - np.asarray(q0, float)
    span = np.abs(dq)
    if float(span.max(initial=0.0)) < 1e-9:
        return np.array([0.0]), np.asarray(q0, float)[None, :]
    moving = span > 1e-12
    v = float(np.min(arm.max_speed[moving] / span[moving]))  # of the parameter u in [0, 1]
    a = float(np.min(arm.max_accel[moving] / span[moving]))
    if v * v / a >= 1.0:  # triangle: never reaches v
        tp = math.sqrt(1.0 / a)
        T, tc, v = 2 * tp, 0.0, a * tp
    else:
        tp = v / a
        tc = 1.0 / v - tp
        T = 2 * tp + tc
    from core.arm.timing import TimingError, check_duration

    try:
        n = check_duration(T, "a joint-space move")
    except TimingError as e:
        raise MotionRefused(str(e)) from None
    t = np.linspace(0.0, T, max(n, 2) + 1)
    u = np.where(
        t < tp,
        0.5 * a * t**2,
        np.where(
            t < tp + tc,
            0.5 * a * tp**2 + v * (t - tp),
            1.0 - 0.5 * a * np.maximum(T - t, 0.0) ** 2,
        ),
    )
    u[-1] = 1.0
    return t, np.asarray(q0, float) + u[:, None] * dq


# -- approach and return: a joint-space path against the whole-arm check ----------------------

APPROACH_SEED = 0  # the approach does not depend on the plan's seed: same start, same approach
APPROACH_ITERATIONS = 3000
STEP = math.radians(6.0)  # RRT extension step (largest joint change)


class _Free:
    """Certified straight joint-space moves: samples close enough that every point of the arm
    moves less than the clearance measured at the samples (the motion bound rho of
    core.arm.pipeline), so the whole straight move is free, not only its samples.

    One instance serves one `joint_path` call: the clearance of each configuration is measured
    once (the tree's nodes are the ends of many candidate moves) and kept by its bytes."""

    def __init__(self, col, arm):
        self.col, self.arm = col, arm
        self.rho = arm.motion_bound()
        self.margin = 0.002  # m kept clear at every sample
        self._seen: dict[bytes, float] = {}

    def clearances(self, qs: np.ndarray) -> np.ndarray:
        """The clearance of each row of qs (K, n); the new ones placed and queried together
        (the collider's `sweep`)."""
        keys = [q.tobytes() for q in qs]
        new = [i for i, k in enumerate(keys) if k not in self._seen]
        if new:
            d, _, _ = self.col.sweep(qs[new], stop=False)
            self._seen.update(zip((keys[i] for i in new), d.tolist()))
        return np.array([self._seen[k] for k in keys])

    def clearance(self, q) -> float:
        return float(self.clearances(np.asarray(q, float)[None, :])[0])

    def edge(self, a, b) -> bool:
        """Whether the straight move a -> b is certified free. Intervals are halved until each is
        certified, all those at one depth together: the move is free exactly when halving them
        one after another finds it free (each interval's fate depends on its ends alone)."""
        a, b = np.asarray(a, float), np.asarray(b, float)
        da, db = self.clearances(np.stack([a, b]))
        if min(da, db) <= self.margin:
            return False
        qa, qb, da, db = a[None, :], b[None, :], np.array([da]), np.array([db])
        while True:
            # per row, as 1-D dot products (`core.arm.pipeline._moves`)
            moves = np.array([row @ self.rho for row in np.abs(qb - qa)])
            open_ = ~(moves < da + db - 2 * self.margin)  # not certified: halve
            if not open_.any():
                return True
            qa, qb, da, db = qa[open_], qb[open_], da[open_], db[open_]
            qm = 0.5 * (qa + qb)
            dm = self.clearances(qm)
            if np.any(dm <= self.margin) or np.any(np.abs(qb - qa).max(axis=1) < 1e-6):
                return False
            qa, qb = np.concatenate([qa, qm]), np.concatenate([qm, qb])
            da, db = np.concatenate([da, dm]), np.concatenate([dm, db])


def joint_path(arm, col, q0, q1, seed: int = APPROACH_SEED) -> list[np.ndarray] | None:
    """Waypoints of a collision-free joint-space path from q0 to q1 (within the joint ranges), or
    None. The straight move first; else RRT-Connect (Kuffner and LaValle 2000) with a seeded
    generator, then shortcuts. Written here rather than with OMPL because OMPL's generator can be
    seeded only once per process (core.experiments.ompl_peers) and the approach must be the same
    every time for the same plan."""
    free = _Free(col, arm)
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
    if free.edge(q0, q1):
        return [q0, q1]
    rng = np.random.default_rng(seed)
    lo, hi = np.array(arm.lower, float), np.array(arm.upper, float)
    # A joint with more than a turn of range (the paper arm's q6 turns the gripper about its own
    # axis): sample it within a turn of both ends only.
    for j in np.nonzero(hi - lo > 2 * math.pi)[0]:
        lo[j] = max(lo[j], min(q0[j], q1[j]) - math.pi)
        hi[j] = min(hi[j], max(q0[j], q1[j]) + math.pi)
    trees = [([q0], [-1]), ([q1], [-1])]
    from_start = trees[0]

    def extend(tree, target):
        nodes, parent = tree
        i = int(np.argmin(np.abs(np.asarray(nodes) - target).max(axis=1)))
        near = nodes[i]
        step = target - near
        span = np.abs(step).max()
        new = target if span <= STEP else near + step * (STEP / span)
        if not free.edge(near, new):
            return None
        nodes.append(new)
        parent.append(i)
        return len(nodes) - 1

    def branch(tree, i):
        nodes, parent = tree
        out = []
        while i >= 0:
            out.append(nodes[i])
            i = parent[i]
        return out

    for _ in range(APPROACH_ITERATIONS):
        target = rng.uniform(lo, hi)
        a, b = trees
        i = extend(a, target)
        if i is not None:
            new = a[0][i]
            j = extend(b, new)  # connect: greedy steps of the other tree toward the new node
            while j is not None and np.abs(b[0][j] - new).max() > 1e-9:
                j = extend(b, new)
            if j is not None:
                pa, pb = branch(a, i), branch(b, j)
                path = pa[::-1] + pb[1:]
                if a is not from_start:
                    path = path[::-1]
                return _shortcut(free, path, rng)
        trees.reverse()
    return None


LEG_VERSION = 1  # bump when joint_path's search or _Free's check changes what a leg is
_LEGS = None  # core.cache.Memo of legs, made on first use


def leg(scene, q0, q1) -> list[np.ndarray] | None:
    """`joint_path(scene.arm, scene.collider(), q0, q1)`, kept in this process.

    The key covers every input of the search: the arm (every number of it), the scene's
    obstacles, both ends bit for bit, the seed, the iterations and the step (and LEG_VERSION for
    the code). A run's approach starts at the same pose and ends at the start's IK, the same bit
    for bit from run to run (`esaco plan --runs`, a served plan, the app). A cached and an
    uncached leg are the same waypoints (tests/arm/test_legs.py)."""
    (way,) = _kept_leg(scene, q0, q1)[1]
    return None if way is None else [w.copy() for w in way]


def _kept_leg(scene, q0, q1):
    """`leg`'s memo entry (key, value), found first if it is not kept yet."""
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
    k = _leg_key(scene, q0, q1)
    if k not in _legs():
        way = joint_path(scene.arm, scene.collider(), q0, q1)
        _legs().put(k, (None if way is None else tuple(w.copy() for w in way),))
    return k, _legs().get(k)


def _legs():
    global _LEGS
    from core import cache

    if _LEGS is None:
        _LEGS = cache.Memo(8)
    return _LEGS


def _leg_key(scene, q0, q1) -> str:
    from core import cache

    return cache.key(
        "leg", LEG_VERSION, scene.arm, scene.cache_inputs(), q0, q1, APPROACH_SEED,
        APPROACH_ITERATIONS, STEP,
    )  # fmt: skip


def prepare_approach(scene, home=None):
    """Find, ahead of the plan, the approach a run in `scene` will start with: from `home`
    (default the arm's) to the start's IK, as the arm stage solves it (`leg`). For a process that
    waits for a plan anyway. Nothing is kept when the start has no IK. Returns the kept entry,
    (key, value), for `keep_leg` in another process, or None."""
    arm = scene.arm
    home_q = np.asarray(arm.home if home is None else home, float)
    pb = scene.to_base(scene.start.position)
    q = arm.ik_nearest(kinematics.pose_rpy(pb, scene.start.orientation_rpy), home_q)
    if q is None:
        return None
    return _kept_leg(scene, home_q, q)


def keep_leg(entry) -> None:
    """Keep a leg another process found (`prepare_approach`'s entry): its key covers every input
    of the search, so a run here whose leg has that key would find those waypoints itself."""
    k, value = entry
    _legs().put(k, value)


def _shortcut(free, path, rng, tries: int = 60):
    path = list(path)
    for _ in range(tries):
        if len(path) <= 2:
            break
        i, j = sorted(rng.choice(len(path), 2, replace=False))
        if j - i > 1 and free.edge(path[i], path[j]):
            path = path[: i + 1] + path[j:]
    return path


def timed_joint_path(arm, waypoints) -> tuple[np.ndarray, np.ndarray]:
    """Each straight piece timed by `line_move` (at rest at every waypoint)."""
    ts, qs, t0 = [np.zeros(1)], [np.asarray(waypoints[0], float)[None, :]], 0.0
    for a, b in zip(waypoints[:-1], waypoints[1:]):
        t, q = line_move(arm, a, b)
        if len(t) < 2:
            continue
        ts.append(t[1:] + t0)
        qs.append(q[1:])
        t0 += float(t[-1])
    return np.concatenate(ts), np.vstack(qs)


def board_samples(t: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A part on the board's grid: one sample per servo frame from its start, its last sample
    kept (a final step shorter than 1 ms is merged into the one before); angles linear in between
    (what the board does), then rounded to deci-degrees; times to milliseconds."""
    t = np.asarray(t, float) - float(t[0])
    T = float(t[-1])
    grid = np.arange(0.0, T, FRAME_S)
    if T - grid[-1] < _MS and len(grid) > 1:
        grid[-1] = T
    else:
        grid = np.append(grid, T)
    qs = np.column_stack([np.interp(grid, t, q[:, j]) for j in range(q.shape[1])])
    return np.round(grid / _MS) * _MS, np.radians(np.round(np.degrees(qs) * 10) / 10)


def speed_excess(profile, t: np.ndarray, q: np.ndarray) -> float:
    """The board's speed check (firmware/motion.c motion_check_speed) on the samples, in its
    integers: the largest |delta ddeg| * 1000 / (max_speed_ddeg_s * dur_ms) (<= 1 passes)."""
    ddeg = np.round(np.degrees(q) * 10).astype(np.int64)
    ms = np.round(t / _MS).astype(np.int64)
    chans = profile.joints[: q.shape[1]]
    vmax = np.array([round(math.degrees(c.max_speed) * 10) for c in chans], np.int64)
    need = np.abs(np.diff(ddeg, axis=0)) * 1000
    return float(np.max(need / (vmax[None, :] * np.diff(ms)[:, None]), initial=0.0))


def range_violation(profile, q: np.ndarray) -> str | None:
    ddeg = np.round(np.degrees(q) * 10).astype(np.int64)
    for j, c in enumerate(profile.joints[: q.shape[1]]):
        lo, hi = round(math.degrees(c.lo) * 10), round(math.degrees(c.hi) * 10)
        bad = np.nonzero((ddeg[:, j] < lo) | (ddeg[:, j] > hi))[0]
        if len(bad):
            return (
                f"{c.joint} = {ddeg[bad[0], j] / 10:g} deg at sample {int(bad[0])} is outside the "
                f"board's [{lo / 10:g}, {hi / 10:g}] ({profile.source})"
            )
    return None


def verify(scene, profile, trajectory: ArmTrajectory, home=None) -> Motion:
    """The board's motion for a planned trajectory in `scene`, verified; raises `MotionRefused`.

    `scene.arm` is the arm the trajectory was timed with (board-limited), `profile` its
    actuators, `home` the current pose (rad, the arm's joints, or the board's channels of which
    the arm's come first; default the arm's home): the approach starts there and the return
    ends there. The arm's joints drive the board's first channels; the others stay at rest
    (`Motion.hold`)."""
    from core.arm.pipeline import check_motion

    arm = scene.arm
    if profile is None:
        raise MotionRefused("the arm has no actuator profile (`actuators` in its arm file)")
    home_q = np.asarray(arm.home if home is None else home, float)
    if home_q.ndim == 1 and len(home_q) == len(profile.joints) and arm.dof < len(home_q):
        home_q = home_q[: arm.dof]  # a board's pose: the arm's channels
    if home_q.shape != (arm.dof,):
        raise MotionRefused(f"the current pose must be {arm.dof} angles, got shape {home_q.shape}")
    if not arm.within_limits(home_q):
        raise MotionRefused("the current pose is outside the joint ranges")
    moves = []
    for what, a, b in (
        ("the approach from the current pose", home_q, trajectory.q[0]),
        ("the return to the current pose", trajectory.q[-1], home_q),
    ):
        way = leg(scene, a, b)
        if way is None:
            raise MotionRefused(f"{what}: no collision-free joint-space move found")
        moves.append(timed_joint_path(arm, way))
    approach, back = moves
    pieces_t: list[np.ndarray] = []
    pieces_q: list[np.ndarray] = []

    def add(t, q) -> None:
        bt, bq = board_samples(t, q)
        if pieces_t:  # the part starts where the last one ended: no duplicate sample
            bt, bq = bt[1:] + pieces_t[-1][-1], bq[1:]
        pieces_t.append(bt)
        pieces_q.append(bq)

    start = 0
    if len(approach[0]) >= 2:
        add(*approach)
        start = len(pieces_t[0]) - 1
    add(trajectory.t, trajectory.q)
    path = slice(start, start + len(board_samples(trajectory.t, trajectory.q)[0]))
    if len(back[0]) >= 2:
        add(*back)
    t = np.round(np.concatenate(pieces_t) / _MS) * _MS
    q = np.vstack(pieces_q)
    bad = range_violation(profile, q)
    if bad is not None:
        raise MotionRefused(f"the motion leaves the board's range: {bad}")
    planned_end = float(t[-1])
    excess = speed_excess(profile, t, q)
    while excess > 1.0:  # slow the whole motion uniformly, and say so (Motion.stretch)
        if t[-1] / planned_end * excess > MAX_STRETCH:
            raise MotionRefused(
                f"the motion needs {excess:.2f}x the board's speed limits: not timed for this board"
            )
        t = np.round(t * excess * 1.001 / _MS) * _MS
        excess = speed_excess(profile, t, q)
    stretch = float(t[-1] / planned_end)
    traj = ArmTrajectory(t, q, tuple(arm.joint_names))
    hit, clearance, path_clearance = check_motion(scene, traj, path)
    if hit is not None:
        raise MotionRefused(hit)
    return Motion(
        traj,
        path,
        clearance,
        path_clearance,
        stretch,
        profile.source,
        tuple(float(v) for v in home_q),
        hold=actuators.hold(arm, profile),
        _token=_VERIFIED,
    )
