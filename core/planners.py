"""One planner interface, planners selected by name (as in OMPL: a new planner is one class).

A `Problem` is a scenario with its grid and the collision checker the planners must use (injected,
not reached for). Every planner's `solve(problem, seed, progress, cancel)` returns a `PlanResult`;
the final path is always checked exactly against the inflated boxes, and a path that touches one
is never reported as a success.
"""

from __future__ import annotations

import math
import os
import threading
import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from core import cache
from core.collision import BoxChecker
from core.geometry import path_length
from core.grid import Grid, build_grid
from core.interfaces import ArmTrajectory, Progress, ValidityChecker
from core.scenario import PlannerConfig, Scenario

# Pheromone: initial value and the bounds that keep it positive and finite (docs/algorithm.md).
TAU0 = 1.0
TAU_MIN = 1e-3
TAU_MAX = 1e3
# EACO/ESACO: the best path so far deposits again each iteration, as this many ants (elitism).
ELITE_WEIGHT = 1.0


@dataclass(frozen=True, eq=False)
class Problem:
    scenario: Scenario
    grid: Grid
    checker: ValidityChecker  # injected: the gripper point's BoxChecker, or the arm-aware one
    start_cell: int
    goal_cell: int
    grid_s: float  # time spent building the grid
    arm_mask_s: float = 0.0  # time spent on the arm's allowed-cell mask (0 when cached on disk)
    arm: bool = False  # made with the arm's allowed cells (make_problem(arm=True)); a planner
    # that rebuilds the problem elsewhere (OMPL's subprocess) builds the same one from this

    @property
    def start(self) -> np.ndarray:
        return np.asarray(self.scenario.start.position, dtype=np.float64)

    @property
    def goal(self) -> np.ndarray:
        return np.asarray(self.scenario.goal.position, dtype=np.float64)

    def attach_ends(self, cell_path: np.ndarray) -> np.ndarray:
        """Grid cells -> points, with the exact start and goal at the ends."""
        pts = self.grid.coords[cell_path]
        out = [pts]
        if not _close(pts[0], self.start):
            out.insert(0, self.start[None, :])
        if not _close(pts[-1], self.goal):
            out.append(self.goal[None, :])
        return np.vstack(out)


def _close(a: np.ndarray, b: np.ndarray) -> bool:
    """`np.allclose(a, b, atol=1e-12)` for two finite 3-vectors, the same test (|a - b| <= atol +
    rtol * |b|, rtol 1e-5) without numpy's per-call cost (it runs a dozen times per plan)."""
    return all(abs(x - y) <= 1e-12 + 1e-5 * abs(y) for x, y in zip(a.tolist(), b.tolist()))


@dataclass(frozen=True, eq=False)
class PlanResult:
    """The outcome of one planning run (SI units; `to_json` gives docs/cli.md's keys)."""

    algorithm: str
    seed: int
    success: bool
    message: str
    waypoints: np.ndarray  # (M, 3) the raw grid path, with the exact start and goal
    path: np.ndarray  # (P, 3) the final path, smoothed where the algorithm smooths, dense
    path_length: float  # metres, of `path`
    runtime_s: float
    iterations_to_best: int
    collision_free: bool
    convergence: np.ndarray = field(
        default_factory=lambda: np.zeros(0)
    )  # best length per iteration
    extra: dict = field(default_factory=dict)
    # The arm stage's timed joint trajectory (t s, q rad) when it gave one (core.arm.pipeline).
    trajectory: ArmTrajectory | None = None

    def to_json(self) -> dict:
        def cm(a: np.ndarray) -> list:
            return [[round(float(v) * 100, 6) for v in p] for p in a]

        conv = [None if not math.isfinite(v) else round(v * 100, 6) for v in self.convergence]
        d = {
            "algorithm": self.algorithm,
            "seed": self.seed,
            "success": self.success,
            "message": self.message,
            "path_length_cm": round(self.path_length * 100, 6)
            if math.isfinite(self.path_length)
            else None,
            "runtime_s": round(self.runtime_s, 6),
            "iterations_to_best": self.iterations_to_best,
            "collision_free": self.collision_free,
            "waypoints_cm": cm(self.waypoints),
            "path_cm": cm(self.path),
            "convergence_cm": conv,
        }
        d.update(self.extra)
        if "arm_collision_free" in self.extra:  # the arm stage ran: docs/cli.md
            d["joint_trajectory"] = None if self.trajectory is None else self.trajectory.to_json()
        return d


def within_1pct(convergence: np.ndarray) -> int:
    """The 1-based iteration at which the best length so far first comes within 1% of the final
    best (0 when no path was found): the convergence the paper's section 4.2 counts."""
    conv = np.asarray(convergence, dtype=np.float64)
    if conv.size == 0 or not np.isfinite(conv[-1]):
        return 0
    return int(np.argmax(conv <= 1.01 * conv[-1])) + 1


class Cancelled(Exception):
    """Raised inside a planner when its cancel flag is set."""


def failure(
    algorithm: str, seed: int, message: str, runtime: float, convergence=None
) -> PlanResult:
    empty = np.zeros((0, 3))
    return PlanResult(
        algorithm,
        seed,
        False,
        message,
        empty,
        empty,
        math.inf,
        runtime,
        0,
        False,
        np.zeros(0) if convergence is None else np.asarray(convergence),
    )


def finish(
    problem: Problem,
    algorithm: str,
    seed: int,
    waypoints: np.ndarray,
    path: np.ndarray,
    runtime: float,
    iterations_to_best: int,
    convergence: np.ndarray,
    extra=None,
) -> PlanResult:
    """Check the final path exactly and build the result; a touching path is a failure."""
    hit = problem.checker.first_collision(path)
    ok = hit is None
    if ok:
        msg = "path found"
    else:
        msg = f"final path touches obstacle {hit[1]} (segment {hit[0]}): not a success"
    return PlanResult(
        algorithm,
        seed,
        ok,
        msg,
        waypoints,
        path,
        path_length(path),
        runtime,
        iterations_to_best,
        ok,
        convergence,
        extra or {},
    )


def direct(problem: Problem, algorithm: str, seed: int) -> PlanResult | None:
    """The answer every planner gives when the start and goal are nearer each other than a grid
    step, or join the grid at the same cell: the straight segment when it is free, else the
    path through the shared cell (both of its segments are clear: `Grid.attach` checks them).
    None when a planner has to search. Called by core.pipeline.run before any planner."""
    s, g = problem.start, problem.goal
    res = problem.grid.resolution
    same = problem.start_cell == problem.goal_cell
    if not (same or np.linalg.norm(g - s) < res):
        return None
    t0 = time.perf_counter()
    if problem.checker.segment_free(s, g):
        waypoints = np.vstack([s, g])
    elif same:
        waypoints = problem.attach_ends(np.array([problem.start_cell]))
    else:
        return None
    from core import smoothing

    path = smoothing.densify(waypoints, res / 4)
    length = np.array([path_length(waypoints)])
    runtime = time.perf_counter() - t0
    return finish(problem, algorithm, seed, waypoints, path, runtime, 0, length, {"direct": True})


# ------------------------------------------------------------------------------------------


def default_threads() -> int:
    """Threads the ants of an iteration walk on: ESACO_THREADS if set, else 2 when the process may
    use two cores or more, else 1. The path is the same bit for bit either way.

    Measured on a 2-core machine with numba on GNU OpenMP (docs/benchmarks.md, "Threads"): the
    paper scene's colony loop takes about 8.5 ms on two threads against 14 ms on one when both
    cores are idle (on TBB, whose idle workers sleep, the second thread gained little); on a
    machine already busy on both cores the hand-off costs more than it gains, and
    ESACO_THREADS=1 is better.
    """
    env = os.environ.get("ESACO_THREADS", "")
    if env.isdigit() and int(env) > 0:
        return int(env)
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cores = os.cpu_count() or 1
    return 2 if cores >= 2 else 1


# The compiled colony loop hands control back to Python (progress, cancel) every BLOCK iterations.
BLOCK = 5
# How many of the last iterations' best walks the loop keeps (PlanResult.extra is not the place:
# `AntColonyPlanner.alternatives` holds them after a solve).
RECENT = 8

_THREADS_LOCK = threading.Lock()


@contextmanager
def colony_threads(chunks: int):
    """Run the colony's parallel loop on min(chunks, numba's pool) threads, one loop at a time;
    yields the loop to call (`colony.run_iterations`, or its one-thread twin where this process
    may not launch a parallel region: core.jit.parallel_ok).

    numba's parallel pool is process-wide; with the "workqueue" layer (numba's own, the last
    resort where neither GNU OpenMP nor TBB loads) two threads must not launch parallel loops at
    once, so launches are serialised by a lock."""
    from core import colony, jit

    if not jit.parallel_ok():
        yield colony.run_iterations_serial()
        return
    import numba

    with _THREADS_LOCK:
        before = numba.get_num_threads()
        numba.set_num_threads(max(1, min(chunks, numba.config.NUMBA_NUM_THREADS)))
        try:
            yield colony.run_iterations
        finally:
            numba.set_num_threads(before)


def scratch(shape, dtype) -> np.ndarray:
    """A buffer the colony writes before it reads (`np.empty`): not cleared. np.zeros of the same
    cleared all of it on every run (glibc serves blocks below its mmap threshold, which freed
    large blocks raise up to 32 MB, from its heap, and calloc clears them): at 0.25 cm (1.03 M
    cells) 73 MB a run, about 6 ms. tests/unit/test_colony.py fills them with -1 (no move, no
    cell) to show that nothing reads them before writing."""
    return np.empty(shape, dtype)


# How many heuristic tables a grid keeps (one per goal, heuristic and beta; 32 bytes a cell).
HEURISTIC_TABLES = 2
_HEURISTIC_LOCK = threading.Lock()


# The grid spacing the paper's beta belongs to (its scenes are 1 cm grids), and the largest
# exponent the scaling gives: eta <= 1000 / spacing (the goal cell's clamp), so eta^30 stays
# finite for any spacing above 1e-7 m.
BETA_SPACING_M = 0.01
MAX_SCALED_BETA = 30.0


def effective_beta(cfg: PlannerConfig, spacing_m: float) -> float:
    """The exponent of the goal heuristic on a grid of this spacing (docs/algorithm.md, "Beta and
    the grid spacing").

    With eta = 1/d_jE, a neighbour one step h nearer the goal outweighs one a step farther by
    ((d + h)/(d - h))^beta, about exp(2 beta h / d): at a finer grid every step is pulled less
    toward the goal, the walk turns diffusive and its decisions grow as 1/h^2. With
    `beta_scale = "grid"` (the default) beta grows as 1 cm / h below the paper's 1 cm spacing, so
    the pull of each step stays what it is on the paper's grid, and the decisions grow as 1/h.
    At 1 cm and coarser, and for the paper's literal heuristic (eta = 1/d_ij, a ratio of move
    lengths that no spacing changes), beta is the file's."""
    beta = float(cfg.beta)
    if cfg.beta_scale != "grid" or cfg.heuristic != "goal" or spacing_m >= BETA_SPACING_M:
        return beta
    return max(beta, min(beta * BETA_SPACING_M / spacing_m, MAX_SCALED_BETA))


def heuristic_table(grid: Grid, goal_cell: int, heuristic: str, beta: float) -> tuple:
    """The colony's heuristic for this grid, goal, heuristic and beta: (hrow, delta, eta_dir),
    eta^beta = eta_cell[j] * eta_dir[d] for the move d to cell j = i + delta[d], and per cell i
    hrow[i] = (eta_cell[i], the sum and the largest of its valid moves' weights, the bits of its
    valid moves) (`colony.heuristic_rows`). It depends on nothing else (the grid's cells, moves and spacing,
    the goal cell, the heuristic's kind and beta), so it is computed once and kept with the grid,
    keyed by the rest; the arrays are read-only."""
    from core import colony
    from core.grid import DIRECTIONS

    key = (int(goal_cell), str(heuristic), float(beta).hex())
    with _HEURISTIC_LOCK:
        tables = grid.__dict__.setdefault("_heuristic", {})
        if key in tables:
            return tables[key]
    if heuristic == "goal":
        # eta_ij = 1 / d_jE: distance from the candidate cell to the goal (docs/algorithm.md).
        d = np.linalg.norm(grid.coords - grid.coords[goal_cell], axis=1)
        eta_cell = 1.0 / np.maximum(d, 1e-3 * grid.resolution)
        eta_dir = np.ones(colony.N_MOVES)
    else:
        # eta_ij = 1 / d_ij, the paper's literal heuristic (the length of the move).
        eta_cell = np.ones(grid.n_cells)
        eta_dir = 1.0 / grid.step_length
    eta_cell = eta_cell**beta
    eta_dir = eta_dir**beta
    _, ny, nz = grid.shape
    delta = DIRECTIONS @ np.array([ny * nz, nz, 1], dtype=np.int64)
    hrow = colony.heuristic_rows(grid.neighbors, delta, eta_cell, eta_dir)
    table = (hrow, delta, eta_dir)
    for arr in table:
        arr.setflags(write=False)
    with _HEURISTIC_LOCK:
        while len(tables) >= HEURISTIC_TABLES:
            tables.pop(next(iter(tables)))
        tables[key] = table
    return table


class AntColonyPlanner:
    """ACO (Eqs. 11-13), EACO (Eqs. 14-16) and ESACO (EACO + smoothing, Eqs. 17-19)."""

    def __init__(self, name: str, threads: int | None = None):
        assert name in ("aco", "eaco", "esaco")
        self.name = name
        # The ants of an iteration walk on this many threads; the result does not depend on it.
        self.threads = default_threads() if threads is None else threads
        self.elite = name != "aco"
        self.smooth = name == "esaco"
        # After a solve: up to RECENT distinct ant walks of the last iterations, shortest first,
        # as (length in metres, cell indices) — alternatives to the best path, at no extra cost.
        self.alternatives: list[tuple[float, np.ndarray]] = []

    def solve(
        self,
        problem: Problem,
        seed: int,
        config: PlannerConfig | None = None,
        progress: Progress | None = None,
        cancel: Callable[[], bool] | None = None,
    ) -> PlanResult:
        cfg = config or problem.scenario.planner
        grid = problem.grid
        warm_up()  # the compiled kernels, loaded once per process and not on the planner's clock
        from core import colony, smoothing, taut

        # What the start can reach: grid work, done once per grid and start (kept by the grid),
        # with the compiled walk now that the compiler is loaded; `connected` below looks it up.
        grid.reachable(problem.start_cell, compiled=True)

        t0 = time.perf_counter()
        if not grid.connected(problem.start_cell, problem.goal_cell):
            return failure(
                self.name,
                seed,
                "no path: the goal cannot be reached from the start on the grid",
                time.perf_counter() - t0,
            )
        # Anytime (`[planner] budget_s`, `--budget`): the default's answer first, then the colony
        # until the budget ends; the shorter of the two verified paths (core.anyangle).
        budget = float(cfg.budget_s)
        first = None
        if budget > 0:
            from core import anyangle

            first = anyangle.first_answer(problem, seed, cfg, self.name)
        n = grid.n_cells
        # eta^beta of every move of every cell: a function of the problem, kept with the grid.
        heur = heuristic_table(
            grid, problem.goal_cell, cfg.heuristic, effective_beta(cfg, grid.resolution)
        )
        # Raw pheromone, a row per cell deposited on, cleared when given out; 0 reads
        # state[1] = TAU0 (core.colony).
        tau = scratch((n, colony.N_MOVES), np.float64)
        # Per cell: the moves deposited on and the cell's row of tau (core.colony, `dep`).
        dep = np.zeros(n, np.int64)
        state = np.array([1.0, TAU0, math.inf, 0.0, 0.0, 0.0])
        chunks = max(1, min(self.threads, cfg.ants))
        # Per-chunk buffers: the tabu bits (a bit a cell; zeros, and each ant clears its own), the
        # cells' positions on the walk (read only where the bit is set), the cells stepped back
        # from, the walk (scratch: written before read; its loop-free moves go to ant_dirs).
        seen = np.zeros((chunks, n // 64 + 1), np.int64)
        stamp = scratch((chunks, n), np.int64)
        drop = scratch((chunks, n + 2), np.int64)
        walk_cells = scratch((chunks, n + 1), np.int64)
        walk_dirs = scratch((chunks, n + 1), np.int8)
        # Each ant's moves (row k read only up to ant_moves[k]; the rest is never read).
        ant_dirs = scratch((cfg.ants, n + 1), np.int8)
        ant_moves = np.zeros(cfg.ants, np.int64)
        ant_len = np.zeros(cfg.ants)
        best_dirs = scratch(n + 1, np.int8)  # read up to state[3] moves, written before
        # The best walk of each of the last RECENT iterations (alternatives to the best path).
        recent_dirs = scratch((RECENT, n + 1), np.int8)  # read up to recent_moves
        recent_moves = np.zeros(RECENT, np.int64)
        recent_len = np.full(RECENT, math.inf)
        claim = np.zeros(1, np.int64)  # the ants taken so far in an iteration (core.colony)
        if self.elite:
            deposit_q, theta2 = (1.0 - cfg.rho) * cfg.q, cfg.theta**2
        else:
            deposit_q, theta2 = cfg.q, 0.0
        # Lengths inside the colony are in centimetres, the paper's unit, so Q and theta keep the
        # meaning of its section 4.1 whatever the file's units; they are converted back below.
        unit = 0.01
        lattice_u = grid.lattice(problem.start_cell, unit)
        boxes_u = np.ascontiguousarray(problem.checker.boxes, dtype=np.float64) / unit
        step_u = grid.step_length / unit
        conv_u = np.full(cfg.iterations, math.inf)
        tol_u = problem.checker.tol / unit
        die = cfg.dead_end == "die"
        # The compiled loop runs BLOCK iterations at a time, then progress and cancel are served
        # (progress once per iteration, as before, from the convergence the block filled in).
        done = 0
        # ESACO's taut final path picks among distinct corridors the ants found (core.taut); it
        # needs the boxes' edges, so scenes with mesh obstacles keep the paper's smoothing.
        corridors = None
        if self.smooth and cfg.final == "taut" and isinstance(problem.checker, BoxChecker):
            corridors = taut.Corridors(grid, problem.start_cell, problem.checker.boxes)
        with colony_threads(chunks) as run_iterations:
            while done < cfg.iterations:
                if cancel is not None and cancel():
                    raise Cancelled()
                upto = min(cfg.iterations, done + (1 if first is not None else BLOCK))
                run_iterations(
                    done,
                    upto,
                    seed,
                    grid.neighbors,
                    step_u,
                    *heur,
                    *lattice_u,
                    boxes_u,
                    tol_u,
                    tau,
                    dep,
                    state,
                    TAU_MIN,
                    TAU_MAX,
                    problem.start_cell,
                    problem.goal_cell,
                    cfg.ants,
                    cfg.alpha,
                    cfg.omega,
                    self.elite,
                    die,
                    self.smooth,
                    stamp,
                    seen,
                    drop,
                    walk_cells,
                    walk_dirs,
                    ant_dirs,
                    ant_moves,
                    ant_len,
                    4 * n,
                    cfg.rho,
                    deposit_q,
                    theta2,
                    ELITE_WEIGHT if self.elite else 0.0,
                    best_dirs,
                    conv_u,
                    recent_dirs,
                    recent_moves,
                    recent_len,
                    claim,
                )
                if corridors is not None:  # the ants of the block's last iteration
                    corridors.offer(ant_len, ant_moves, ant_dirs)
                if progress is not None:
                    for it in range(done, upto):
                        best = conv_u[it] * unit
                        if first is not None and first.success:
                            best = min(best, first.path_length)
                        progress(it + 1, cfg.iterations, best)
                done = upto
                if first is not None and time.perf_counter() - t0 >= budget:
                    break  # the budget is spent: the best so far
        convergence = conv_u * unit
        # The iteration that first reached the final best length (1-based).
        it_best = int(np.argmax(conv_u == state[2])) + 1 if math.isfinite(state[2]) else 0
        # Distinct alternatives to the best path: the best walks of the last iterations, shortest
        # first, each a different cell sequence (cheap: kept by the compiled loop as it runs).
        self.alternatives = colony.distinct_walks(
            grid.neighbors, problem.start_cell, recent_dirs, recent_moves, recent_len
        )
        if not math.isfinite(state[2]):
            if first is not None and first.success:
                return _anytime(first, None, done, time.perf_counter() - t0)
            return failure(
                self.name,
                seed,
                f"no path: no ant reached the goal in {cfg.iterations} iterations",
                time.perf_counter() - t0,
                convergence,
            )
        cells = colony.cells_of(grid.neighbors, problem.start_cell, best_dirs, int(state[3]))
        waypoints = problem.attach_ends(cells)
        extra = {"ants_arrived": int(state[4]), "iterations_to_1pct": within_1pct(convergence)}
        if corridors is not None:
            # The colony's best first, then the distinct walks of the last iterations and the
            # shortest paths of the other corridors the ants went through.
            candidates = [waypoints] + [problem.attach_ends(c) for _, c in self.alternatives]
            candidates += [
                problem.attach_ends(colony.cells_of(grid.neighbors, problem.start_cell, d, len(d)))
                for d in corridors.best(smoothing.CORRIDORS)
            ]
            ws = problem.scenario.workspace
            path, info = smoothing.taut_final(
                candidates,
                problem.checker,
                grid.resolution,
                cfg.clearance_weight,
                bounds=(ws.min, ws.max),
            )
            extra.update(final="taut", **info)
        elif self.smooth:
            path = smoothing.smooth_path(waypoints, problem.checker, grid.resolution)
            extra["final"] = "paper"
        else:
            path = smoothing.densify(waypoints, grid.resolution / 4)
        runtime = time.perf_counter() - t0
        result = finish(
            problem,
            self.name,
            seed,
            waypoints,
            path,
            runtime,
            it_best,
            convergence,
            extra,
        )
        if first is None:
            return result
        return _anytime(first, result, done, time.perf_counter() - t0)


def _anytime(first: PlanResult, colony: PlanResult | None, done: int, runtime: float):
    """The budgeted run's answer: the colony's verified path when it is shorter than the first
    answer (the default's), else the first answer; `runtime` the whole budgeted run."""
    from dataclasses import replace

    keep = first
    if colony is not None and colony.success and colony.path_length < first.path_length:
        keep = colony
    extra = dict(keep.extra)
    extra.update(
        budget_iterations=done,
        anytime_from="colony" if keep is colony else "first answer",
        first_answer_cm=round(first.path_length * 100, 6),
    )
    conv = colony.convergence if colony is not None else first.convergence
    return replace(
        keep,
        algorithm=(colony or first).algorithm,
        runtime_s=runtime,
        extra=extra,
        convergence=conv,
    )


class GridOptimumPlanner:
    """`astar`: the shortest path on the same grid, the reference for every ACO result.

    The optimum is computed with scipy's Dijkstra from the start cell; A* with an admissible
    heuristic returns a path of exactly this length, and scipy's compiled graph search is the
    well-kept library for it.
    """

    name = "astar"

    def solve(
        self,
        problem: Problem,
        seed: int,
        config: PlannerConfig | None = None,
        progress: Progress | None = None,
        cancel: Callable[[], bool] | None = None,
    ) -> PlanResult:
        from core import smoothing

        # Per-grid work off the clock, as every planner's (scipy's import, the sparse graph, the
        # reachable set, the densifying kernel loaded): the first run in a process costs what
        # the next ones do (it was 0.3-0.5 s more).
        t = time.perf_counter()
        from scipy.sparse.csgraph import dijkstra

        problem.grid.graph  # noqa: B018 (a cached property: built once per grid)
        problem.grid.reachable(problem.start_cell)
        smoothing.densify(np.zeros((2, 3)), 1.0)
        prep = time.perf_counter() - t
        t0 = time.perf_counter()
        grid = problem.grid
        if not grid.connected(problem.start_cell, problem.goal_cell):
            return failure(
                self.name,
                seed,
                "no path: the goal cannot be reached from the start on the grid",
                time.perf_counter() - t0,
            )
        dist, pred = dijkstra(
            grid.graph, directed=True, indices=problem.start_cell, return_predecessors=True
        )
        cells = [problem.goal_cell]
        while cells[-1] != problem.start_cell:
            cells.append(int(pred[cells[-1]]))
        cells_arr = np.array(cells[::-1], dtype=np.int64)
        waypoints = problem.attach_ends(cells_arr)
        path = smoothing.densify(waypoints, grid.resolution / 4)
        runtime = time.perf_counter() - t0
        if progress is not None:
            progress(1, 1, path_length(waypoints))
        return finish(
            problem,
            self.name,
            seed,
            waypoints,
            path,
            runtime,
            1,
            np.array([path_length(waypoints)]),
            {"prepare_s": round(prep, 6)},
        )


# The registry (core.registry, re-exported here): every list of planner names comes from it.
from core.registry import PLANNERS, get_planner, planner_names, register  # noqa: E402

__all__ = ["PLANNERS", "get_planner", "planner_names", "register", "Problem", "PlanResult", "plan"]


# bump when what a cached grid holds changes (2: a move blocked one way is blocked both ways)
GRID_VERSION = 2


def _grid_key(s: Scenario, scene=None) -> str:
    """The grid's cache key: the scene's geometry, and with an arm the arm itself (core.cache)."""
    arm = None if scene is None else scene.arm
    return cache.key("grid", GRID_VERSION, cache.scene_inputs(s, arm))


_GRIDS = cache.Memo(4)


def _cached_grid(key: str, scenario: Scenario, scene=None):
    """The grid of a scenario's geometry, built once per process (a few recent ones are kept).
    With the scene's arm, only the cells it can take are free (core.arm.mask)."""
    if key in _GRIDS:
        return _GRIDS.get(key)
    from core.mesh import checker_for

    checker = checker_for(scenario)  # a BoxChecker, or a MeshChecker with the scene's meshes
    allowed, mask_s = None, 0.0
    if scene is not None and scene.arm is not None:
        from core.arm.mask import arm_checker, grid_mask

        allowed, mask_s = grid_mask(scene, checker)
        checker = arm_checker(scene, checker)
    t0 = time.perf_counter()
    grid = build_grid(
        scenario.workspace.min,
        scenario.workspace.max,
        scenario.workspace.resolution,
        checker,
        allowed=allowed,
    )
    return _GRIDS.put(key, (grid, checker, time.perf_counter() - t0, mask_s))


_WARM = False


def warm_up() -> None:
    """Load (or, on a new machine, compile and cache on disk) the compiled kernels, so that the
    first timed run does not pay for it. Costs well under a second once the disk cache exists."""
    global _WARM
    if _WARM:
        return
    _WARM = True
    from core import kernels

    if kernels.load():  # all cached for this machine: loaded without the plans below
        return
    if kernels.notify is not None:
        todo = kernels.missing()
        if todo:
            kernels.notify(
                f"compiling {len(todo)} numba kernels once for this machine (a minute or two; "
                "`./dev.sh setup` does it ahead)"
            )
    from core.scenario import Box, Pose, Workspace

    tiny = Scenario(
        name="warm-up",
        workspace=Workspace((0.0, 0.0, 0.0), (0.03, 0.03, 0.03), 0.01, 0.0),
        start=Pose((0.0, 0.0, 0.0)),
        goal=Pose((0.03, 0.03, 0.03)),
        obstacles=(Box("b", (0.012, 0.012, 0.012), (0.018, 0.018, 0.018)),),
        planner=PlannerConfig(ants=2, iterations=1),
    )
    for name in ("aco", "esaco"):
        p = make_problem(tiny, warm=False, arm=False)
        get_planner(name).solve(p, 0, tiny.planner)
    p.checker.segment_free(p.start, p.goal)


def make_problem(scenario: Scenario, warm: bool = False, arm: bool = True, scene=None) -> Problem:
    """Build (or reuse) the grid of a scenario and attach its start and goal.

    Needs numpy alone (`esaco check` uses it): the colony loads its compiled kernels itself,
    before its clock starts (`warm_up`); `warm=True` loads them here already.

    With `arm` (and unless the scenario says `[arm] preset = "none"`), cells the arm cannot take
    are not free (`allowed_k`: docs/algorithm.md). `scene` is the run's (core.arm.scene: the
    arm and its obstacles, built once by core.pipeline); without one it is built here. Raises
    `NoPathError` when the start or goal cannot be joined to the grid.
    """
    if warm:
        warm_up()
    if arm and scene is None:
        from core.arm.scene import scene_of

        scene = scene_of(scenario)
    if not arm:
        scene = None
    grid, checker, grid_s, mask_s = _cached_grid(_grid_key(scenario, scene), scenario, scene)
    start = grid.attach(np.asarray(scenario.start.position), "start")
    goal = grid.attach(np.asarray(scenario.goal.position), "goal")
    return Problem(scenario, grid, checker, start, goal, grid_s, mask_s, arm)


def plan(
    scenario: Scenario,
    algorithm: str | None = None,
    seed: int | None = None,
    progress: Progress | None = None,
    cancel: Callable[[], bool] | None = None,
    arm: bool = True,
) -> PlanResult:
    """Plan one run: `core.pipeline.run(...).result` (the library's one-call entry point).

    `algorithm` and `seed` default to the scenario's planner table. With `arm` (the default;
    `[arm] preset = "none"` turns it off too) the planner uses only the cells the arm can take,
    and the final path goes through the arm stage (IK, whole-arm collision, timing, energy,
    grasp): a path the arm cannot follow is not a success. For the board's verified `Motion`,
    call `core.pipeline.run`."""
    from core import pipeline

    return pipeline.run(
        scenario, algorithm, seed, arm=arm, progress=progress, cancel=cancel, motion=False
    ).result
