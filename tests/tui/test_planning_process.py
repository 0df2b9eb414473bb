"""The app's planning process (esaco_tui/data/planning.py), real child processes: a plan asked
for while the process still warms up does not wait for the warm-up's own short run, and plans
exactly what a fully warmed process plans."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import pytest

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


MAIN_LIKE_THE_CONSOLE_SCRIPT = """\
import sys
from esaco_tui.app import main  # the top of .venv/bin/esaco-tui

if __name__ == "__main__":
    from esaco_tui.data.planning import PlanningProcess

    proc = PlanningProcess(["probe_plugin"])
    proc.start()  # answers once the child has imported its plugins and warmed up
    proc.close()
"""

PROBE_PLUGIN = """\
import os, sys
heavy = [m for m in ("textual", "esaco_tui.app", "plotext") if m in sys.modules]
with open(os.environ["PROBE_OUT"], "w") as f:
    f.write(",".join(heavy) or "none")
"""


@pytest.mark.parametrize("how", ["script", "module"])
def test_the_planning_child_does_not_import_the_apps_main_script(tmp_path, how):
    """multiprocessing's spawn runs the parent's main script again in the child (to find what
    it pickled there); the app's is `esaco-tui`, whose top imports the whole app (Textual, about
    0.4 s), which the planning child never uses; `python -m` it imports by name."""
    import os
    import subprocess
    import sys

    (tmp_path / "esaco_tui_like.py").write_text(MAIN_LIKE_THE_CONSOLE_SCRIPT)
    (tmp_path / "probe_plugin.py").write_text(PROBE_PLUGIN)
    out = tmp_path / "child-modules.txt"
    repo = Path(__file__).resolve().parents[2]
    env = dict(
        os.environ,
        PYTHONPATH=os.pathsep.join([str(repo), str(tmp_path)]),
        PROBE_OUT=str(out),
    )
    main = [str(tmp_path / "esaco_tui_like.py")] if how == "script" else ["-m", "esaco_tui_like"]
    done = subprocess.run(
        [sys.executable, *main],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert out.read_text() == "none"
