"""core.taut: the edge-sequence solve against scipy, the taut path, the clearance objective."""

from __future__ import annotations

import dataclasses

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize

from core import planners, smoothing, taut
from core.collision import BoxChecker
from core.geometry import path_length, point_box_distance
from core.scenario import Box, PlannerConfig, Pose, Scenario, Workspace

CM = 0.01
coord = st.floats(-0.2, 0.2, allow_nan=False)
point = st.tuples(coord, coord, coord).map(np.array)


@settings(max_examples=60, deadline=None)
@given(start=point, goal=point, ends=st.lists(st.tuples(point, point), min_size=1, max_size=5))
def test_the_bend_solve_finds_the_optimum_scipy_finds(start, goal, ends):
    a = np.array([e[0] for e in ends])
    b = np.array([e[1] for e in ends])
    # The solve's domain: box edges (of positive length) and ends off every edge, as the taut
    # step gives it (ends lie outside the inflated boxes, edges are lifted outside them). A
    # zero-length edge through an end makes the length non-smooth there, outside that domain.
    assume(np.all(np.linalg.norm(b - a, axis=1) >= 1e-3))
    for p in (start, goal):
        u = np.clip(np.einsum("ij,ij->i", p - a, b - a) / np.einsum("ij,ij->i", b - a, b - a), 0, 1)
        assume(np.all(np.linalg.norm(a + u[:, None] * (b - a) - p, axis=1) >= 1e-3))
    t, pts = taut.optimise_bends(start, goal, a, b)
    ours = path_length(pts)

    def length(x):
        q = np.vstack([start, a + x[:, None] * (b - a), goal])
        return np.linalg.norm(np.diff(q, axis=0), axis=1).sum()

    ref = minimize(length, np.full(len(a), 0.5), method="L-BFGS-B", bounds=[(0, 1)] * len(a))
    assert np.all((t >= 0) & (t <= 1))
    assert np.allclose(pts[1:-1], a + t[:, None] * (b - a))
    # Convex: nothing scipy finds is shorter (beyond its own tolerance).
    assert ours <= ref.fun + 1e-7


def test_around_one_box_the_taut_path_bends_on_its_edge_and_is_clear():
    checker = BoxChecker(np.array([[0.0, -0.05, -0.05, 0.02, 0.05, 0.05]]))
    start, goal = np.array([-0.05, 0.0, 0.0]), np.array([0.07, 0.0, 0.0])
    # A clear detour far over the box's top face.
    detour = np.array([start, [-0.05, 0.0, 0.09], [0.07, 0.0, 0.09], goal])
    got = taut.pull_taut(detour, checker, 0.01)
    assert got.exact and checker.path_free(got.points)
    # The shortest way over: up to the top edge x=0 at z=0.05, along the top, down from x=0.02.
    best = 2 * np.hypot(0.05, 0.05) + 0.02
    assert best < got.length < best + 1e-5


def test_widening_keeps_the_corridor_and_its_margin():
    checker = BoxChecker(np.array([[0.0, -0.05, -0.05, 0.02, 0.05, 0.05]]))
    detour = np.array([[-0.05, 0.0, 0.0], [-0.05, 0.0, 0.09], [0.07, 0.0, 0.09], [0.07, 0.0, 0]])
    got = taut.pull_taut(detour, checker, 0.01)
    wide = taut.widen(got, checker, 0.005)
    assert wide is not None and checker.grown(0.005).path_free(wide.points)
    assert wide.length > got.length
    # Too wide: the grown box swallows an end.
    assert taut.widen(got, checker, 0.06) is None


def _scene(weight: float) -> Scenario:
    return Scenario(
        name="one-box",
        workspace=Workspace((0.0, 0.0, 0.0), (0.16, 0.16, 0.16), CM, 0.5 * CM),
        start=Pose((0.02, 0.08, 0.02)),
        goal=Pose((0.14, 0.08, 0.10)),
        obstacles=(Box("b", (0.06, 0.05, 0.0), (0.09, 0.11, 0.09)),),
        planner=PlannerConfig(clearance_weight=weight),
    )


def test_a_larger_clearance_weight_never_gives_less_clearance_and_never_a_shorter_path():
    raw = np.array([[0.06, 0.05, 0.0, 0.09, 0.11, 0.09]])
    seen = []
    for w in (0.0, 1.0, 3.0, 6.0):
        s = _scene(w)
        r = planners.get_planner("esaco").solve(planners.make_problem(s, arm=False), 1, s.planner)
        assert r.success
        clear = point_box_distance(smoothing.densify(r.path, 5e-5), raw).min()
        seen.append((r.path_length, clear))
    for (l0, c0), (l1, c1) in zip(seen, seen[1:]):
        assert l1 >= l0 - 1e-9 and c1 >= c0 - 1e-6
    assert seen[-1][1] > seen[0][1] + 1e-3  # the weight buys clearance at all


def test_the_paper_final_path_stays_reachable():
    s = _scene(0.0)
    p = planners.make_problem(s, arm=False)
    paper = planners.get_planner("esaco").solve(p, 1, dataclasses.replace(s.planner, final="paper"))
    ours = planners.get_planner("esaco").solve(p, 1, s.planner)
    assert paper.extra["final"] == "paper" and ours.extra["final"] == "taut"
    assert paper.success and ours.success
    # Same colony run (same waypoints); the taut final path is the shorter.
    assert np.array_equal(paper.waypoints, ours.waypoints)
    assert ours.path_length < paper.path_length


def test_within_1pct_is_the_first_iteration_within_one_percent_of_the_final_best():
    conv = np.array([np.inf, 30.0, 28.0, 27.2, 27.1, 27.0])
    assert planners.within_1pct(conv) == 4  # 27.2 <= 1.01 * 27.0 = 27.27
    assert planners.within_1pct(np.full(3, np.inf)) == 0


# The final path's small geometric steps are compiled; each must give what its numpy formula
# (the code they replaced, written out here) gives, bit for bit, so that no path changes.
grid_coord = st.sampled_from([-0.1, -0.05, 0.0, 0.02, 0.05, 0.1]) | coord
grid_point = st.tuples(grid_coord, grid_coord, grid_coord).map(np.array)
BOXES = np.array([[-0.05, -0.05, -0.05, 0.05, 0.05, 0.05], [0.06, -0.1, 0.0, 0.12, 0.0, 0.1]])


def _numpy_distances(p, a, b):
    d = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, d) / np.einsum("ij,ij->i", d, d), 0.0, 1.0)
    return np.linalg.norm(a + t[:, None] * d - p, axis=1)


@settings(max_examples=200, deadline=None)
@given(pts=st.lists(grid_point, min_size=2, max_size=12))
def test_the_compiled_side_signature_and_edge_distances_are_numpys(pts):
    pts = np.array(pts)
    lo, hi = BOXES[:, :3], BOXES[:, 3:]
    centre = 0.5 * (lo + hi)
    near = np.argmin(np.linalg.norm(pts[None, :, :] - centre[:, None, :], axis=2), axis=1)
    p = pts[near]
    want = ((p > hi).astype(np.int8) - (p < lo).astype(np.int8)).tobytes()
    assert taut.side_signature(pts, BOXES) == want
    edges = taut._edges_of(BOXES, taut.LIFT)
    for v in pts:
        # (bit for bit here; numpy's einsum may sum in another order on another CPU's SIMD)
        np.testing.assert_allclose(
            taut._point_segment_distance(v, edges.a, edges.b),
            _numpy_distances(v, edges.a, edges.b),
            rtol=1e-14,
            atol=1e-17,
        )


@settings(max_examples=200, deadline=None)
@given(p=grid_point, q=grid_point, box=st.sampled_from([0, 1]), skip=st.sets(st.integers(0, 30)))
def test_the_compiled_nearest_edge_is_numpys(p, q, box, skip):
    checker = BoxChecker(BOXES)
    edges = taut._edges_of(BOXES, taut.LIFT)
    ids = np.nonzero(edges.ids[:, 0] == box)[0]
    ids = ids[~np.isin(ids, list(skip))]
    samples = p + np.linspace(0.0, 1.0, 65)[:, None] * (q - p)
    lo, hi = checker.boxes[box, :3] - checker.tol, checker.boxes[box, 3:] + checker.tol
    inside = np.all((samples >= lo) & (samples <= hi), axis=1)
    if ids.size == 0:
        want = None
    else:
        x = samples[inside].mean(axis=0) if inside.any() else 0.5 * (p + q)
        want = int(ids[np.argmin(_numpy_distances(x, edges.a[ids], edges.b[ids]))])
    assert taut._nearest_edge(p, q, edges, checker, box, skip) == want


def test_the_corridors_signatures_on_the_lattice_are_those_read_from_the_grids_coordinates():
    """`ant_signatures` follows a path on the lattice's indices and reads its axes; the codes must
    be those of the grid's (N, 3) coordinates, cell by cell (the formula it replaced, here)."""
    s = Scenario(
        name="sig",
        workspace=Workspace((0.0, 0.0, 0.0), (0.1, 0.08, 0.06), 0.01, 0.0),
        start=Pose((0.0, 0.0, 0.0)),
        goal=Pose((0.1, 0.08, 0.06)),
        obstacles=(
            Box("a", (0.03, 0.02, 0.0), (0.05, 0.05, 0.04)),
            Box("b", (0.07, 0.0, 0.02), (0.09, 0.03, 0.06)),
        ),
        planner=PlannerConfig(),
    )
    problem = planners.make_problem(s, arm=False)
    grid = problem.grid
    rng = np.random.default_rng(5)
    ants, n = 40, grid.n_cells
    dirs = np.zeros((ants, n + 1), np.int8)
    moves = np.zeros(ants, np.int64)
    for k in range(ants):  # random walks of valid moves (some of none: no path)
        cur = problem.start_cell
        for i in range(int(rng.integers(0, 40))):
            ok = np.flatnonzero(grid.neighbors[cur] >= 0)
            d = int(rng.choice(ok))
            dirs[k, i] = d
            cur = grid.neighbors[cur, d]
            moves[k] = i + 1
    boxes = problem.checker.boxes
    got = taut.Corridors(grid, problem.start_cell, boxes)
    codes = taut.ant_signatures(*got.args, dirs, moves)
    for k in range(ants):
        if moves[k] == 0:
            assert codes[k] == 0
            continue
        cells = [problem.start_cell]
        for i in range(moves[k]):
            cells.append(grid.neighbors[cells[-1], dirs[k, i]])
        code = 1
        for b in range(boxes.shape[0]):
            centre = 0.5 * (boxes[b, :3] + boxes[b, 3:])
            dist = [sum((centre[a] - grid.coords[c, a]) ** 2 for a in range(3)) for c in cells]
            x = grid.coords[cells[int(np.argmin(dist))]]
            for a in range(3):
                code = code * 3 + (0 if x[a] < boxes[b, a] else 2 if x[a] > boxes[b, 3 + a] else 1)
        assert codes[k] == code, k
