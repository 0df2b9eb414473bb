"""What `esaco check` loads: numpy and the project's light modules, never the compiler or the arm
stage's libraries (the only speed guard in the suite: it counts modules, not seconds); and the
hand-written rotation that spares it scipy.spatial is scipy's, bit for bit."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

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


@settings(max_examples=300, deadline=None)
@given(st.tuples(*[st.floats(-7.0, 7.0, allow_nan=False)] * 3))
def test_the_hand_written_rotation_is_scipys_bit_for_bit(rpy):
    from scipy.spatial.transform import Rotation

    from core.arm import kinematics

    assert (
        kinematics.rpy_matrix(rpy).tobytes()
        == Rotation.from_euler("xyz", rpy).as_matrix().tobytes()
    )


def test_tool_boxes_of_the_shipped_scenes_are_those_of_the_slerp():
    """With one orientation all along, the tool boxes use rpy_matrix; for the shipped scenes (the
    default downward gripper) they are bit for bit the boxes the slerp path gives."""
    import dataclasses

    from core import scenario as sc
    from core.arm import kinematics, mask
    from core.arm.pipeline import arm_of
    from core.arm.scene import scene_of

    for path in sorted((ROOT / "scenarios").glob("paper-*.toml")):
        s = sc.load(path)
        assert s.start.orientation_rpy == s.goal.orientation_rpy
        # The same rotation written out for the goal: the ends no longer compare equal, so the
        # tool boxes come from the slerp, as before rpy_matrix existed.
        down = s.goal.orientation_rpy or kinematics.DOWN_RPY
        via_slerp = dataclasses.replace(
            s, goal=dataclasses.replace(s.goal, orientation_rpy=tuple(down))
        )
        if s.start.orientation_rpy is not None:
            via_slerp = dataclasses.replace(
                via_slerp, start=dataclasses.replace(s.start, orientation_rpy=None)
            )
        new = mask.tool_boxes(scene_of(s))
        old = mask.tool_boxes(scene_of(via_slerp, arm_of(s)))
        assert [(n, lo.tobytes(), hi.tobytes()) for n, lo, hi in new] == [
            (n, lo.tobytes(), hi.tobytes()) for n, lo, hi in old
        ]


@settings(max_examples=300, deadline=None)
@given(
    st.integers(2, 3),
    st.lists(st.floats(-1e3, 1e3, allow_nan=False), min_size=12, max_size=12),
    st.integers(2, 40),
)
def test_the_hand_written_corner_spline_is_scipys_bit_for_bit(degree, coords, samples):
    import numpy as np
    from scipy.interpolate import BSpline

    from core.smoothing import clamped_spline

    ctrl = np.array(coords[: 3 * (degree + 1)]).reshape(degree + 1, 3)
    x = np.linspace(0.0, 1.0, samples)
    knots = np.concatenate([np.zeros(degree + 1), np.ones(degree + 1)])
    assert clamped_spline(ctrl, x).tobytes() == BSpline(knots, ctrl, degree)(x).tobytes()


LAZY_PYPLOT = """
import json, sys
from core.arm import pipeline
pipeline.preload()  # toppra with matplotlib and its pyplot lazy
before = sorted(m for m in sys.modules if m.startswith("matplotlib."))
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import toppra.algorithm.algorithm as alg
fig = plt.figure()
print(json.dumps({"before": before, "same": alg.plt is plt, "fig": type(fig).__name__,
                  "version": matplotlib.__version__}))
"""


def test_the_arm_stage_loads_matplotlib_only_when_a_plot_is_made():
    p = subprocess.run(
        [sys.executable, "-c", LAZY_PYPLOT], capture_output=True, text=True, cwd=ROOT, timeout=600
    )
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout.splitlines()[-1])
    # Only the two lazy names before the first plot: none of the package's own modules ran.
    assert d["before"] == ["matplotlib.pyplot"], d["before"]
    # Then the real thing, the same module toppra holds.
    assert d["same"] and d["fig"] == "Figure" and d["version"]


THREADS = """
import os, sys
if sys.argv[1] == "product":
    import esaco_tui  # what `esaco` and `esaco-tui` import first
import numpy, scipy.linalg  # both OpenBLAS copies: numpy's and scipy's
print(len(os.listdir("/proc/self/task")))
"""


def test_the_products_processes_start_no_blas_workers():
    """A process of the product has one thread after numpy and scipy load (OpenBLAS's workers
    would spin on the cores the planner and the arm stage's import share); a bare one shows what
    they would be, and a value the user sets still wins."""
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}

    def threads(mode, **extra):
        p = subprocess.run(
            [sys.executable, "-c", THREADS, mode],
            capture_output=True,
            text=True,
            cwd=ROOT,
            env=dict(env, **extra),
            timeout=600,
        )
        assert p.returncode == 0, p.stderr
        return int(p.stdout.split()[-1])

    bare = threads("bare")
    if bare == 1:
        pytest.skip("OpenBLAS starts no worker on this machine (one core)")
    assert threads("product") == 1
    assert threads("product", OPENBLAS_NUM_THREADS="2") > 1
