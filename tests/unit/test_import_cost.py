"""What `esaco check` loads: numpy and the project's light modules, never the compiler or the arm
stage's libraries (the only speed guard in the suite: it counts modules, not seconds)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenarios" / "paper-3-obstacles.toml"
HEAVY = ("numba", "llvmlite", "toppra", "pinocchio", "fcl", "matplotlib", "rerun", "pymunk")

PROBE = """
import contextlib, io, json, sys
from esaco_tui import cli
out = io.StringIO()
with contextlib.redirect_stdout(out):
    code = cli.main(sys.argv[1:])
print(json.dumps({"code": code, "out": out.getvalue(), "modules": sorted(sys.modules)}))
"""


def run_check(tmp_path, *args):
    p = subprocess.run(
        [sys.executable, "-c", PROBE, "check", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=dict(os.environ, ESACO_CACHE=str(tmp_path / "cache")),
        timeout=600,
    )
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.splitlines()[-1])


def test_esaco_check_loads_no_compiler_and_no_arm_stage_library(tmp_path):
    # The first check on a new scene computes the arm's allowed cells (python-fcl) and caches
    # them; every later one reads them back, and that is the check a person repeats.
    first = run_check(tmp_path, PAPER)
    again = run_check(tmp_path, PAPER)
    assert first["out"] == again["out"] and "goal reachable" in again["out"]
    top = {m.split(".")[0] for m in again["modules"]}
    assert not top & set(HEAVY), sorted(top & set(HEAVY))
    # The grid and its walk are numpy's: the compiled modules stay unloaded too.
    assert not {"core.colony", "core.smoothing", "core.geometry_jit", "core.grid_jit"} & set(
        again["modules"]
    )
