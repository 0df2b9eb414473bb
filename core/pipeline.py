"""The one function that runs the stages, from a scenario to the motion the board runs.

    scenario -> Problem (grid, injected ValidityChecker) -> Planner.solve -> PlanResult
             -> arm stage (IK, whole-arm check, timing at the board-limited speeds, energy, grasp)
             -> ArmTrajectory (t s, q rad) -> Motion (approach, path, return; board samples;
                verified)

Every face calls `run`: `esaco plan`, `esaco bench` (core.experiments.runner), `esaco hil stream
--plan`, the terminal app; `core.planners.plan` is `run(...).result`. SI units inside; the
faces convert to cm and degrees for display. docs/architecture.md draws the flow.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from core.interfaces import ArmTrajectory, Motion, Planner, Progress
from core.scenario import Scenario


@dataclass(frozen=True, eq=False)
class PipelineResult:
    """What one run gives. `motion` is the only thing a board may be sent; when it is None,
    `why_no_motion` says why in one line (a failed plan, no arm stage, a refused motion)."""

    result: object  # core.planners.PlanResult
    trajectory: ArmTrajectory | None
    motion: Motion | None
    why_no_motion: str
    motion_s: float = 0.0  # time spent building and verifying the motion

    @property
    def success(self) -> bool:
        return bool(self.result.success)

    def to_json(self) -> dict:
        """docs/cli.md's keys, plus the motion's (motion_duration_s, ...) when there is one
        and `motion` (null, or the reason) when there is none."""
        d = self.result.to_json()
        if self.motion is not None:
            d.update(self.motion.to_json())
            d["motion"] = "verified"
        else:
            d["motion"] = None
            d["why_no_motion"] = self.why_no_motion
        return d


def sendable(pr: PipelineResult) -> tuple[Motion | None, str]:
    """(the Motion to send, "") or (None, one line saying why nothing may be sent)."""
    if pr.motion is not None:
        return pr.motion, ""
    return None, pr.why_no_motion or "no verified motion"


def no_motion_reason(result, arm_stage: bool) -> str:
    if not arm_stage:
        return "the plan is for the gripper point only (no arm stage): nothing to send"
    if not result.success:
        return f"the plan did not succeed ({result.message}): nothing to send"
    if getattr(result, "trajectory", None) is None:
        return "the plan has no arm trajectory: nothing to send"
    return ""


def run(
    scenario: Scenario,
    algorithm: str | None = None,
    seed: int | None = None,
    *,
    arm: bool = True,
    arm_stage: bool = True,
    progress: Progress | None = None,
    cancel: Callable[[], bool] | None = None,
    planner: Planner | None = None,
    motion: bool = True,
    current=None,
) -> PipelineResult:
    """Plan one run and, with `motion` and an arm that has a board, build its verified Motion.

    `algorithm` and `seed` default to the scenario's planner table; `planner` overrides the
    registry (e.g. an OMPL planner with its own time budget). `arm=False` (or `[arm] preset =
    "none"`) plans for the gripper point only: no trajectory, no motion; `arm_stage=False` keeps
    the arm's allowed cells in the grid but stops after the planner (no IK, timing, motion: the
    sensitivity sweep compares the colony's lengths only). `current` is the arm's
    pose now (six angles, rad; default its home): the approach starts there, the return ends there.

    It is `arm_half(plan_half(...))`.
    """
    planned = plan_half(
        scenario,
        algorithm,
        seed,
        arm=arm,
        arm_stage=arm_stage,
        progress=progress,
        cancel=cancel,
        planner=planner,
    )
    return arm_half(planned, motion=motion, current=current)


@dataclass(frozen=True, eq=False)
class Planned:
    """The planning half of a run: the planner's result and, unless the run ended there
    (`ended`: blocked ends, no path, no arm stage), what the arm half needs."""

    scenario: Scenario
    result: object  # core.planners.PlanResult
    ended: PipelineResult | None = None
    problem: object = None  # core.planners.Problem
    scene: object = None  # core.arm.scene.Scene: the arm and the obstacles in its base frame

    @property
    def arm_model(self):
        return None if self.scene is None else self.scene.arm


def plan_half(
    scenario: Scenario,
    algorithm: str | None = None,
    seed: int | None = None,
    *,
    arm: bool = True,
    arm_stage: bool = True,
    progress: Progress | None = None,
    cancel: Callable[[], bool] | None = None,
    planner: Planner | None = None,
) -> Planned:
    """The run up to the planner's result (`run`'s arguments): the arm's ends checked, the
    problem built, the planner run."""
    from core import planners
    from core.grid import NoPathError

    algorithm = algorithm or (planner.name if planner is not None else scenario.planner.algorithm)
    seed = scenario.planner.seed if seed is None else seed
    planner = planner or planners.get_planner(algorithm)
    from core.arm import pipeline as arm_pipeline
    from core.arm.scene import scene_of

    # The scene, once: the arm (its file, limited by its board) and the obstacles in its base
    # frame; every stage below takes it (the mask, the tool boxes, the arm stage, the motion).
    scene = scene_of(scenario, with_arm=arm)
    arm_model = scene.arm
    if arm_model is not None and arm_stage:
        blocked = arm_pipeline.ends_blocked(scene)
        if blocked is not None:
            r = planners.failure(algorithm, seed, blocked, 0.0)
            r = arm_pipeline.null_arm_keys(scene, r)
            return Planned(scenario, r, PipelineResult(r, None, None, no_motion_reason(r, True)))
    try:
        problem = planners.make_problem(scenario, arm=arm, scene=scene)
    except NoPathError as e:
        r = planners.failure(algorithm, seed, f"no path: {e}", 0.0)
        if arm_model is not None and arm_stage:
            r = arm_pipeline.null_arm_keys(scene, r)
        ended = PipelineResult(r, None, None, no_motion_reason(r, arm_model is not None))
        return Planned(scenario, r, ended)
    # Start and goal nearer than a grid step: one answer whatever the planner (core.planners).
    result = planners.direct(problem, algorithm, seed)
    if result is None:
        result = planner.solve(problem, seed, scenario.planner, progress=progress, cancel=cancel)
    if arm_model is None or not arm_stage:
        ended = PipelineResult(result, None, None, no_motion_reason(result, False))
        return Planned(scenario, result, ended)
    return Planned(scenario, result, None, problem, scene)


def arm_half(planned: Planned, *, motion: bool = True, current=None) -> PipelineResult:
    """The run from the planner's result on: the arm stage (core.arm.pipeline: its time is
    `arm_s`, apart from `runtime_s`), then the verified motion (`finish`)."""
    if planned.ended is not None:
        return planned.ended
    from core.arm import pipeline as arm_pipeline

    result = arm_pipeline.follow_result(planned.problem, planned.result, planned.scene)
    return finish(planned.scene, result, motion=motion, current=current)


def finish(scene, result, *, motion: bool = True, current=None):
    """The motion stage for a result the arm stage has timed in `scene` (its arm)."""
    traj = result.trajectory
    why = no_motion_reason(result, scene is not None and scene.arm is not None)
    if why or not motion:
        return PipelineResult(result, traj, None, why or "the motion stage was not asked for")
    m, why, spent = _motion(scene, traj, current)
    return PipelineResult(result, traj, m, why, spent)


def motion_for(scenario, trajectory: ArmTrajectory, *, current=None, scene=None):
    """(Motion or None, why not, seconds): the verified board motion of a planned trajectory
    (e.g. one read back from `esaco plan --json`), for the scenario's arm (its scene built here
    unless the caller has it)."""
    from core.arm.scene import scene_of

    scene = scene or scene_of(scenario)
    if scene.arm is None:
        return None, no_motion_reason(None, False), 0.0
    return _motion(scene, trajectory, current)


def _motion(scene, trajectory: ArmTrajectory, current):
    from core.arm import actuators
    from core.arm import motion as board_motion

    t0 = time.perf_counter()
    profile = actuators.profile_of(scene.arm)
    if current is not None:
        current = np.asarray(current, dtype=float)
    try:
        m = board_motion.verify(scene, profile, trajectory, home=current)
    except board_motion.MotionRefused as e:
        return None, f"the motion is refused: {e}", time.perf_counter() - t0
    return m, "", time.perf_counter() - t0
