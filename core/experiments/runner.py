"""The sweep behind `esaco bench`: tasks, one run per task, and where they run.

A `Task` is one planning run (scene, planner, seed, parameter overrides, time budget). `run_task`
plans it through `core.pipeline.run`, the same function every face calls (the same grid, the same
`BoxChecker`, the same length metric: `core.geometry.path_length` of the final path, the same arm
stage), and returns a plain, picklable record. `execute` runs a list of tasks across processes (`concurrent.futures`), or on a Dask
cluster through distributed's executor interface, and returns the records in task order, so the
tables never depend on which worker finished first.
"""

from __future__ import annotations

import math
import os
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from core.scenario import Scenario

# Planners that must start in a fresh process (OMPL seeds once per process).
FRESH_PREFIX = "ompl-"
MAX_PATH_POINTS = (
    2000  # a final path longer than this (after dropping collinear points) is thinned in its record
)


@dataclass(frozen=True)
class Task:
    group: str  # "paper" (Tables 4-6), "scenes" (Table 7), "table8", "peers", "sensitivity"
    scene: str
    scenario: Scenario
    algorithm: str  # a name of core.planners.planner_names()
    label: str  # shown in the tables, e.g. "ESACO", "RRT* 1 s"
    seed: int
    run: int  # 1..R within its row
    heuristic: str = ""
    overrides: tuple = field(default=())  # PlannerConfig changes, ((name, value), ...)
    budget_s: float | None = None  # OMPL time budget
    param: str = ""  # sensitivity: the parameter varied, and its value
    value: float = math.nan

    @property
    def fresh_process(self) -> bool:
        return self.algorithm.startswith(FRESH_PREFIX)


def _planner(algorithm: str, budget_s: float | None):
    """An OMPL planner with the task's time budget; None: the registry's own (core.pipeline)."""
    if budget_s is not None:
        from core.experiments.ompl_peers import OmplPlanner

        return OmplPlanner(algorithm, budget_s)
    return None


def _thin(path: np.ndarray, n: int = MAX_PATH_POINTS) -> np.ndarray:
    """Drop the points that lie on the straight segment between their neighbours (densified
    polylines), then, only if still longer than n, every other interior point of the curve."""
    p = np.asarray(path, dtype=np.float64)
    if p.shape[0] > 2:
        a, b, c = p[:-2], p[1:-1], p[2:]
        cross = np.linalg.norm(np.cross(b - a, c - b), axis=1)
        scale = np.linalg.norm(c - a, axis=1) ** 2 + 1e-300
        keep = np.concatenate([[True], cross / scale > 1e-12, [True]])
        p = p[keep]
    while p.shape[0] > n:
        p = np.vstack([p[:-1:2], p[-1:]])
    return p


def _cm(a) -> list:
    return [[float(v) * 100 for v in p] for p in np.asarray(a)]


def run_task(task: Task) -> dict:
    """Plan one task and return its record (never raises: an error is a failed record)."""
    rec = {
        "group": task.group,
        "scene": task.scene,
        "algorithm": task.algorithm,
        "label": task.label,
        "heuristic": task.heuristic,
        "seed": task.seed,
        "run": task.run,
        "budget_s": task.budget_s,
        "param": task.param,
        "value": task.value,
        "pid": os.getpid(),
    }
    try:
        from core import pipeline

        s = task.scenario
        if task.overrides:
            s = s.with_planner(**dict(task.overrides))
        # The arm stage (IK, whole-arm collision, timing, energy): a path the arm cannot follow
        # is not a success. Its time (arm_s) is apart from runtime_s. No board motion is built.
        r = pipeline.run(
            s,
            task.algorithm,
            task.seed,
            arm_stage=with_arm(task),
            planner=_planner(task.algorithm, task.budget_s),
            motion=False,
        ).result
        extra = dict(r.extra)
        conv = np.asarray(r.convergence, dtype=np.float64)
        rec.update(
            success=bool(r.success),
            collision_free=bool(r.collision_free) and extra.get("arm_collision_free") is not False,
            message=r.message,
            length_cm=r.path_length * 100 if math.isfinite(r.path_length) else math.nan,
            runtime_s=r.runtime_s,
            iterations_to_best=int(r.iterations_to_best),
            iterations=int(conv.size),
            convergence_cm=[v * 100 if math.isfinite(v) else None for v in conv.tolist()],
            path_cm=_cm(_thin(r.path)),
            energy_j=extra.get("energy_j"),
            duration_s=extra.get("duration_s"),
            arm_collision_free=extra.get("arm_collision_free"),
            arm_path=extra.get("arm_path"),
            arm_s=extra.get("arm_s"),
            joint_trajectory=None if r.trajectory is None else r.trajectory.to_json(),
            error="",
        )
    except Exception as e:  # one bad run must not lose the sweep; the table shows it
        rec.update(
            success=False,
            collision_free=False,
            message=f"error: {type(e).__name__}: {e}",
            length_cm=math.nan,
            runtime_s=math.nan,
            iterations_to_best=0,
            iterations=0,
            convergence_cm=[],
            path_cm=[],
            energy_j=None,
            duration_s=None,
            arm_collision_free=None,
            arm_path=None,
            arm_s=None,
            joint_trajectory=None,
            error=traceback.format_exc(limit=4),
        )
    return rec


def with_arm(task: Task) -> bool:
    """Every run goes through the arm stage except the sensitivity sweep's (only the colony's
    lengths matter there; its grid still has the arm's allowed cells)."""
    return task.group != "sensitivity"


# ------------------------------------------------------------------------------------------
# Progress on the terminal


class ProgressBar:
    """A bar on stderr when it is a terminal; otherwise a counter line every tenth of the way."""

    def __init__(self, total: int, stream=None, label: str = "bench"):
        self.total = max(total, 1)
        self.done = 0
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.label = label
        self.t0 = time.perf_counter()
        self._next_line = 0

    def __call__(self, done: int, total: int, task: Task | None = None) -> None:
        self.done, self.total = done, max(total, 1)
        el = time.perf_counter() - self.t0
        if self.tty:
            width = 30
            k = int(width * done / self.total)
            what = f"{task.scene} {task.label} seed {task.seed}" if task else ""
            self.stream.write(
                f"\r{self.label} [{'#' * k}{'.' * (width - k)}] {done}/{self.total} "
                f"{el:5.0f} s  {what[:40]:<40}"
            )
            if done >= self.total:
                self.stream.write("\n")
            self.stream.flush()
        elif done >= self._next_line or done >= self.total:
            self.stream.write(f"{self.label}: {done}/{self.total} runs, {el:.0f} s\n")
            self.stream.flush()
            self._next_line = done + max(1, self.total // 10)


# ------------------------------------------------------------------------------------------
# Where the runs run


def _warm_worker() -> None:
    """Process-pool initializer: load the compiled kernels before the first timed run. The runs
    already fill the cores, one per process, so each colony walks its ants on one thread."""
    import os

    os.environ["ESACO_THREADS"] = "1"
    from core import planners

    planners.warm_up()


def execute(
    tasks: Sequence[Task],
    workers: int | None = None,
    dask: str | object | None = None,
    progress: Callable[[int, int, Task], None] | None = None,
) -> list[dict]:
    """Run every task; records come back in task order.

    workers=0 runs in this process (OMPL runs then go to fresh subprocesses, see ompl_peers);
    otherwise a process pool of `workers` (default: the CPU count), forked from a warm fork
    server. Ordinary runs share long-lived workers; OMPL runs come after them, each in a fresh
    worker (max_tasks_per_child=1). With `dask` (a scheduler address or a distributed.Client)
    the same tasks go to the cluster through `Client.get_executor()`.
    """
    tasks = list(tasks)
    records: list[dict | None] = [None] * len(tasks)
    done = [0]

    def finished(i: int, rec: dict) -> None:
        records[i] = rec
        done[0] += 1
        if progress is not None:
            progress(done[0], len(tasks), tasks[i])

    if dask is not None:
        _execute_dask(tasks, dask, finished)
    elif workers == 0:
        for i, t in enumerate(tasks):
            finished(i, run_task(t))
    else:
        _execute_pool(tasks, workers or os.cpu_count() or 1, finished)
    return records  # type: ignore[return-value]


def _execute_pool(tasks: list[Task], workers: int, finished) -> None:
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    # Workers fork from a single-threaded server that has the planning core and the arm stage
    # loaded (core.experiments._warm): warm, and safe to fork even when this process has threads.
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(["core.experiments._warm"])
    plain = [i for i, t in enumerate(tasks) if not t.fresh_process]
    fresh = [i for i, t in enumerate(tasks) if t.fresh_process]
    if plain:
        with ProcessPoolExecutor(
            max_workers=workers, mp_context=ctx, initializer=_warm_worker
        ) as ex:
            futs = {ex.submit(run_task, tasks[i]): i for i in plain}
            for f in as_completed(futs):
                finished(futs[f], f.result())
    if fresh:
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, max_tasks_per_child=1) as ex:
            futs = {ex.submit(run_task, tasks[i]): i for i in fresh}
            for f in as_completed(futs):
                finished(futs[f], f.result())


def _execute_dask(tasks: list[Task], dask, finished) -> None:
    from concurrent.futures import as_completed

    from distributed import Client

    own = not isinstance(dask, Client)
    client = Client(dask) if own else dask
    try:
        ex = client.get_executor(pure=False)
        futs = {ex.submit(run_task, t): i for i, t in enumerate(tasks)}
        for f in as_completed(futs):
            finished(futs[f], f.result())
    finally:
        if own:
            client.close()
