"""ESACO's final path against the exact shortest path, on random scenes of one or two boxes.

The reference is computed here by code of its own (it imports nothing of the planner's geometry):
a visibility graph on the start, the goal and points spaced along every edge of the inflated
boxes, searched with scipy's Dijkstra; the bends of the graph's shortest path are then slid along
their edges to the optimum with scipy's L-BFGS-B (for a fixed sequence of edges the length is a
convex function of the positions along them). Bends sit exactly on the closed boxes' edges, so
the reference is the infimum of the lengths of clear paths: a clear path can come as close to it
as it likes but never be shorter.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from core.planners import get_planner, make_problem
from core.scenario import Box, PlannerConfig, Pose, Scenario, Workspace
from tests.independent import min_clearance_cm

CM = 0.01
SAMPLES_PER_EDGE = 24
SCENES = 30


def _blocked(p: np.ndarray, q: np.ndarray, lo: np.ndarray, hi: np.ndarray, eps: float):
    """Segments p[i] -> q[i] that pass through the *open* box (lo, hi) shrunk by eps (so a
    segment along a face or through an edge, where the reference's bends lie, is not blocked)."""
    d = q - p
    t_in = np.zeros(len(p))
    t_out = np.ones(len(p))
    for a in range(3):
        lo_a, hi_a = lo[a] + eps, hi[a] - eps
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (lo_a - p[:, a]) / d[:, a]
            t2 = (hi_a - p[:, a]) / d[:, a]
        flat = np.abs(d[:, a]) < 1e-15
        inside = (p[:, a] > lo_a) & (p[:, a] < hi_a)
        t1 = np.where(flat, np.where(inside, -np.inf, np.inf), t1)
        t2 = np.where(flat, np.inf, t2)
        t_in = np.maximum(t_in, np.minimum(t1, t2))
        t_out = np.minimum(t_out, np.maximum(t1, t2))
    return t_in < t_out


def _edges(boxes) -> list[tuple[np.ndarray, np.ndarray]]:
    """Every box edge, less the parts inside another (open) box: the pieces a bend can lie on."""
    out = []
    for k, (lo, hi) in enumerate(boxes):
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        corners = [np.array([(lo, hi)[(c >> a) & 1][a] for a in range(3)]) for c in range(8)]
        for i in range(8):
            for a in range(3):
                j = i | (1 << a)
                if j == i:
                    continue
                p, q = corners[i], corners[j]
                # Parameters along the edge, fine enough to cut it where other boxes cover it.
                t = np.linspace(0.0, 1.0, 2001)
                x = p + t[:, None] * (q - p)
                covered = np.zeros(len(t), bool)
                for m, (lo2, hi2) in enumerate(boxes):
                    if m != k:
                        covered |= np.all((x > np.asarray(lo2)) & (x < np.asarray(hi2)), axis=1)
                free = np.flatnonzero(~covered)
                if free.size == 0:
                    continue
                runs = np.split(free, np.flatnonzero(np.diff(free) > 1) + 1)
                for r in runs:
                    out.append((x[r[0]], x[r[-1]]))
    return out


def shortest_path(start, goal, boxes) -> tuple[float, np.ndarray]:
    """The length of the shortest path from start to goal that does not enter the open boxes
    (a list of (lo, hi) arrays), and the path: visibility graph on sampled edge points, then
    bends slid. (inf, empty) when the goal cannot be reached."""
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    eps = 1e-12
    nodes = [start, goal]
    edge_of = [-1, -1]
    edges = []
    for a, b in _edges(boxes):
        edges.append((a, b))
        for s in np.linspace(0.0, 1.0, SAMPLES_PER_EDGE + 1):
            nodes.append(a + s * (b - a))
            edge_of.append(len(edges) - 1)
    nodes = np.array(nodes)
    n = len(nodes)
    i, j = np.triu_indices(n, 1)
    free = np.ones(len(i), bool)
    for lo, hi in boxes:
        free &= ~_blocked(nodes[i], nodes[j], np.asarray(lo, float), np.asarray(hi, float), eps)
    w = np.linalg.norm(nodes[i] - nodes[j], axis=1)
    keep = free & (w > 0)
    g = csr_matrix((w[keep], (i[keep], j[keep])), shape=(n, n))
    dist, pred = dijkstra(g, directed=False, indices=0, return_predecessors=True)
    if not math.isfinite(dist[1]):
        return math.inf, np.zeros((0, 3))
    chain = [1]
    while chain[-1] != 0:
        chain.append(int(pred[chain[-1]]))
    chain = chain[::-1][1:-1]
    seq = []
    for c in chain:
        if not seq or seq[-1] != edge_of[c]:
            seq.append(edge_of[c])
    if not seq:
        return float(dist[1]), np.vstack([start, goal])
    a = np.array([edges[e][0] for e in seq])
    d = np.array([edges[e][1] - edges[e][0] for e in seq])

    def length(t):
        pts = np.vstack([start, a + t[:, None] * d, goal])
        return np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()

    # Starting point: the graph's own bends (first bend per edge).
    t0 = []
    last = None
    for c in chain:
        e = edge_of[c]
        if e != last:
            ab = edges[e][1] - edges[e][0]
            t0.append(np.dot(nodes[c] - edges[e][0], ab) / np.dot(ab, ab))
            last = e
    res = minimize(
        length,
        np.array(t0),
        method="L-BFGS-B",
        bounds=[(0.0, 1.0)] * len(seq),
        options={"ftol": 1e-15, "gtol": 1e-12},
    )
    t = res.x
    pts = np.vstack([start, a + t[:, None] * d, goal])
    ok = True
    for lo, hi in boxes:
        ok &= not _blocked(
            pts[:-1], pts[1:], np.asarray(lo, float), np.asarray(hi, float), 1e-9
        ).any()
    if ok:
        return float(res.fun), pts
    return float(dist[1]), np.vstack([start, nodes[chain], goal])


def random_scene(rng: np.random.Generator) -> Scenario | None:
    """A 16 cm cell at 1 cm with one or two boxes standing across the start-goal segment (so the
    straight line is blocked), start and goal on opposite sides; None if the draw is unusable."""
    size, clearance = 16.0, 0.5
    start = np.array([rng.uniform(0.5, 3.0), rng.uniform(2.0, 14.0), rng.uniform(0.5, 6.0)])
    goal = np.array([rng.uniform(13.0, 15.5), rng.uniform(2.0, 14.0), rng.uniform(4.0, 15.0)])
    boxes = []
    for i in range(int(rng.integers(1, 3))):
        centre = start + rng.uniform(0.3, 0.7) * (goal - start) + rng.normal(0.0, 1.0, 3)
        half = rng.uniform(1.0, 3.5, 3)
        lo = np.clip(centre - half, 0.0, size)
        hi = np.clip(centre + half, 0.0, size)
        if np.any(hi - lo < 0.5):
            return None
        boxes.append(Box(f"b{i}", tuple(lo * CM), tuple(hi * CM)))
    for p in (start, goal):
        for b in boxes:
            lo, hi = np.array(b.min) / CM - clearance, np.array(b.max) / CM + clearance
            if np.all(p >= lo - 0.3) and np.all(p <= hi + 0.3):
                return None
    return Scenario(
        name="shortest-path",
        workspace=Workspace((0.0, 0.0, 0.0), (size * CM,) * 3, 1.0 * CM, clearance * CM),
        start=Pose(tuple(start * CM)),
        goal=Pose(tuple(goal * CM)),
        obstacles=tuple(boxes),
        planner=PlannerConfig(ants=30, iterations=50, seed=1),
    )


def test_esaco_final_path_is_within_half_a_percent_of_the_shortest_and_never_shorter():
    """The reference ignores the workspace's walls, so a scene whose optimum would leave the
    workspace counts against ESACO (whose path must stay inside, checked below), never for it."""
    rng = np.random.default_rng(20261216)
    ratios = []
    planner = get_planner("esaco")
    while len(ratios) < SCENES:
        scene = random_scene(rng)
        if scene is None:
            continue
        problem = make_problem(scene, arm=False)
        if not problem.grid.connected(problem.start_cell, problem.goal_cell):
            continue
        result = planner.solve(problem, 1, scene.planner)
        assert result.success, result.message
        inflated = [
            (
                np.array(b.min) - scene.workspace.clearance,
                np.array(b.max) + scene.workspace.clearance,
            )
            for b in scene.obstacles
        ]
        best, _ = shortest_path(problem.start, problem.goal, inflated)
        # Clear under the independent check (every point more than the clearance from the boxes).
        path_cm = result.path / CM
        boxes_cm = [(np.array(b.min) / CM, np.array(b.max) / CM) for b in scene.obstacles]
        assert min_clearance_cm(path_cm, boxes_cm) > scene.workspace.clearance / CM - 1e-9
        # Inside the workspace (boxes standing on its floor or walls have no free edge there).
        lo, hi = np.array(scene.workspace.min), np.array(scene.workspace.max)
        assert np.all(result.path >= lo - 1e-12) and np.all(result.path <= hi + 1e-12)
        # Never shorter than the infimum of clear paths.
        assert result.path_length >= best - 1e-9, (result.path_length, best, scene)
        ratios.append(result.path_length / best - 1.0)
    ratios = np.array(ratios)
    within = np.mean(ratios <= 0.005)
    assert within >= 0.9, f"only {within:.0%} within 0.5 %: excess {np.round(ratios * 100, 3)} %"


# ------------------------------------------------------------------------------------------
# The default planner (esaco-fast) against A* + taut and the exact optimum, on random scenes.

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**32 - 1))
def test_default_planner_is_clear_never_below_the_optimum_and_within_half_a_percent(seed):
    """On a random scene of one or two boxes, the default planner's path is clear (independent
    check), never shorter than the independent optimum (less its own sampling error, 1e-4) and
    within 0.5 % of it (the optimum ignores the walls: a scene whose optimum leaves the
    workspace is skipped)."""
    from hypothesis import assume

    from core.scenario import DEFAULT_ALGORITHM

    scene = random_scene(np.random.default_rng(seed))
    assume(scene is not None)
    problem = make_problem(scene, arm=False)
    assume(problem.grid.connected(problem.start_cell, problem.goal_cell))
    fast = get_planner(DEFAULT_ALGORITHM).solve(problem, 1, scene.planner)
    assert fast.success, fast.message
    path_cm = fast.path / CM
    boxes_cm = [(np.array(b.min) / CM, np.array(b.max) / CM) for b in scene.obstacles]
    assert min_clearance_cm(path_cm, boxes_cm) > scene.workspace.clearance / CM - 1e-9
    c = scene.workspace.clearance
    inflated = [(np.array(b.min) - c, np.array(b.max) + c) for b in scene.obstacles]
    best, pts = shortest_path(problem.start, problem.goal, inflated)
    lo, hi = np.array(scene.workspace.min), np.array(scene.workspace.max)
    assume(np.all(pts >= lo - 1e-12) and np.all(pts <= hi + 1e-12))  # the optimum stays inside
    assert fast.path_length >= best * (1 - 1e-4)
    assert fast.path_length <= 1.005 * best, (fast.path_length / best, scene)


def test_default_planner_mostly_within_a_tenth_of_a_percent_and_no_longer_than_astar_taut():
    """On 40 seeded random scenes: at least 90 % within 0.1 % of the optimum and at least 90 %
    no longer than A* + taut (measured on the first 300 seeds' 200 scenes: all but 2 and all but 1;
    those pass through the crease where two boxes overlap, docs/algorithm.md, "Known limits")."""
    from core.scenario import DEFAULT_ALGORITHM

    rng = np.random.default_rng(20261225)
    within, no_longer, n = 0, 0, 0
    while n < 40:
        scene = random_scene(rng)
        if scene is None:
            continue
        problem = make_problem(scene, arm=False)
        if not problem.grid.connected(problem.start_cell, problem.goal_cell):
            continue
        c = scene.workspace.clearance
        inflated = [(np.array(b.min) - c, np.array(b.max) + c) for b in scene.obstacles]
        best, pts = shortest_path(problem.start, problem.goal, inflated)
        lo, hi = np.array(scene.workspace.min), np.array(scene.workspace.max)
        if not (np.all(pts >= lo - 1e-12) and np.all(pts <= hi + 1e-12)):
            continue
        fast = get_planner(DEFAULT_ALGORITHM).solve(problem, 1, scene.planner)
        ref = get_planner("astar-taut").solve(problem, 1, scene.planner)
        assert fast.success and ref.success
        n += 1
        within += fast.path_length <= 1.001 * best
        no_longer += fast.path_length <= ref.path_length + 1e-9
    assert within >= 0.9 * n, f"{within}/{n} within 0.1 %"
    assert no_longer >= 0.9 * n, f"{no_longer}/{n} no longer than A* + taut"
