"""Beta and the grid spacing (`beta_scale`, core.planners.effective_beta): the paper's beta on
its 1 cm grid and coarser, beta x 1 cm / h below it for the goal heuristic, never past the cap
that keeps eta^beta finite; the paper's literal heuristic and `beta_scale = "none"` keep the
file's beta. Real grids and real runs."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core import planners
from core import scenario as sc
from core.scenario import PlannerConfig

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenarios" / "paper-3-obstacles.toml"


def at(s, cm: float, **planner):
    ws = dataclasses.replace(s.workspace, resolution=cm * 0.01)
    return dataclasses.replace(s, workspace=ws, planner=dataclasses.replace(s.planner, **planner))


@pytest.mark.parametrize(
    "cm, cfg, want",
    [
        (1.0, PlannerConfig(), 3.0),  # the paper's grid: the paper's beta
        (2.0, PlannerConfig(), 3.0),  # coarser: never weaker
        (0.5, PlannerConfig(), 6.0),
        (0.25, PlannerConfig(), 12.0),
        (0.25, PlannerConfig(beta=1.5), 6.0),
        (0.25, PlannerConfig(beta_scale="none"), 3.0),
        (0.25, PlannerConfig(heuristic="paper"), 3.0),  # 1/d_ij: a ratio of move lengths
        (0.01, PlannerConfig(), planners.MAX_SCALED_BETA),
        (0.01, PlannerConfig(beta=0.0), 0.0),  # no heuristic stays no heuristic
    ],
)
def test_the_exponent_for_a_spacing(cm, cfg, want):
    assert planners.effective_beta(cfg, cm * 0.01) == pytest.approx(want)


@settings(max_examples=60, deadline=None)
@given(
    spacing=st.floats(1e-7, 0.1),
    beta=st.floats(0.0, sc.MAX_EXPONENT),
    span=st.floats(1e-3, 1e3),
)
def test_eta_to_the_scaled_beta_stays_finite_and_positive(spacing, beta, span):
    b = planners.effective_beta(PlannerConfig(beta=beta), spacing)
    assert beta <= b <= max(beta, planners.MAX_SCALED_BETA)
    # the largest eta is the goal cell's clamp, 1 / (1e-3 h); the smallest, 1 / (the diagonal)
    hi = (1.0 / (1e-3 * spacing)) ** b
    lo = (1.0 / max(span, spacing)) ** b
    assert math.isfinite(hi) and lo > 0.0


def test_at_the_papers_spacing_both_settings_plan_the_same_path():
    s = sc.load(PAPER)
    assert s.workspace.resolution == pytest.approx(0.01)
    runs = []
    for scale in ("grid", "none"):
        t = at(s, 1.0, beta_scale=scale)
        problem = planners.make_problem(t, arm=False)
        runs.append(planners.get_planner("esaco").solve(problem, 4, t.planner))
    a, b = runs
    assert a.success and b.success
    assert np.array_equal(a.path, b.path) and a.path_length == b.path_length


def test_a_finer_grid_walks_with_the_scaled_table_and_its_path_is_collision_free():
    s = at(sc.load(PAPER), 0.5)
    problem = planners.make_problem(s, arm=False)
    r = planners.get_planner("esaco").solve(problem, 2, s.planner)
    assert r.success
    assert all(problem.checker.segment_free(p, q) for p, q in zip(r.path[:-1], r.path[1:]))
    kept = problem.grid.__dict__["_heuristic"]  # the tables this grid's runs used
    assert (problem.goal_cell, "goal", (6.0).hex()) in kept
    assert (problem.goal_cell, "goal", (3.0).hex()) not in kept
    plain = at(sc.load(PAPER), 0.5, beta_scale="none")
    r2 = planners.get_planner("esaco").solve(
        planners.make_problem(plain, arm=False), 2, plain.planner
    )
    assert (problem.goal_cell, "goal", (3.0).hex()) in kept  # same grid (cached), its own key
    assert r2.success


def test_a_wrong_beta_scale_is_named_and_a_right_one_round_trips(tmp_path):
    text = PAPER.read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("[planner]\n", '[planner]\nbeta_scale = "sometimes"\n'))
    with pytest.raises(sc.ScenarioError) as e:
        sc.load(bad)
    msg = str(e.value)
    assert "planner.beta_scale" in msg and "sometimes" in msg and str(bad) in msg
    good = tmp_path / "good.toml"
    good.write_text(text.replace("[planner]\n", '[planner]\nbeta_scale = "none"\n'))
    s = sc.load(good)
    assert s.planner.beta_scale == "none"
    sc.save(s, tmp_path / "again.toml")
    assert sc.load(tmp_path / "again.toml") == s
