"""One planning run as the app keeps it, and the one call into core that makes it.

`plan_run` is the only place the app asks core for a plan: `core.pipeline.run`, in the planning
process (`esaco_tui.data.planning`). A `Run` holds the planner's result, the scenario it was
planned on (not today's edits) and the verified `core.interfaces.Motion` the board would run, or
None when there is none: `refusal(run)` then says in one line why nothing is sent.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class Run:
    result: object  # core.planners.PlanResult
    scenario: object  # core.scenario.Scenario, as planned
    motion: object | None  # core.interfaces.Motion: what the board runs; None: nothing to send
    why_no_motion: str = ""  # the pipeline's reason when `motion` is None
    verifying: bool = False  # planned and timed; the motion stage has not answered yet

    @property
    def label(self) -> str:
        return f"{self.result.algorithm} seed {self.result.seed}"


def plan_run(scenario, algorithm: str, seed: int, progress=None, cancel=None, planned=None) -> Run:
    """Plan one run through the whole pipeline: planner, arm stage, verified motion.

    With `planned`, it is called with the run as soon as the plan is timed (its row can be shown)
    and before the motion stage (the approach and return planned, every sample checked), which
    takes longer than the planner itself."""
    from core import pipeline

    if planned is None:
        pr = pipeline.run(scenario, algorithm, seed, progress=progress, cancel=cancel)
        return Run(pr.result, scenario, pr.motion, pr.why_no_motion)
    pr = pipeline.run(scenario, algorithm, seed, progress=progress, cancel=cancel, motion=False)
    if not pr.result.success or pr.trajectory is None:  # nothing for the motion stage
        return Run(pr.result, scenario, None, pr.why_no_motion)
    planned(Run(pr.result, scenario, None, "", verifying=True))
    motion, why, _ = pipeline.motion_for(scenario, pr.trajectory)
    return Run(pr.result, scenario, motion, why)


def refusal(run: Run) -> str | None:
    """Why this run is not sent to the board (one line), or None when it can be."""
    r = run.result
    if not r.success:
        return f"not sent: {run.label} did not succeed ({r.message})"
    if run.motion is not None:
        return None
    if run.verifying:
        return f"not sent yet: {run.label}'s motion is being verified"
    if getattr(r, "trajectory", None) is None:
        return (
            f"not sent: {run.label} has no arm trajectory (a point-only plan: the arm stage "
            "is off or did not finish)"
        )
    return f"not sent: {run.label}: {run.why_no_motion or 'its motion was not verified'}"


def samples_deg(motion) -> tuple[np.ndarray, np.ndarray]:
    """The motion's samples as the board takes them: times (s, from 0) and angles (degrees)."""
    traj = motion.trajectory
    return np.asarray(traj.t, float), np.degrees(np.asarray(traj.q, float))


def describe(run: Run) -> str:
    """One line about the motion of a sendable run (seconds, centimetres: the display's units)."""
    m = run.motion
    stretch = f", slowed x{m.stretch:.2f} for the board" if m.stretch > 1.0 + 1e-9 else ""
    return (
        f"{run.label} — verified motion: {len(m.trajectory)} samples, {m.duration:.1f} s "
        f"(approach {m.approach_duration:.1f} s, path {m.path_duration:.1f} s, return "
        f"{m.return_duration:.1f} s), least clearance {m.min_clearance * 100:.2f} cm{stretch}"
    )


def export(run: Run, path) -> str:
    """Write the run's joint trajectory to `path` (.mod ABB RAPID, .csv, .json ROS
    JointTrajectory: core.export, as `esaco export` does); returns the line to show. A run
    with nothing to export raises core.export.ExportError with a one-line message."""
    from core import export as ex

    label = f"{run.scenario.name}"
    traj = ex.from_run(run.result.to_json(), label)
    r = run.result
    comment = (
        f"scenario {run.scenario.name}, {r.algorithm} seed {r.seed}, path "
        f"{r.path_length * 100:.3f} cm"
    )
    out = ex.write(traj, path, module=ex.rapid_module_name(path), comment=comment)
    return f"exported {run.label} to {out} ({len(traj.t)} samples, {traj.q.shape[1]} joints)"
