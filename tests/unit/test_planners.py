"""Planners on the paper's scene and on hand-made edge cases."""

from __future__ import annotations

import statistics
from pathlib import Path

import numpy as np
import pytest

from core import planners
from core import scenario as sc
from tests.independent import min_clearance_cm

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenarios" / "paper-3-obstacles.toml"


@pytest.fixture(scope="module")
def paper():
    return sc.load(PAPER)


def raw_boxes_cm(s):
    return [(np.array(b.min) * 100, np.array(b.max) * 100) for b in s.obstacles]


def test_grid_optimum_on_the_paper_scene_is_30_02_cm(paper):
    r = planners.plan(paper, "astar", arm=False)  # the gripper point alone (no arm model)
    assert r.success
    assert r.path_length * 100 == pytest.approx(30.02, abs=0.005)


@pytest.mark.parametrize("algorithm", ["aco", "eaco", "esaco", "astar"])
def test_the_same_seed_gives_the_same_path_bit_for_bit(paper, algorithm):
    a = planners.plan(paper, algorithm, seed=7)
    b = planners.plan(paper, algorithm, seed=7)
    assert a.waypoints.tobytes() == b.waypoints.tobytes()
    assert a.path.tobytes() == b.path.tobytes()
    assert a.convergence.tobytes() == b.convergence.tobytes()


def test_different_seeds_explore_differently(paper):
    paths = {planners.plan(paper, "aco", seed=s).waypoints.tobytes() for s in range(4)}
    assert len(paths) > 1


def test_esaco_fifteen_runs_all_succeed_clear_and_short(paper):
    results = [planners.plan(paper, "esaco", seed=s) for s in range(1, 16)]
    assert all(r.success and r.collision_free for r in results)
    for r in results:
        assert np.allclose(r.path[0], paper.start.position) and np.allclose(
            r.path[-1], paper.goal.position
        )
        assert min_clearance_cm(r.path * 100, raw_boxes_cm(paper)) > 0.5
    assert statistics.median(r.path_length * 100 for r in results) <= 28.5


def test_esaco_is_shorter_than_aco_and_eaco(paper):
    med = {
        a: statistics.median(planners.plan(paper, a, seed=s).path_length for s in range(1, 6))
        for a in ("aco", "eaco", "esaco")
    }
    assert med["esaco"] < med["aco"] and med["esaco"] < med["eaco"]


@pytest.mark.parametrize("algorithm", ["aco", "eaco", "esaco"])
def test_colony_grid_path_is_never_shorter_than_the_grid_optimum(paper, algorithm):
    """On the same grid (the arm's allowed cells) a colony's grid path is never shorter than the
    grid optimum; ACO's and EACO's final path is that grid path, ESACO's final path is its
    smoothing (never longer than its grid path: shortcuts and corner rounding only shorten)."""
    best = planners.plan(paper, "astar")
    assert best.success, best.message
    optimum = np.linalg.norm(np.diff(best.waypoints, axis=0), axis=1).sum()
    for seed in range(3):
        r = planners.plan(paper, algorithm, seed=seed)
        assert r.success, (seed, r.message)
        grid_len = np.linalg.norm(np.diff(r.waypoints, axis=0), axis=1).sum()
        assert grid_len >= optimum - 1e-12
        if algorithm == "esaco":
            assert r.path_length <= grid_len + 1e-9
        else:
            assert r.path_length == pytest.approx(grid_len)


def test_paper_heuristic_also_plans(paper):
    s = paper.with_planner(heuristic="paper", iterations=10)
    r = planners.plan(s, "aco", seed=1)
    assert r.success and r.collision_free


def test_dead_ends_die_option_still_finds_a_clear_path(paper):
    """With `dead_end = "die"` ants that get stuck are dropped; on the paper scene enough still
    arrive: a clear path, checked independently (tests/independent.py)."""
    r = planners.plan(paper.with_planner(dead_end="die", iterations=10), "eaco", seed=3, arm=False)
    assert r.success and r.collision_free, r.message
    assert r.extra["ants_arrived"] > 0
    assert min_clearance_cm(r.path * 100, raw_boxes_cm(paper)) > 0.5


WALLED = """\
format = "esaco-scenario/1"
name = "walled"
[workspace]
min = [0, 0, 0]
max = [12, 12, 12]
resolution = 1.0
clearance = 0.5
[start]
position = [1, 1, 1]
[goal]
position = [8, 8, 8]
[[obstacles]]
name = "floor"
min = [5, 5, 5]
max = [11, 11, 6]
[[obstacles]]
name = "roof"
min = [5, 5, 10]
max = [11, 11, 11]
[[obstacles]]
name = "west"
min = [5, 5, 6]
max = [6, 11, 10]
[[obstacles]]
name = "east"
min = [10, 5, 6]
max = [11, 11, 10]
[[obstacles]]
name = "south"
min = [6, 5, 6]
max = [10, 6, 10]
[[obstacles]]
name = "north"
min = [6, 10, 6]
max = [10, 11, 10]
"""


@pytest.mark.parametrize("algorithm", ["aco", "eaco", "esaco", "astar"])
def test_goal_walled_in_on_all_sides_is_no_path(algorithm):
    s = sc.loads(WALLED, "walled.toml")
    r = planners.plan(s, algorithm)
    assert not r.success
    assert r.message.startswith("no path")


def test_progress_is_reported_and_cancel_stops_the_run(paper):
    seen = []
    planners.plan(
        paper.with_planner(iterations=5), "esaco", progress=lambda i, n, b: seen.append((i, n))
    )
    assert seen == [(i, 5) for i in range(1, 6)]
    calls = []

    def cancel():
        calls.append(1)
        return len(calls) > 2

    with pytest.raises(planners.Cancelled):
        planners.plan(paper, "esaco", cancel=cancel)


def test_budgeted_colony_is_never_longer_than_the_default_first_answer():
    """`[planner] budget_s`: the anytime colony returns a verified path no longer than the
    default planner's answer, stops within the budget's iteration, and reports it."""
    from pathlib import Path

    from core import scenario as sc
    from core.planners import get_planner, make_problem

    root = Path(__file__).resolve().parents[2]
    s = sc.load(root / "scenarios" / "paper-3-obstacles.toml")
    s = s.with_planner(budget_s=0.05, algorithm="esaco")
    p = make_problem(s, arm=False)
    fast = get_planner("esaco-fast").solve(p, 1, s.planner.__class__(algorithm="esaco-fast"))
    seen = []
    r = get_planner("esaco").solve(p, 1, s.planner, progress=lambda i, n, b: seen.append(b))
    assert r.success and r.collision_free
    assert r.path_length <= fast.path_length + 1e-12
    assert r.extra["anytime_from"] in ("colony", "first answer")
    assert r.extra["first_answer_cm"] == round(fast.path_length * 100, 6)
    assert seen and min(seen) <= fast.path_length + 1e-12  # progress reports the best so far
    assert 1 <= r.extra["budget_iterations"] <= s.planner.iterations


def test_any_angle_planners_return_clear_paths_no_longer_than_astar():
    """astar-taut, lazy-theta and esaco-fast on the paper scene: clear, no longer than A*'s
    grid path, and the default no longer than A* + taut."""
    from pathlib import Path

    from core import scenario as sc
    from core.planners import get_planner, make_problem

    root = Path(__file__).resolve().parents[2]
    s = sc.load(root / "scenarios" / "paper-3-obstacles.toml")
    p = make_problem(s, arm=False)
    out = {
        a: get_planner(a).solve(p, 1, s.planner)
        for a in ("astar", "astar-taut", "lazy-theta", "esaco-fast")
    }
    for a, r in out.items():
        assert r.success and p.checker.path_free(r.path), a
        assert r.path_length <= out["astar"].path_length + 1e-9, a
    assert out["esaco-fast"].path_length <= out["astar-taut"].path_length + 1e-9


def test_plan_budget_flag_runs_the_anytime_colony_and_refuses_a_bad_budget():
    """`esaco plan --budget S`: the JSON says which answer was kept; a budget <= 0 is a one-line
    error, exit 2."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    paper = root / "scenarios" / "paper-3-obstacles.toml"

    def esaco(*args):
        return subprocess.run(
            [sys.executable, "-m", "esaco_tui.cli", *map(str, args)],
            capture_output=True,
            text=True,
            cwd=root,
            timeout=300,
        )

    p = esaco("plan", paper, "-a", "esaco", "--budget", "0.05", "--json")
    assert p.returncode == 0, p.stderr
    r = json.loads(p.stdout.splitlines()[0])
    assert r["success"] and r["anytime_from"] in ("colony", "first answer")
    assert r["path_length_cm"] <= r["first_answer_cm"] + 1e-9
    bad = esaco("plan", paper, "--budget", "-1")
    assert bad.returncode == 2
    assert bad.stderr.strip().count("\n") == 0 and "--budget" in bad.stderr
