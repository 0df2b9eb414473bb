"""Start and goal in one grid cell, or nearer each other than a grid step: a direct path when the
segment is free, the same answer from every planner (core.planners.direct, in core.pipeline.run
before any planner)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core import pipeline
from core.registry import planner_names
from core.scenario import loads

TEXT = """
format = "esaco-scenario/1"
[workspace]
min = [0, 0, 0]
max = [25, 25, 25]
resolution = 1.0
clearance = 0.5
[start]
position = {start}
[goal]
position = {goal}
[[obstacles]]
name = "B1"
min = [3, 8, 0]
max = [7, 12, 8]
[arm]
preset = "{arm}"
"""

ALL = planner_names()  # the paper's four, the baselines and the OMPL peers


def _scene(start, goal, arm="none"):
    return loads(TEXT.format(start=list(start), goal=list(goal), arm=arm))


def _answers(s, algorithms):
    return {a: pipeline.run(s, a, seed=1, arm=s.arm.preset != "none").result for a in algorithms}


def test_start_and_goal_in_one_cell_every_planner_gives_the_segment():
    # The case of the report: aco, eaco and esaco said "no ant reached the goal".
    s = _scene([1.2, 10, 1], [1.3, 10, 1])
    answers = _answers(s, ALL)
    for name, r in answers.items():
        assert r.success, (name, r.message)
        np.testing.assert_array_equal(r.waypoints, np.array([s.start.position, s.goal.position]))
        assert r.path_length == pytest.approx(0.001, abs=1e-15)
        assert r.extra.get("direct") is True


def test_with_the_arm_the_direct_path_is_followed():
    s = _scene([1.2, 10, 1], [1.3, 10, 1], arm="paper-6dof")
    for name in ("aco", "esaco", "astar"):
        r = pipeline.run(s, name, seed=1, motion=False).result
        assert r.success, (name, r.message)
        assert r.extra.get("arm_collision_free") is True


@settings(max_examples=25, deadline=None)
@given(
    start=st.tuples(st.floats(12, 24), st.floats(0, 24), st.floats(0, 24)),
    offset=st.tuples(*[st.floats(-0.57, 0.57)] * 3),
)
def test_start_and_goal_nearer_than_a_step_give_one_answer_from_every_planner(start, offset):
    goal = tuple(min(25.0, max(0.0, a + d)) for a, d in zip(start, offset))
    if np.linalg.norm(np.subtract(goal, start)) == 0:
        return
    s = _scene(start, goal)
    answers = _answers(s, ("aco", "eaco", "esaco", "astar", "ga"))
    first = next(iter(answers.values()))
    assert first.success, first.message
    assert first.path_length == pytest.approx(np.linalg.norm(np.subtract(goal, start)) / 100)
    for name, r in answers.items():
        assert (r.success, r.message) == (first.success, first.message), name
        np.testing.assert_array_equal(r.waypoints, first.waypoints)
