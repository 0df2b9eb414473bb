"""GA, PSO, GWO and WOA (mealpy) as path planners behind the planner interface (Table 8).

Encoding (docs/results.md, "How the baselines are encoded"): a path is K free waypoints
(K = number of obstacles + 1, at least 4)
w_1..w_K, continuous, inside the workspace box, between the fixed start and goal; a candidate is
the flat vector (x_1, y_1, z_1, ..., x_K, y_K, z_K) of length 3K. Its cost is

    length(S, w_1, ..., w_K, E) + PENALTY * (length inside the inflated boxes)
                                + HIT_COST * (number of segment-box intersections)

with the length inside a box computed exactly per segment by a slab clip (`path_cost`). The
budget matches the colony's: population = m (ants), epochs = N (iterations). The final path is
the polyline through the best waypoints, checked exactly by `core.planners.finish`: a colliding
one is not a success. mealpy is imported only inside `solve`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np
from numba import njit

from core import smoothing
from core.geometry import slab_clip
from core.planners import Cancelled, Problem, Progress, finish
from core.scenario import PlannerConfig

# K, the free waypoints between start and goal: one more than the scene has obstacles (at least
# 4), so a path can turn once beside each box; fixed per scene, the same for every algorithm.
MIN_WAYPOINTS = 4
PENALTY = 100.0  # cost per metre of path inside an inflated box
# Cost per segment-box intersection, in metres: makes a path that only grazes a corner (tiny
# length inside) still far worse than going round.
HIT_COST = 1.0

# mealpy classes (module, class name) and the paper's names.
MODELS = {
    "ga": ("mealpy.evolutionary_based.GA", "BaseGA"),
    "pso": ("mealpy.swarm_based.PSO", "OriginalPSO"),
    "gwo": ("mealpy.swarm_based.GWO", "OriginalGWO"),
    "woa": ("mealpy.swarm_based.WOA", "OriginalWOA"),
}


@njit(cache=True)
def inside_length(p, q, box, tol) -> float:
    """Length of segment p->q inside the closed box grown by tol (slab clip), exact; -1 when it
    misses the box."""
    t0, t1 = slab_clip(p, q, box, tol)
    if t0 > t1:
        return -1.0
    seg = math.sqrt((q[0] - p[0]) ** 2 + (q[1] - p[1]) ** 2 + (q[2] - p[2]) ** 2)
    return (t1 - t0) * seg


@njit(cache=True)
def path_cost(flat, start, goal, boxes, tol, penalty, hit_cost):
    """(cost, length, length inside boxes, hits) of start -> waypoints(flat) -> goal."""
    k = flat.shape[0] // 3
    length = 0.0
    inside = 0.0
    hits = 0
    p = start.copy()
    q = np.empty(3)
    for i in range(k + 1):
        if i == k:
            q[:] = goal
        else:
            q[0] = flat[3 * i]
            q[1] = flat[3 * i + 1]
            q[2] = flat[3 * i + 2]
        length += math.sqrt((q[0] - p[0]) ** 2 + (q[1] - p[1]) ** 2 + (q[2] - p[2]) ** 2)
        for b in range(boxes.shape[0]):
            v = inside_length(p, q, boxes[b], tol)
            if v >= 0.0:
                inside += v
                hits += 1
        p[:] = q
    return length + penalty * inside + hit_cost * hits, length, inside, hits


def decode(flat: np.ndarray, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Flat candidate -> (K+2, 3) polyline with the exact start and goal."""
    return np.vstack([start, np.asarray(flat, dtype=np.float64).reshape(-1, 3), goal])


class MetaheuristicPlanner:
    """`ga`, `pso`, `gwo`, `woa`: a mealpy optimiser over K waypoints (module docstring)."""

    def __init__(self, name: str, waypoints: int | None = None):
        if name not in MODELS:
            raise ValueError(f"unknown metaheuristic {name!r}; known: {', '.join(MODELS)}")
        self.name = name
        self.waypoints = waypoints

    def solve(
        self,
        problem: Problem,
        seed: int,
        config: PlannerConfig | None = None,
        progress: Progress | None = None,
        cancel: Callable[[], bool] | None = None,
    ) -> object:
        import importlib

        from mealpy import FloatVar

        cfg = config or problem.scenario.planner
        ws = problem.scenario.workspace
        start, goal = problem.start, problem.goal
        boxes = np.ascontiguousarray(problem.checker.boxes, dtype=np.float64)
        tol = problem.checker.tol
        pop, epochs = max(cfg.ants, 5), cfg.iterations
        k = self.waypoints
        if k is None:
            k = max(MIN_WAYPOINTS, len(problem.scenario.obstacles) + 1)
        module, cls = MODELS[self.name]
        model = getattr(importlib.import_module(module), cls)(epoch=epochs, pop_size=pop)
        evals = [0]
        best = [math.inf]

        def objective(x: np.ndarray) -> float:
            if cancel is not None and cancel():
                raise Cancelled()
            c = path_cost(
                np.asarray(x, dtype=np.float64), start, goal, boxes, tol, PENALTY, HIT_COST
            )[0]
            evals[0] += 1
            best[0] = min(best[0], c)
            if progress is not None and evals[0] % pop == 0:
                progress(min(evals[0] // pop, epochs), epochs, best[0])
            return float(c)

        lb = list(ws.min) * k
        ub = list(ws.max) * k
        t0 = time.perf_counter()
        g = model.solve(
            {
                "obj_func": objective,
                "bounds": FloatVar(lb=lb, ub=ub),
                "minmax": "min",
                "log_to": None,
            },
            seed=seed,
        )
        pts = decode(g.solution, start, goal)
        path = smoothing.densify(pts, ws.resolution / 4)
        runtime = time.perf_counter() - t0
        conv = np.asarray(model.history.list_global_best_fit, dtype=np.float64)
        final = conv[-1] if conv.size else math.inf
        it_best = int(np.argmax(conv <= final + 1e-12)) + 1 if conv.size else 0
        cost, length, inside, hits = path_cost(
            np.asarray(g.solution, dtype=np.float64), start, goal, boxes, tol, PENALTY, HIT_COST
        )
        return finish(
            problem,
            self.name,
            seed,
            pts,
            path,
            runtime,
            it_best,
            conv,
            {
                "evaluations": evals[0],
                "waypoints_k": k,
                "inside_length_cm": round(float(inside) * 100, 6),
            },
        )
