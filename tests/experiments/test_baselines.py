"""The metaheuristic baselines and the OMPL peers behind the planner interface."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from core import planners, scenario
from core.experiments import bench, metaheuristics
from core.experiments.ompl_peers import OmplPlanner
from tests.independent import min_clearance_cm

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenarios" / "paper-3-obstacles.toml"
WALL = """\
format = "esaco-scenario/1"
name = "wall"
[workspace]
min = [0, 0, 0]
max = [10, 10, 10]
resolution = 1.0
clearance = 0.5
[start]
position = [1, 5, 5]
[goal]
position = [9, 5, 5]
[[obstacles]]
name = "W"
min = [4, 0, 0]
max = [6, 10, 10]
"""
SHORTEST_CONTINUOUS_CM = 26.9  # the shortest continuous path on the paper scene is about 26.97 cm


@pytest.fixture(scope="module")
def problem():
    return planners.make_problem(scenario.load(PAPER))


def test_every_baseline_and_peer_is_registered_by_name():
    for name in ("ga", "pso", "gwo", "woa", "ompl-rrtconnect", "ompl-rrtstar", "ompl-bitstar"):
        assert name in planners.PLANNERS
    assert type(planners.get_planner("gwo")).__name__ == "MetaheuristicPlanner"


def test_inside_length_is_the_exact_chord_through_a_box():
    box = np.array([0.0, 0.0, 0.0, 1.0, 1.0, 1.0])
    inside = metaheuristics.inside_length
    assert inside(np.array([-1.0, 0.5, 0.5]), np.array([2.0, 0.5, 0.5]), box, 0.0) == 1.0
    diag = inside(np.array([-1.0, -1.0, 0.5]), np.array([2.0, 2.0, 0.5]), box, 0.0)
    assert math.isclose(diag, math.sqrt(2), rel_tol=1e-12)
    assert inside(np.array([-1.0, 2.0, 0.5]), np.array([2.0, 2.0, 0.5]), box, 0.0) < 0
    # A segment ending inside the box counts only its part inside.
    assert math.isclose(
        inside(np.array([-1.0, 0.5, 0.5]), np.array([0.25, 0.5, 0.5]), box, 0.0), 0.25
    )


def test_path_cost_adds_the_penalty_only_for_length_inside_boxes():
    boxes = np.array([[0.4, -1.0, -1.0, 0.6, 1.0, 1.0]])
    s, g = np.zeros(3), np.array([1.0, 0.0, 0.0])
    cost, length, inside, hits = metaheuristics.path_cost(
        np.array([0.5, 0.0, 0.0]), s, g, boxes, 0.0, 100.0, 1.0
    )
    assert math.isclose(length, 1.0) and math.isclose(inside, 0.2) and hits == 2
    assert math.isclose(cost, 1.0 + 100 * 0.2 + 2)
    free = metaheuristics.path_cost(np.array([0.5, 2.0, 0.0]), s, g, boxes, 0.0, 100.0, 1.0)
    assert free[2] == 0.0 and free[3] == 0 and math.isclose(free[0], free[1])


def test_a_baseline_whose_path_collides_is_not_a_success():
    # A wall across the whole workspace: every path crosses it, so no run may be a success.
    s = scenario.loads(WALL, "wall.toml").with_planner(ants=10, iterations=10)
    problem = planners.make_problem(s)
    for name in ("ga", "pso"):
        r = planners.get_planner(name).solve(problem, 1, s.planner)
        assert not r.success and not r.collision_free and "touches obstacle" in r.message


@pytest.mark.parametrize("name", ["ga", "pso", "gwo", "woa"])
def test_a_metaheuristic_finds_a_free_path_on_the_paper_scene_reproducibly(problem, name):
    cfg = problem.scenario.planner
    a = planners.get_planner(name).solve(problem, 3, cfg)
    b = planners.get_planner(name).solve(problem, 3, cfg)
    assert a.path_length == b.path_length and np.array_equal(a.path, b.path)
    if a.success:
        boxes = [(o.min, o.max) for o in problem.scenario.obstacles]
        clear = min_clearance_cm(
            a.path * 100, [(np.array(lo) * 100, np.array(hi) * 100) for lo, hi in boxes]
        )
        assert clear > problem.scenario.workspace.clearance * 100
        assert a.path_length * 100 > SHORTEST_CONTINUOUS_CM
    assert a.convergence.size == cfg.iterations
    assert 1 <= a.iterations_to_best <= cfg.iterations


def test_ompl_planners_find_exactly_checked_paths_and_rrtconnect_repeats_its_seed(problem):
    first = OmplPlanner("ompl-rrtconnect", 0.5).solve(problem, 4)
    again = OmplPlanner("ompl-rrtconnect", 0.5).solve(problem, 4)  # a fresh subprocess
    assert first.success and again.success
    assert first.path_length == again.path_length
    star = OmplPlanner("ompl-bitstar", 0.3).solve(problem, 4)
    for r in (first, star):
        assert problem.checker.path_free(r.path)
        assert r.path_length * 100 > SHORTEST_CONTINUOUS_CM


def test_bad_ompl_names_and_budgets_are_refused():
    with pytest.raises(ValueError, match="unknown OMPL planner"):
        OmplPlanner("ompl-prm")
    with pytest.raises(ValueError, match="budget"):
        OmplPlanner("ompl-rrtstar", 0)


def test_esaco_plan_runs_a_baseline_by_name_with_the_contract_keys():
    proc = subprocess.run(
        [sys.executable, "-m", "esaco_tui.cli", "plan", str(PAPER), "-a", "gwo", "--json"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
    )
    assert proc.returncode in (0, 1), proc.stderr
    d = json.loads(proc.stdout.splitlines()[0])
    assert d["algorithm"] == "gwo" and len(d["convergence_cm"]) == 50
    assert d["success"] == (proc.returncode == 0)


def test_table8_em_and_ef_follow_eqs_20_and_21():
    s = scenario.load(PAPER)
    cfg = bench.BenchConfig([s, s.__class__(**{**s.__dict__, "name": "other"})], runs=2)
    recs = []
    for alg, group, lengths in (("ga", "table8", (40.0, 60.0)), ("esaco", "scenes", (30.0, 30.0))):
        for i, L in enumerate(lengths, 1):
            recs.append(
                dict(
                    group=group,
                    scene="other",
                    algorithm=alg,
                    heuristic="goal" if alg == "esaco" else "",
                    seed=i,
                    run=i,
                    success=True,
                    collision_free=True,
                    length_cm=L,
                    runtime_s=2.0,
                    iterations_to_best=10,
                    iterations=50,
                    energy_j=None,
                    budget_s=None,
                    param="",
                    value=math.nan,
                )
            )
    t8 = {t.name: t for t in bench.make_tables(cfg, recs)}["table8_em_ef"]
    rows = {r[1]: dict(zip(t8.header, r)) for r in t8.rows}
    assert rows["GA"]["L_min/cm"] == 30.0
    assert math.isclose(rows["GA"]["Em"], (50.0 - 30.0) / 50.0)
    assert math.isclose(rows["GA"]["Ef"], 10 * 2.0 / 50)
    assert rows["ESACO"]["Em"] == 0.0


def test_importing_the_planners_and_the_cli_loads_no_bench_library():
    code = (
        "import sys, core.planners, esaco_tui.cli; "
        "heavy = [m for m in ('mealpy', 'ompl', 'matplotlib', 'distributed', 'dask') "
        "if m in sys.modules]; print(heavy)"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"
