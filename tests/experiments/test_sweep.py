"""The sweep: same seed, same tables (except times); process pool, in-process and Dask agree."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from core import scenario
from core.experiments import bench
from core.experiments.runner import ProgressBar, Task, execute

ROOT = Path(__file__).resolve().parents[2]


def small_config(seed: int = 1) -> bench.BenchConfig:
    s = scenario.load(ROOT / "scenarios" / "paper-3-obstacles.toml").with_planner(
        ants=8, iterations=8
    )
    cfg = bench.BenchConfig.make([s], runs=2, seed=seed, quick=True)
    cfg.algorithms = ("aco", "esaco", "astar", "gwo", "ompl-rrtconnect")
    cfg.budgets = (0.5,)
    cfg.sweep = {"omega": (0.1, 0.5)}
    return cfg


def tables_without_times(cfg, records):
    return {t.name: t.without_times() for t in bench.make_tables(cfg, records)}


def same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or a == b
    if isinstance(a, list | tuple):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    return a == b


@pytest.fixture(scope="module")
def first_sweep():
    cfg = small_config()
    return cfg, execute(bench.build_tasks(cfg), workers=2)


def test_the_same_seed_gives_the_same_tables_except_times(first_sweep):
    cfg, recs = first_sweep
    again = execute(bench.build_tasks(cfg), workers=0)
    assert not [r["message"] for r in recs + again if r["error"]]
    assert same(tables_without_times(cfg, recs), tables_without_times(cfg, again))


def test_another_seed_gives_other_tables(first_sweep):
    cfg, recs = first_sweep
    other = small_config(seed=7)
    recs7 = execute(bench.build_tasks(other), workers=0)
    assert not same(tables_without_times(cfg, recs), tables_without_times(other, recs7))


def test_dask_runs_the_same_sweep_with_the_same_results(first_sweep):
    distributed = pytest.importorskip("distributed")
    cfg, recs = first_sweep
    tasks = [t for t in bench.build_tasks(cfg) if t.algorithm in ("aco", "astar", "esaco")]
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        on_dask = execute(tasks, dask=cluster.scheduler_address)
    want = [r for r in recs if r["algorithm"] in ("aco", "astar", "esaco")]
    keys = ("scene", "algorithm", "seed", "heuristic", "success", "length_cm", "convergence_cm")
    assert [[r[k] for k in keys] for r in on_dask] == [[r[k] for k in keys] for r in want]


def test_records_come_back_in_task_order_with_a_progress_count():
    s = scenario.load(ROOT / "scenarios" / "paper-3-obstacles.toml").with_planner(
        ants=4, iterations=3
    )
    tasks = [Task("paper", s.name, s, "aco", "ACO", seed, seed, "goal") for seed in (5, 1, 3, 2)]
    seen = []
    recs = execute(tasks, workers=2, progress=lambda d, n, t: seen.append((d, n)))
    assert [r["seed"] for r in recs] == [5, 1, 3, 2]
    assert seen == [(i, 4) for i in range(1, 5)]


def test_a_failing_run_is_a_failed_record_not_a_crash():
    s = scenario.load(ROOT / "scenarios" / "paper-3-obstacles.toml")
    rec = execute([Task("paper", s.name, s, "no-such-planner", "X", 1, 1)], workers=0)[0]
    assert rec["success"] is False and "unknown algorithm" in rec["message"]


def test_progress_bar_prints_a_counter_line_when_not_a_terminal(tmp_path):
    f = (tmp_path / "err.txt").open("w")
    bar = ProgressBar(20, stream=f)
    for i in range(1, 21):
        bar(i, 20)
    f.close()
    lines = (tmp_path / "err.txt").read_text().splitlines()
    assert lines[0].startswith("bench: 1/20 runs") and lines[-1].startswith("bench: 20/20 runs")
    assert len(lines) <= 12
