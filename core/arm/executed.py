"""Verify what was executed: the joint angles a board actually produced, against the scene.

The angles come from the board's outputs turned back into joint angles with the same actuator
profile (core.arm.actuators) that timed the motion: on the simulated Uno the servo pulse widths
the firmware really produced (simavr pin edges, `hil.measure`), on a real board the angles it
reports in STATUS. They go through forward kinematics and the same certified whole-arm python-fcl
check as the plan (straight joint-space lines between the measured samples) and are compared
with the verified `Motion`:

- collision-free;
- least clearance within `clearance_tolerance` of the motion's (the bound below);
- duration (from the first sample that left the start pose to the first that reached the final
  pose) within one sample period (a 20 ms servo frame on the sim) of the motion's.

The clearance tolerance is derived, not tuned (`clearance_tolerance`): an executed angle differs
from the commanded one by at most half a timer tick of pulse width (the firmware rounds a width
to Timer1's 0.5 us ticks; the emulator measures it to the cycle) divided by the channel's gain;
every point of the arm then moves by at most sum_j r_j |dq_j|, r_j its distance from joint j's
axis (`reach`), and so can the clearance. A straight line between two executed samples can also
cut a corner of the verified polyline by at most a quarter of its largest second difference.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TICK_US = 0.5  # Timer1 at 2 MHz (firmware/servo.c)


@dataclass(frozen=True)
class Executed:
    collision_free: bool
    hit: str | None
    min_clearance: float  # m, of the executed motion
    planned_min_clearance: float  # m, of the verified Motion
    clearance_tolerance: float  # m
    parts: tuple[tuple[str, float, float], ...]  # (name, executed s, verified s) per part
    period_s: float  # the measured samples' period (the durations' resolution)
    samples: int
    moves_seen: int  # separate motions found in the samples (one per part when paused between)

    @property
    def clearance_ok(self) -> bool:
        return abs(self.min_clearance - self.planned_min_clearance) <= self.clearance_tolerance

    @property
    def duration_ok(self) -> bool:
        return bool(self.parts) and all(
            abs(done - planned) <= self.period_s + 1e-9 for _, done, planned in self.parts
        )

    @property
    def ok(self) -> bool:
        return self.collision_free and self.clearance_ok and self.duration_ok

    def duration_of(self, name: str) -> tuple[float, float]:
        """(executed, verified) seconds of one part ("approach", "path", "return", "motion")."""
        for n, done, planned in self.parts:
            if n == name:
                return done, planned
        raise KeyError(name)

    def lines(self) -> list[str]:
        c, p, tol = (v * 100 for v in (self.min_clearance, self.planned_min_clearance,
                                       self.clearance_tolerance))  # fmt: skip
        out = [
            f"executed: {self.samples} samples, "
            + ("collision-free" if self.collision_free else f"COLLIDES: {self.hit}"),
            f"least clearance {c:.3f} cm executed, {p:.3f} cm verified (tolerance {tol:.3f} cm)"
            + ("" if self.clearance_ok else ": OUTSIDE"),
        ]
        for name, done, planned in self.parts:
            off = abs(done - planned) > self.period_s + 1e-9
            out.append(
                f"{name} {done:.3f} s executed, {planned:.3f} s verified "
                f"(resolution {self.period_s * 1000:.0f} ms)" + (": OFF" if off else "")
            )
        if not self.parts:
            out.append(f"durations: {self.moves_seen} separate motions seen, expected one per part")
        return out


def reach(arm, q: np.ndarray) -> np.ndarray:
    """r_j (n,): no point of the arm is farther than r_j from joint j's axis at any of the
    configurations q (F, n) (`Arm.reach_at`)."""
    return arm.reach_at(np.asarray(q, float))


def clearance_tolerance(arm, profile, q: np.ndarray, motion_q: np.ndarray | None = None) -> float:
    """The bound of the module docstring (metres) at the executed configurations q: half a
    timer tick of width per joint, through the arm's reach; plus, when the verified samples are
    given, the corner a straight line between two executed samples may cut off the verified
    polyline (a quarter of the largest second difference)."""
    r = reach(arm, q)
    err = np.array([0.5 * TICK_US / c.us_per_rad for c in profile.joints[: arm.dof]])
    corner = 0.0
    if motion_q is not None and len(motion_q) >= 3:
        corner = float(np.max(np.abs(np.diff(motion_q, 2, axis=0)) @ r)) / 4
    return float(r @ err) + corner


def angles_from_pulses(profile, width_us: np.ndarray) -> np.ndarray:
    """(F, >= 6) measured pulse widths (us) -> (F, 6) board joint angles (rad), same
    calibration (an arm with fewer joints reads its own first: `check_executed`)."""
    return profile.angles_of(np.asarray(width_us, float)[:, :6])


def moves(q: np.ndarray, tol: np.ndarray, min_rest: int = 5) -> list[tuple[int, int]]:
    """The separate motions in samples q (F, 6): (last sample at rest before it, first sample at
    rest after it). A sample "moves" when some joint changed by more than `tol` (rad) since the
    one before; rests shorter than `min_rest` samples do not split a motion, and a "motion" that
    never goes farther than 2 tol from where it began (a pulse flickering by a tick at rest) is
    none. One that goes out and comes back (a test motion from a pose back to it) is one."""
    step = np.any(np.abs(np.diff(q, axis=0)) > tol, axis=1)  # step k: sample k -> k + 1
    runs: list[list[int]] = []
    for k in np.nonzero(step)[0]:
        if runs and k - runs[-1][1] <= min_rest:
            runs[-1][1] = int(k)
        else:
            runs.append([int(k), int(k)])
    spans = [(a, b + 1) for a, b in runs]
    return [(a, b) for a, b in spans if np.any(np.abs(q[a : b + 1] - q[a]) > 2 * tol)]


LAG_RANGE_S = 0.06  # the executed start of a part is searched this far either side of the guess
LAG_STEP_S = 0.0005


def _lag(t_x, q_x, t_c, q_c, t0: float, window: tuple[float, float]) -> float:
    """The delay of executed samples (t_x, q_x) behind the commanded part (t_c from 0, q_c)
    started at t0, fitted over the executed samples inside `window` (least squares)."""
    sel = (t_x >= window[0]) & (t_x <= window[1])
    tx, qx = t_x[sel], q_x[sel]
    best, best_lag = np.inf, 0.0
    for lag in np.arange(-LAG_RANGE_S, LAG_RANGE_S + 1e-12, LAG_STEP_S):
        ref = np.column_stack(
            [np.interp(tx - t0 - lag, t_c, q_c[:, j]) for j in range(q_c.shape[1])]
        )
        err = float(np.sum((qx - ref) ** 2))
        if err < best - 1e-15:
            best, best_lag = err, float(lag)
    return best_lag


def part_duration(t_x, q_x, t_c, q_c, span: tuple[int, int]) -> float:
    """Executed duration of one part: its planned duration plus how much later the executed
    samples follow the commanded ones over its second half than over its first half (each
    delay fitted to the sub-frame, so the measure does not hinge on when a pulse first moved)."""
    a, b = span
    T = float(t_c[-1] - t_c[0])
    t0 = float(t_x[a])
    early = _lag(t_x, q_x, t_c - t_c[0], q_c, t0, (t0, t0 + T / 2))
    late = _lag(t_x, q_x, t_c - t_c[0], q_c, t0, (t0 + T / 2, float(t_x[b]) + 2 * LAG_RANGE_S))
    return T + late - early


def check_executed(
    scenario,
    motion,
    t_s: np.ndarray,
    q: np.ndarray,
    period_s: float,
    paused: bool = True,
    starts: list[float] | None = None,
) -> Executed:
    """Check executed joint samples q (F, board joints) rad at times t_s (F,) against `motion` (a
    verified `core.interfaces.Motion` of `scenario`), streamed part by part with a rest between
    (`paused`) or in one go. The samples start at rest at the motion's first pose. `starts` (same
    clock as t_s) are the times each part was handed to the board, if known: they split the
    samples into parts; otherwise the rests between the parts do. An entry point beside
    core.pipeline.run: it builds the scenario's scene once (core.arm.scene)."""
    from core.arm import actuators
    from core.arm.pipeline import check_path
    from core.arm.scene import scene_of

    scene = scene_of(scenario)
    arm = scene.arm
    profile = actuators.profile_of(arm)
    t_s = np.asarray(t_s, float)
    q = np.asarray(q, float)
    n = arm.dof
    if q.ndim != 2 or q.shape[1] < n or len(q) != len(t_s) or len(q) < 2:
        raise ValueError(f"executed samples must be t (F,) and q (F, {n}), got {q.shape}")
    q = q[:, :n]  # the arm's channels (the board's others are held)
    # a joint has moved when its pulse changed by more than the timer's tick
    tol = np.array([TICK_US / c.us_per_rad for c in profile.joints[:n]])
    parts = motion.parts() if paused else (("motion", slice(0, len(motion.trajectory))),)
    if starts is not None and paused and len(starts) == len(parts):
        seen = []
        bounds = [*starts, np.inf]
        for lo, hi in zip(bounds[:-1], bounds[1:]):
            idx = np.nonzero((t_s >= lo) & (t_s < hi))[0]
            found = moves(q[idx], tol) if len(idx) >= 2 else []
            if found:  # the part's motion: from its first move to its last, in this window
                seen.append((int(idx[found[0][0]]), int(idx[found[-1][1]])))
    else:
        seen = moves(q, tol)
    timed: tuple[tuple[str, float, float], ...] = ()
    if len(seen) == len(parts):
        tt, tq = motion.trajectory.t, motion.trajectory.q
        timed = tuple(
            (name, part_duration(t_s, q, tt[sl], tq[sl], span), float(tt[sl][-1] - tt[sl][0]))
            for (name, sl), span in zip(parts, seen)
        )

    def line(s):
        s = np.asarray(s, float)
        out = np.column_stack([np.interp(np.atleast_1d(s), t_s, q[:, j]) for j in range(n)])
        return out if s.ndim else out[0]

    hit, clearance = check_path(scene.collider(), arm, line, t_s)
    what = None
    if hit is not None:
        h, at = hit
        what = f"the arm's {h.body} hits obstacle {h.obstacle} at t = {at:.3f} s"
    return Executed(
        collision_free=hit is None,
        hit=what,
        min_clearance=float(clearance) if hit is None else 0.0,
        planned_min_clearance=float(motion.min_clearance),
        clearance_tolerance=clearance_tolerance(arm, profile, q, motion.trajectory.q),
        parts=timed,
        period_s=float(period_s),
        samples=len(t_s),
        moves_seen=len(seen),
    )
