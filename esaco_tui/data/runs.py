"""One planning run as the app keeps it, and the one call into core that makes it.

`plan_run` is the only place the app asks core for a plan: `core.pipeline.run`, in the planning
process (`esaco_tui.data.planning`). A `Run` holds the planner's result, the scenario it was
planned on (not today's edits) and the verified `core.interfaces.Motion` the board would run, or
None when there is none: `refusal(run)` then says in one line why nothing is sent.

Every run also carries the `Cell` it was verified in: a digest of everything the motion's
verification depends on (the workspace with its clearance and placement in the arm's base,
the obstacles, the resolved arm, the carried part: the cache keys' inputs, `core.cache`). A run
whose cell is not the one shown now is stale; `send_refusal` refuses it, naming both cells.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Cell:
    """The cell a motion is verified in: the scenario's name and the digest of its content."""

    name: str
    digest: str  # core.cache.key("cell", ...): equal digests, equal verification inputs

    @property
    def label(self) -> str:
        return f"{self.name} [{self.digest.removeprefix('cell-')[:8]}]"


def cell_of(scenario) -> Cell:
    """The `Cell` of `scenario`: the grid's and arm mask's cache inputs (`core.cache.scene_inputs`
    with the resolved arm, so an arm file's every number counts) and the carried part, which the
    motion's tool check uses. Its name, units, file, planner settings and ends do not count."""
    from core import cache
    from core.arm import pipeline as arm_pipeline

    try:
        arm = arm_pipeline.arm_of(scenario)
    except Exception:  # noqa: BLE001 - an arm that does not load: keyed by what the file says
        arm = None
    inputs = cache.scene_inputs(scenario, arm) if arm is not None else cache.scene_inputs(scenario)
    inputs["arm_config"] = scenario.arm
    inputs["part"] = scenario.part
    return Cell(scenario.name, cache.key("cell", 1, inputs))


@dataclass(frozen=True, eq=False)
class Run:
    result: object  # core.planners.PlanResult
    scenario: object  # core.scenario.Scenario, as planned
    motion: object | None  # core.interfaces.Motion: what the board runs; None: nothing to send
    why_no_motion: str = ""  # the pipeline's reason when `motion` is None
    verifying: bool = False  # planned and timed; the motion stage has not answered yet
    cell: Cell | None = None  # the cell it was planned and verified in (`cell_of(scenario)`)

    @property
    def label(self) -> str:
        return f"{self.result.algorithm} seed {self.result.seed}"


def plan_run(scenario, algorithm: str, seed: int, progress=None, cancel=None, planned=None) -> Run:
    """Plan one run through the whole pipeline: planner, arm stage, verified motion.

    With `planned`, it is called with the run as soon as the plan is timed (its row can be shown)
    and before the motion stage (the approach and return planned, every sample checked), which
    takes longer than the planner itself."""
    from core import pipeline

    cell = cell_of(scenario)
    if planned is None:
        pr = pipeline.run(scenario, algorithm, seed, progress=progress, cancel=cancel)
        return Run(pr.result, scenario, pr.motion, pr.why_no_motion, cell=cell)
    pr = pipeline.run(scenario, algorithm, seed, progress=progress, cancel=cancel, motion=False)
    if not pr.result.success or pr.trajectory is None:  # nothing for the motion stage
        return Run(pr.result, scenario, None, pr.why_no_motion, cell=cell)
    planned(Run(pr.result, scenario, None, "", verifying=True, cell=cell))
    motion, why, _ = pipeline.motion_for(scenario, pr.trajectory)
    return Run(pr.result, scenario, motion, why, cell=cell)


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


def is_stale(run: Run, current: Cell | None) -> bool:
    """The run was verified in another cell than `current` (the one the app shows now)."""
    return run.cell is None or run.cell != current


def send_refusal(run: Run, current: Cell | None, board: Cell | None) -> str | None:
    """Why this run is not sent into the board's cell (one line), or None when it can be: it has
    a verified motion (`refusal`), the scenario shown is valid, the run was verified in that cell
    as it is now, and the board was connected or armed in that same cell."""
    why = refusal(run)
    if why is not None:
        return why
    if current is None:
        return "not sent: the scenario shown has problems (fix them first)"
    if is_stale(run, current):
        was = run.cell.label if run.cell is not None else "an unknown cell"
        return (
            f"not sent: {run.label} was verified in cell {was}, the cell is now {current.label} "
            "(re-plan, or v re-verifies it in this cell)"
        )
    if board is None:
        return "not sent: the board is not bound to a cell (connect or Arm first)"
    if board != current:
        return (
            f"not sent: the board was armed in cell {board.label}, the app shows "
            f"{current.label} (Arm binds the board to the cell shown)"
        )
    return None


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
