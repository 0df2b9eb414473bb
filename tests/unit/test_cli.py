"""The `esaco` command as a user runs it (a real subprocess)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from tests.independent import min_clearance_cm
from tests.unit.test_planners import WALLED

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenarios" / "paper-3-obstacles.toml"
KEYS = {
    "algorithm",
    "seed",
    "success",
    "path_length_cm",
    "runtime_s",
    "iterations_to_best",
    "collision_free",
    "waypoints_cm",
    "path_cm",
    "convergence_cm",
}


def esaco(*args, cwd=ROOT):
    return subprocess.run(
        [sys.executable, "-m", "esaco_tui.cli", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=300,
    )


def test_plan_json_gives_one_object_per_run_with_the_contract_keys():
    p = esaco("plan", PAPER, "--algorithm", "esaco", "--runs", "3", "--seed", "4", "--json")
    assert p.returncode == 0, p.stderr
    runs = [json.loads(line) for line in p.stdout.splitlines()]
    assert [r["seed"] for r in runs] == [4, 5, 6]
    boxes = [((3, 8, 0), (7, 12, 8)), ((9, 6.5, 4), (13.5, 11, 9.5)), ((14, 5, 7), (20, 11, 13))]
    for r in runs:
        assert KEYS <= r.keys()
        assert r["success"] and r["collision_free"] and r["algorithm"] == "esaco"
        assert len(r["convergence_cm"]) == 50
        assert r["path_cm"][0] == [1, 10, 1] and r["path_cm"][-1] == [21, 8, 12]
        assert (
            abs(r["path_length_cm"] - np.linalg.norm(np.diff(r["path_cm"], axis=0), axis=1).sum())
            < 1e-3
        )
        assert min_clearance_cm(r["path_cm"], boxes) > 0.5


def test_plan_table_is_readable_and_summarises(tmp_path):
    p = esaco("plan", PAPER, "--runs", "2")
    assert p.returncode == 0
    assert "length/cm" in p.stdout and "successes 2/2" in p.stdout


def test_walled_goal_exits_1_with_a_no_path_message(tmp_path):
    f = tmp_path / "walled.toml"
    f.write_text(WALLED)
    p = esaco("plan", f)
    assert p.returncode == 1
    assert "no path" in p.stderr and "Traceback" not in p.stderr


def test_check_describes_the_scene():
    p = esaco("check", PAPER)
    assert p.returncode == 0
    assert "B1" in p.stdout and "blocked by B1, B2, B3" in p.stdout and "reachable" in p.stdout


def test_bad_arguments_exit_2():
    assert esaco("plan", PAPER, "--runs", "0").returncode == 2
    assert esaco("plan", ROOT / "nope.toml").returncode == 2
