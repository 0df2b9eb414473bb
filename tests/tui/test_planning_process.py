"""The app's planning process (esaco_tui/data/planning.py), real child processes: a plan asked
for while the process still warms up does not wait for the warm-up's own short run, and plans
exactly what a fully warmed process plans."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np

from core import scenario as sc
from esaco_tui.data.planning import PlanningProcess

PAPER = Path(__file__).resolve().parents[2] / "scenarios" / "paper-3-obstacles.toml"


def plan_in_a_new_process(s, seed: int, hurry: bool):
    proc = PlanningProcess()
    try:
        if not hurry:
            status = proc.start(s)
            return status, proc.plan(s, "esaco", seed)
        said = {}
        warm = threading.Thread(target=lambda: said.setdefault("status", proc.start(s)))
        warm.start()
        deadline = time.monotonic() + 60
        while proc._busy != "warm":  # the warm-up holds the process: now ask for a plan
            assert time.monotonic() < deadline, "the warm-up never started"
            time.sleep(0.001)
        run = proc.plan(s, "esaco", seed)
        warm.join(timeout=300)
        return said["status"], run
    finally:
        proc.close()


def test_a_plan_asked_for_during_the_warm_up_skips_its_short_run_and_plans_the_same():
    s = sc.load(PAPER)
    hurried_status, hurried = plan_in_a_new_process(s, 5, hurry=True)
    assert "a plan was waiting" in hurried_status
    full_status, full = plan_in_a_new_process(s, 5, hurry=False)
    assert "a plan was waiting" not in full_status and "to warm up" in full_status
    a, b = hurried.result, full.result
    assert a.success and b.success
    assert np.array_equal(a.path, b.path) and a.path_length == b.path_length
    # and the motion the board would run is the same, sample for sample
    assert hurried.motion is not None and full.motion is not None
    assert np.array_equal(hurried.motion.trajectory.q, full.motion.trajectory.q)
    assert hurried.motion.min_clearance == full.motion.min_clearance
