"""Property tests on random scenes: paths connect start and goal, miss every inflated box, and the
grid optimum is never longer than a colony's grid path.

The scenes are random boxes in a small cell with no arm (`plan(..., arm=False)`): these are
properties of the planners and the exact checker; the arm stage has its own tests (tests/arm).
"""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from core import planners
from core.scenario import Box, PlannerConfig, Pose, Scenario, Workspace
from tests.independent import min_clearance_cm

CM = 0.01


@st.composite
def scenes(draw):
    size = draw(st.integers(6, 12))
    res = draw(st.sampled_from([1.0, 0.5])) if size <= 8 else 1.0
    clearance = draw(st.sampled_from([0.0, 0.25, 0.5]))
    boxes = []
    for i in range(draw(st.integers(0, 4))):
        lo = [draw(st.integers(0, size - 2)) + draw(st.sampled_from([0.0, 0.5])) for _ in range(3)]
        ext = [draw(st.integers(1, max(1, size // 2))) for _ in range(3)]
        hi = [min(size, a + e) for a, e in zip(lo, ext)]
        if any(h <= a for a, h in zip(lo, hi)):
            continue
        boxes.append(Box(f"b{i}", tuple(a * CM for a in lo), tuple(h * CM for h in hi)))

    def free_point():
        return tuple(draw(st.integers(0, size)) * CM for _ in range(3))

    start, goal = free_point(), free_point()
    return Scenario(
        name="random",
        workspace=Workspace((0.0, 0.0, 0.0), (size * CM,) * 3, res * CM, clearance * CM),
        start=Pose(start),
        goal=Pose(goal),
        obstacles=tuple(boxes),
        planner=PlannerConfig(ants=8, iterations=6),
    )


def ends_are_free(s: Scenario) -> bool:
    if s.start.position == s.goal.position:
        return False
    for b in s.obstacles:
        lo, hi = b.inflated(s.workspace.clearance)
        for p in (s.start.position, s.goal.position):
            if all(lo[a] - 1e-9 <= p[a] <= hi[a] + 1e-9 for a in range(3)):
                return False
    return True


@settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
@given(scenes(), st.sampled_from(["aco", "eaco", "esaco", "astar"]), st.integers(0, 2**16))
def test_every_successful_path_connects_start_to_goal_and_misses_every_inflated_box(
    s, algorithm, seed
):
    assume(ends_are_free(s))
    r = planners.plan(s, algorithm, seed=seed, arm=False)
    if not r.success:
        # A final path that touches a box is never produced (the grid's moves are checked
        # exactly, smoothing never adds a collision): the only failures are "no path" ones, and
        # where the grid optimum exists, only a colony's "no ant arrived" in its few iterations.
        assert r.message.startswith("no path"), r.message
        if algorithm != "astar" and planners.plan(s, "astar", arm=False).success:
            assert "no ant reached the goal" in r.message, r.message
        return
    assert np.allclose(r.path[0], s.start.position) and np.allclose(r.path[-1], s.goal.position)
    assert np.allclose(r.waypoints[0], s.start.position) and np.allclose(
        r.waypoints[-1], s.goal.position
    )
    boxes_cm = [(np.array(b.min) * 100, np.array(b.max) * 100) for b in s.obstacles]
    if boxes_cm:
        assert min_clearance_cm(r.path * 100, boxes_cm) > s.workspace.clearance * 100


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenes(), st.sampled_from(["aco", "eaco", "esaco"]), st.integers(0, 2**16))
def test_grid_optimum_is_never_longer_than_a_colony_grid_path(s, algorithm, seed):
    assume(ends_are_free(s))
    best = planners.plan(s, "astar", arm=False)
    r = planners.plan(s, algorithm, seed=seed, arm=False)
    assert r.success <= best.success  # a colony never finds a path where the grid has none
    if r.success:
        colony_grid = np.linalg.norm(np.diff(r.waypoints, axis=0), axis=1).sum()
        optimum = np.linalg.norm(np.diff(best.waypoints, axis=0), axis=1).sum()
        assert optimum <= colony_grid + 1e-12
