"""The boundary rule, exact: the scenario's start/goal validation and the grid's free cells use one
predicate (core.collision.touching: the closed inflated box grown by TOUCH_TOL), so a point on or
a hair inside the clearance is refused at validation (exit 2) exactly when the grid would not
take it, and a start exactly on the inflated boundary never reaches the planner."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from core.collision import BoxChecker
from core.scenario import ScenarioError, loads

TEXT = """
format = "esaco-scenario/1"
units = "m"
[workspace]
min = [0, 0, 0]
max = [1, 1, 1]
resolution = 0.05
clearance = {clearance!r}
[start]
position = [{x!r}, {y!r}, {z!r}]
[goal]
position = [0.95, 0.95, 0.95]
[[obstacles]]
name = "B"
min = [{lo!r}, 0.3, 0.3]
max = [0.6, 0.6, 0.6]
[arm]
preset = "none"
"""


def _nudge(v: float, ulps: int) -> float:
    for _ in range(abs(ulps)):
        v = math.nextafter(v, math.inf if ulps > 0 else -math.inf)
    return v


@settings(max_examples=300, deadline=None)
@given(
    lo=st.floats(0.3, 0.5),
    clearance=st.floats(0.0, 0.05),
    ulps=st.integers(-3, 3),
    tol_steps=st.sampled_from([-2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 2.0]),
    y=st.floats(0.3, 0.6),
)
def test_validation_refuses_a_start_exactly_when_the_grid_would_not_take_it(
    lo, clearance, ulps, tol_steps, y
):
    checker_tol = BoxChecker(np.zeros((0, 6))).tol
    # a start on the face x = lo - clearance, moved by a few ulps and multiples of the tolerance
    x = _nudge(lo - clearance - tol_steps * checker_tol, ulps)
    text = TEXT.format(clearance=clearance, x=x, y=y, z=0.45, lo=lo)
    try:
        s = loads(text)
        refused = False
    except ScenarioError as e:
        assert all(i.key == "start.position" for i in e.issues), e.lines()
        refused = True
    grid_free = bool(
        BoxChecker.for_scenario(
            loads(TEXT.format(clearance=clearance, x=0.9, y=0.9, z=0.9, lo=lo))
        ).points_free(np.array([[x, y, 0.45]]))[0]
    )
    assert refused == (not grid_free)
    if not refused:
        assert s.start.position[0] == x


def test_a_start_exactly_on_the_inflated_boundary_exits_2(tmp_path, capsys):
    from esaco_tui.cli import main

    p = tmp_path / "s.toml"
    p.write_text(TEXT.format(clearance=0.05, x=0.25, y=0.45, z=0.45, lo=0.3))
    assert main(["plan", str(p)]) == 2
    err = capsys.readouterr().err
    assert "start.position" in err and "within the clearance of obstacle B" in err
