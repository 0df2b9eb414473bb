"""The CI smoke test of `esaco bench --quick`: every table and plot is written and parses."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TABLES = (
    "table4_runs",
    "table5_summary",
    "table7_scenes",
    "table8_em_ef",
    "peers",
    "clearance_curve",
    "sensitivity",
)
PLOTS = (
    "fig4_length_per_run.png",
    "fig5_time_per_run.png",
    "table6_convergence.png",
    "clearance_curve.png",
    "best_paths_3d.png",
    "sensitivity.png",
    "fig9_joint_angles.png",
    "fig10_energy.png",
)
EVERY_PLANNER = (
    "ACO",
    "EACO",
    "ESACO",
    "GA",
    "PSO",
    "GWO",
    "WOA",
    "A*",
    "RRTConnect",
    "RRT*",
    "BIT*",
)


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run(
        [sys.executable, "-m", "esaco_tui.cli", "bench", "--quick", "--out", str(out)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return out, proc


def test_quick_bench_writes_every_table_as_markdown_and_csv(quick_run):
    out, _ = quick_run
    for name in TABLES:
        rows = list(csv.reader((out / f"{name}.csv").open()))
        assert len(rows) >= 2, f"{name}.csv has no data rows"
        assert all(len(r) == len(rows[0]) for r in rows), f"{name}.csv is ragged"
        md = (out / f"{name}.md").read_text().splitlines()
        table = [line for line in md if line.startswith("|")]
        assert len(table) == len(rows) + 1, f"{name}.md: header, rule and one line per CSV row"
        assert all(line.count("|") == len(rows[0]) + 1 for line in table)


def test_quick_bench_writes_every_plot_as_a_small_png(quick_run):
    out, _ = quick_run
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.image as mpimg

    for name in PLOTS:
        img = mpimg.imread(out / name)
        assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100, name
        assert (out / name).stat().st_size < 300_000, f"{name} is over 300 KB"


def test_quick_bench_report_and_runs_parse_and_cover_every_planner(quick_run):
    out, proc = quick_run
    records = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]
    assert records and not [r["message"] for r in records if r["error"]]
    report = (out / "report.md").read_text()
    for name in TABLES:
        assert (out / f"{name}.md").read_text().strip() in report
    for plot in PLOTS:
        assert f"]({plot})" in report
    peers = {row["planner"] for row in csv.DictReader((out / "peers.csv").open())}
    assert set(EVERY_PLANNER) <= peers
    assert "runs in" in proc.stdout
    meta = json.loads((out / "meta.json").read_text())
    assert meta["seconds"] > 0 and "--quick" in meta["command"]


def test_tables_are_remade_from_the_runs_of_an_earlier_bench(quick_run, tmp_path):
    out, _ = quick_run
    again = tmp_path / "again"
    again.mkdir()
    (again / "runs.jsonl").write_text((out / "runs.jsonl").read_text())
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "esaco_tui.cli",
            "bench",
            "--quick",
            "--no-plots",
            "--out",
            str(again),
            "--from-runs",
            str(again / "runs.jsonl"),
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    for name in TABLES:
        assert (again / f"{name}.csv").read_text() == (out / f"{name}.csv").read_text()


def test_bad_bench_arguments_exit_2_with_one_line(tmp_path):
    for args, words in (
        (["--runs", "0"], "--runs must be >= 1"),
        (["--scenarios", str(tmp_path / "missing.toml")], "missing.toml"),
        (["--quick", "--from-runs", str(tmp_path / "none.jsonl")], "none.jsonl"),
    ):
        proc = subprocess.run(
            [sys.executable, "-m", "esaco_tui.cli", "bench", *args, "--out", str(tmp_path / "o")],
            capture_output=True,
            text=True,
            cwd=ROOT,
            timeout=120,
        )
        assert proc.returncode == 2, (args, proc.stderr)
        assert words in proc.stderr and "Traceback" not in proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr


def test_quick_bench_never_reports_a_colliding_run_as_a_success(quick_run):
    """Every successful run's final path keeps the scenario's clearance from every raw box, by
    the independent checker (tests/independent.py shares no code with the planners' own)."""
    out, _ = quick_run
    from core import scenario
    from tests.independent import min_clearance_cm

    scenes = {
        s.name: s
        for s in (
            scenario.load(ROOT / "scenarios" / f"{n}.toml")
            for n in ("paper-3-obstacles", "paper-scenario-1", "paper-scenario-2")
        )
    }
    import numpy as np

    successes = 0
    for r in map(json.loads, (out / "runs.jsonl").read_text().splitlines()):
        if r["success"]:
            s = scenes[r["scene"]]
            boxes_cm = [(np.array(b.min) * 100, np.array(b.max) * 100) for b in s.obstacles]
            clear = min_clearance_cm(np.array(r["path_cm"]), boxes_cm)
            # the thinned record keeps the path's vertices: the clearance is that of the path
            assert clear >= s.workspace.clearance * 100 - 1e-6, (r["label"], r["seed"], clear)
            successes += 1
    assert successes > 0  # the check above ran on something
