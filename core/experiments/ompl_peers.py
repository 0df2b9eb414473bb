"""OMPL's RRTConnect, RRT* and BIT* (the `ompl` wheel) behind the planner interface.

The gripper point moves in R^3 (the workspace box); a state is valid when it is outside every
inflated box and a motion is valid when `BoxChecker.segment_free` says so: the motion validator
is exact (a `MotionValidator` subclass), not OMPL's sampled discrete check. After the time budget
the path is simplified (`PathSimplifier.simplifyMax`: vertex reduction, shortcutting and OMPL's
`smoothBSpline`, which is corner cutting, not a B-spline), then checked exactly by
`core.planners.finish`. The run time includes the simplification.

Seeding (facts seen with ompl 2.0.1): `ompl.util.RNG.setSeed` must be called before any other
OMPL object exists and works only once per process. So the first OMPL solve in a process runs in
it; any later one (another seed, or the same seed again) runs in a fresh Python subprocess
(`python -m core.experiments.ompl_peers`, pickles over stdin/stdout), which also works inside
daemonic Dask workers. `esaco bench` runs each OMPL run in a fresh process-pool worker
(max_tasks_per_child=1), so it never needs the fallback. OMPL's seed is `seed + 1` (OMPL
replaces 0 by 1).
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import threading
import time
from collections.abc import Callable

import numpy as np

from core import smoothing
from core.planners import Cancelled, Problem, Progress, failure, finish
from core.scenario import PlannerConfig

DEFAULT_BUDGET_S = 1.0
CLASSES = {
    "ompl-rrtconnect": "RRTConnect",
    "ompl-rrtstar": "RRTstar",
    "ompl-bitstar": "BITstar",
}
# Time-budget (anytime) planners: they use the whole budget, so their length depends on machine
# speed and is not reproducible from the seed alone. RRTConnect stops at its first solution.
ANYTIME = ("ompl-rrtstar", "ompl-bitstar")

_LOCK = threading.Lock()
_SEEDED: list[int] = []  # the seeds this process has handed to OMPL (at most one may be used)


def _silence_exit_warnings() -> None:
    """nanobind prints reference-leak reports at interpreter exit; they are not ours to fix."""
    import atexit

    def quiet() -> None:
        try:
            sys.stderr.flush()
            fd = os.open(os.devnull, os.O_WRONLY)
            os.dup2(fd, 2)
        except OSError:
            pass

    atexit.register(quiet)


class OmplPlanner:
    """`ompl-rrtconnect`, `ompl-rrtstar`, `ompl-bitstar` with a time budget in seconds."""

    def __init__(self, name: str, budget_s: float = DEFAULT_BUDGET_S):
        if name not in CLASSES:
            raise ValueError(f"unknown OMPL planner {name!r}; known: {', '.join(CLASSES)}")
        if not budget_s > 0:
            raise ValueError(f"OMPL budget must be > 0 s, got {budget_s}")
        self.name = name
        self.budget_s = float(budget_s)

    def solve(
        self,
        problem: Problem,
        seed: int,
        config: PlannerConfig | None = None,
        progress: Progress | None = None,
        cancel: Callable[[], bool] | None = None,
    ):
        if cancel is not None and cancel():
            raise Cancelled()
        with _LOCK:
            here = not _SEEDED and "ompl" not in sys.modules
            if here:
                _SEEDED.append(seed)
        if not here:
            result = _solve_in_subprocess(
                problem.scenario, self.name, self.budget_s, seed, arm=problem.arm
            )
        else:
            result = _solve_here(problem, self.name, self.budget_s, seed)
        if progress is not None:
            progress(1, 1, result.path_length)
        return result


def _solve_here(problem: Problem, name: str, budget_s: float, seed: int):
    from ompl import util as ou

    ou.RNG.setSeed(seed + 1)  # before any other OMPL object (module docstring)
    ou.setLogLevel(ou.LogLevel.LOG_ERROR)
    _silence_exit_warnings()
    from ompl import base as ob
    from ompl import geometric as og

    scn = problem.scenario
    checker = problem.checker
    checker.segment_free(problem.start, problem.goal)  # load the compiled kernel before timing
    t0 = time.perf_counter()
    space = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    for i in range(3):
        bounds.setLow(i, scn.workspace.min[i])
        bounds.setHigh(i, scn.workspace.max[i])
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    boxes, tol = checker.boxes, checker.tol

    def valid(state) -> bool:
        x, y, z = state[0], state[1], state[2]
        for b in boxes:
            if (
                b[0] - tol <= x <= b[3] + tol
                and b[1] - tol <= y <= b[4] + tol
                and b[2] - tol <= z <= b[5] + tol
            ):
                return False
        return True

    class ExactMotion(ob.MotionValidator):
        """Exact segment test (slab method) through the shared BoxChecker."""

        def checkMotion(self, s1, s2, *rest) -> bool:
            return checker.segment_free((s1[0], s1[1], s1[2]), (s2[0], s2[1], s2[2]))

    si.setStateValidityChecker(valid)
    motion = ExactMotion(si)
    si.setMotionValidator(motion)
    si.setup()
    ss = og.SimpleSetup(si)
    start, goal = space.allocState(), space.allocState()
    for i in range(3):
        start[i] = scn.start.position[i]
        goal[i] = scn.goal.position[i]
    ss.setStartAndGoalStates(start, goal)
    ss.getProblemDefinition().setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
    planner = getattr(og, CLASSES[name])(si)
    ss.setPlanner(planner)
    solved = ss.solve(budget_s)
    if not ss.haveExactSolutionPath():
        return failure(
            name,
            seed,
            f"no path: {CLASSES[name]} found none in {budget_s:g} s ({solved})",
            time.perf_counter() - t0,
        )
    path = ss.getSolutionPath()
    raw_len = path.length()
    og.PathSimplifier(si).simplifyMax(path)
    pts = np.array(
        [[path.getState(i)[j] for j in range(3)] for i in range(path.getStateCount())],
        dtype=np.float64,
    )
    pts[0], pts[-1] = problem.start, problem.goal
    dense = smoothing.densify(pts, scn.workspace.resolution / 4)
    runtime = time.perf_counter() - t0
    return finish(
        problem,
        name,
        seed,
        pts,
        dense,
        runtime,
        1,
        np.array([raw_len, path.length()]),
        {"budget_s": budget_s, "raw_length_cm": round(raw_len * 100, 6)},
    )


def _solve_in_subprocess(scenario, name: str, budget_s: float, seed: int, arm: bool):
    """One OMPL run in a fresh interpreter (OMPL seeds once per process), on the same problem:
    the same scenario, with the arm's allowed cells or without them as in this process."""
    payload = pickle.dumps((scenario, name, budget_s, seed, arm))
    proc = subprocess.run(
        [sys.executable, "-m", "core.experiments.ompl_peers"],
        input=payload,
        capture_output=True,
        timeout=120 + 4 * budget_s,
        check=False,
    )
    if proc.returncode != 0:
        tail = proc.stderr.decode(errors="replace").strip().splitlines()[-1:] or ["?"]
        raise RuntimeError(f"{name} subprocess failed (exit {proc.returncode}): {tail[0]}")
    return pickle.loads(proc.stdout)


def _main() -> int:
    from core import planners

    scenario, name, budget_s, seed, arm = pickle.loads(sys.stdin.buffer.read())
    problem = planners.make_problem(scenario, warm=False, arm=arm)
    result = _solve_here(problem, name, budget_s, seed)
    sys.stdout.buffer.write(pickle.dumps(result))
    sys.stdout.buffer.flush()
    return 0


if __name__ == "__main__":
    sys.exit(_main())
