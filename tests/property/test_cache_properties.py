"""Property tests of the cache keys (core.cache): two scenes that differ in anything a grid, an
arm mask or the tool boxes are computed from never share a key, and a cached run gives the same
answer as an uncached one on random scenes (in one process and from the files on disk)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from core import planners
from core.arm import mask
from core.arm.pipeline import arm_of
from core.arm.preset import PRESET_DIR
from core.arm.scene import scene_of
from core.grid import NoPathError
from core.scenario import ArmConfig, Box, Part, PlannerConfig, Pose, Scenario, Workspace

CM = 0.01
SETTINGS = settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


@st.composite
def scenes(draw, size_cm=25.0):
    res = draw(st.sampled_from([2.5, 5.0]))
    clearance = draw(st.sampled_from([0.0, 0.5, 1.0, 2.0]))
    boxes = []
    for i in range(draw(st.integers(0, 3))):
        lo = [draw(st.integers(0, 20)) * 1.0 for _ in range(3)]
        hi = [a + draw(st.integers(1, 8)) for a in lo]
        boxes.append(Box(f"b{i}", tuple(a * CM for a in lo), tuple(h * CM for h in hi)))
    rpy = draw(st.sampled_from([None, (math.pi, 0.0, math.pi / 2), (math.pi, 0.0, 0.0)]))
    return Scenario(
        name="random",
        workspace=Workspace((0.0, 0.0, 0.0), (size_cm * CM,) * 3, res * CM, clearance * CM),
        start=Pose((1 * CM, 10 * CM, 1 * CM), rpy),
        goal=Pose((21 * CM, 8 * CM, 12 * CM), rpy),
        obstacles=tuple(boxes),
        planner=PlannerConfig(ants=4, iterations=2),
    )


def _ws(s: Scenario, **kw) -> Scenario:
    return replace(s, workspace=replace(s.workspace, **kw))


def _nudge(v: tuple, axis: int, d: float) -> tuple:
    return tuple(c + d if a == axis else c for a, c in enumerate(v))


@st.composite
def value_changes(draw, s: Scenario, arm_file: Path):
    """(what, changed scene, whether only the arm's cells can see the change)."""
    d = draw(st.sampled_from([1e-9, 0.003, -0.004, 0.01]))
    axis = draw(st.integers(0, 2))
    kinds = ["ws.min", "ws.max", "resolution", "clearance", "origin", "add box", "arm file"]
    kinds += ["orientation", "ends when turning"]
    if s.obstacles:
        kinds += ["box min", "box max", "box name", "drop box"]
    kind = draw(st.sampled_from(kinds))
    ws = s.workspace
    if kind == "ws.min":
        return kind, _ws(s, min=_nudge(ws.min, axis, -abs(d))), False
    if kind == "ws.max":
        return kind, _ws(s, max=_nudge(ws.max, axis, abs(d))), False
    if kind == "resolution":
        return kind, _ws(s, resolution=ws.resolution * (1 + abs(d))), False
    if kind == "clearance":
        return kind, _ws(s, clearance=ws.clearance + abs(d)), False
    if kind == "origin":
        base = ws.origin_in_base or (0.2, -0.15, 0.0)
        return kind, _ws(s, origin_in_base=_nudge(base, axis, d)), True
    if kind == "add box":
        extra = Box("extra", (0.1, 0.1, 0.1), (0.12, 0.12, 0.12))
        return kind, replace(s, obstacles=s.obstacles + (extra,)), False
    if kind == "arm file":
        return kind, replace(s, arm=ArmConfig(str(arm_file))), True
    if kind == "orientation":
        rpy = s.start.orientation_rpy or (math.pi, 0.0, math.pi / 2)
        rpy = _nudge(rpy, axis, d)
        return kind, replace(s, start=replace(s.start, orientation_rpy=rpy),
                             goal=replace(s.goal, orientation_rpy=rpy)), True  # fmt: skip
    if kind == "ends when turning":
        turned = replace(s, goal=replace(s.goal, orientation_rpy=(math.pi, 0.0, 0.3)))
        moved = replace(turned, start=replace(turned.start, position=(0.02, 0.1, 0.01)))
        return kind, (turned, moved), True
    i = draw(st.integers(0, len(s.obstacles) - 1))
    b = s.obstacles[i]
    if kind == "box min":
        nb = replace(b, min=_nudge(b.min, axis, -abs(d)))
    elif kind == "box max":
        nb = replace(b, max=_nudge(b.max, axis, abs(d)))
    elif kind == "box name":
        nb = replace(b, name=b.name + "'")
    else:
        return kind, replace(s, obstacles=s.obstacles[:i] + s.obstacles[i + 1 :]), False
    return kind, replace(s, obstacles=s.obstacles[:i] + (nb,) + s.obstacles[i + 1 :]), False


@pytest.fixture(scope="module")
def arm_file(tmp_path_factory) -> Path:
    """The paper's arm with one number changed (the working radius)."""
    text = (PRESET_DIR / "paper-6dof.toml").read_text()
    lines = text.splitlines()
    for n, line in enumerate(lines):
        if line.strip().startswith("working_radius"):
            k, v = line.split("=", 1)
            lines[n] = f"{k}= {float(v.split('#')[0]) * 0.999!r}"
            break
    else:
        raise AssertionError("no working_radius in the preset")
    for n, line in enumerate(lines):  # a relative actuator profile must still resolve from tmp
        if line.strip().startswith("actuators"):
            rel = line.split("=", 1)[1].split("#")[0].strip().strip('"')
            lines[n] = f'actuators = "{(PRESET_DIR / rel).resolve()}"'
    p = tmp_path_factory.mktemp("arm") / "paper-6dof-variant.toml"
    p.write_text("\n".join(lines) + "\n")
    return p


def _keys(s: Scenario) -> tuple[str, str]:
    return planners._grid_key(s, None), planners._grid_key(s, scene_of(s))


@SETTINGS
@given(data=st.data(), s=scenes())
def test_scenes_that_differ_in_a_value_changing_field_never_share_a_key(data, s, arm_file):
    kind, changed, arm_only = data.draw(value_changes(s, arm_file))
    if kind == "ends when turning":  # positions matter once the orientation turns on the way
        s, changed = changed
    plain, with_arm = _keys(s)
    plain2, with_arm2 = _keys(changed)
    assert with_arm != with_arm2, kind
    if not arm_only:
        assert plain != plain2, kind
    # the mask's own key sees it too (its lattice and free cells are its inputs as well)
    arm, arm2 = arm_of(s), arm_of(changed)
    coords, free = np.zeros((1, 3)), np.ones(1, bool)
    assert mask._key(scene_of(s, arm), coords, free) != mask._key(
        scene_of(changed, arm2), coords, free
    ), kind


@SETTINGS
@given(s=scenes(), name=st.text(min_size=1, max_size=5), seed=st.integers(0, 2**63 - 1))
def test_what_cannot_change_a_grid_keeps_its_key(s, name, seed):
    # The name, the planner's parameters and the carried part reuse the grid (the app relies on
    # it: changing the ants does not rebuild the arm's cells).
    other = replace(s, name=name, planner=replace(s.planner, ants=7, seed=seed),
                    part=Part(0.03, 0.5))  # fmt: skip
    assert _keys(s) == _keys(other)


def test_every_scenario_field_is_keyed_or_named_as_irrelevant():
    # A field added to the scenario later is part of the key unless it is named in NOT_GEOMETRY.
    from core import cache

    names = {f.name for f in dataclasses.fields(Scenario)}
    keyed = set(cache.scene_inputs(_SAMPLE).keys())
    assert names <= keyed | cache.NOT_GEOMETRY
    assert names - cache.NOT_GEOMETRY <= keyed


_SAMPLE = Scenario(
    name="s",
    workspace=Workspace((0.0, 0.0, 0.0), (0.1, 0.1, 0.1), 0.01, 0.0),
    start=Pose((0.0, 0.0, 0.0)),
    goal=Pose((0.1, 0.1, 0.1)),
    obstacles=(),
)


def _answer(s: Scenario):
    try:
        p = planners.make_problem(s, warm=False)
    except NoPathError as e:
        return ("no path", str(e))
    r = planners.GridOptimumPlanner().solve(p, 0)
    return (r.success, r.message, r.waypoints.round(12).tolist(), int(p.grid.free.sum()))


@settings(max_examples=15, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])  # fmt: skip
@given(data=st.data(), s=scenes())
def test_cached_and_uncached_runs_give_the_same_answer(data, s, arm_file, tmp_path_factory,
                                                       monkeypatch):  # fmt: skip
    kind, changed, _ = data.draw(value_changes(s, arm_file))
    if kind == "ends when turning":
        s, changed = changed
    shared = tmp_path_factory.mktemp("shared")
    monkeypatch.setenv("ESACO_CACHE", str(shared))
    planners._GRIDS.clear()
    mask._MEMORY.clear()
    warm_first, warm_second = _answer(s), _answer(changed)
    planners._GRIDS.clear()
    mask._MEMORY.clear()
    from_disk = _answer(changed)  # a new process: only the files are left
    fresh = []
    for x in (s, changed):
        monkeypatch.setenv("ESACO_CACHE", str(tmp_path_factory.mktemp("fresh")))
        planners._GRIDS.clear()
        mask._MEMORY.clear()
        fresh.append(_answer(x))
    assert warm_first == fresh[0]
    assert warm_second == fresh[1], kind
    assert from_disk == fresh[1], kind
