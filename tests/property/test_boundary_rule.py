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


@settings(max_examples=300, deadline=None)
@given(
    pts=st.lists(
        st.tuples(*[st.sampled_from([0.3, 0.45, 0.6, 0.2, 0.7]) | st.floats(0.0, 1.0)] * 3),
        min_size=2,
        max_size=6,
    ),
    ulps=st.integers(-2, 2),
)
def test_the_compiled_first_pass_of_first_collision_agrees_with_the_slab_test_in_numpy(pts, ulps):
    """`BoxChecker.first_collision` asks the compiled polyline test first where the kernels are
    loaded (a planning process) and numpy's slab test otherwise (`esaco check`): the two must
    find the same thing on every path, segments grazing a face or an edge among them."""
    from core import geometry, geometry_jit  # noqa: F401 - the compiled pass is on from here

    boxes = np.array([[0.3, 0.3, 0.3, 0.6, 0.6, 0.6], [0.65, 0.1, 0.0, 0.8, 0.25, 0.5]])
    checker = BoxChecker(boxes)
    p = np.array([[_nudge(v, ulps) for v in q] for q in pts], dtype=np.float64)
    numpy_free = bool(geometry.segments_free_np(p[:-1], p[1:], boxes, checker.tol).all())
    hit = checker.first_collision(p)
    assert (hit is None) == numpy_free
    if hit is not None:  # the segment is the first that numpy's test finds
        ok = geometry.segments_free_np(p[:-1], p[1:], boxes, checker.tol)
        assert hit[0] == int(np.argmin(ok))
