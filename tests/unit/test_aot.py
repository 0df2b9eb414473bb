"""The kernels compiled ahead of time (core.aot, used through core.jit): built by `./dev.sh
setup`, the same plans as numba's JIT bit for bit, every call its build does not fit handed to
the JIT (never misread), a build for other sources never loaded, and the planning child of a
cold `esaco plan` planning on them without loading numba. Real processes and the real module."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from core import aot
from tests.unit.test_cli import PAPER, ROOT

SCENES = ["paper-3-obstacles.toml", "paper-scenario-1.toml", "paper-scenario-2.toml"]

# Every planner's result on a scene (ESACO with the paper's final smoothing too), as a digest of its path and figures, in a fresh process
# whose kernels are ESACO_KERNELS's.
RUNS = """
import dataclasses, hashlib, json, sys
from core import jit, pipeline, scenario
out = []
for name in sys.argv[1:]:
    s = scenario.load("scenarios/" + name)
    paper = dataclasses.replace(s, planner=dataclasses.replace(s.planner, final="paper"))
    for algorithm, scene in (("aco", s), ("eaco", s), ("esaco", s), ("esaco", paper)):
        for seed in (1, 2, 5):
            r = pipeline.plan_half(scene, algorithm=algorithm, seed=seed, arm_stage=False).result
            out.append([name, algorithm, seed, bool(r.success), r.path_length,
                        r.iterations_to_best, r.path.tobytes().hex(),
                        list(map(float, r.convergence))])
print(json.dumps({"mode": jit.mode(), "numba": "numba" in sys.modules,
                  "digest": hashlib.sha256(json.dumps(out).encode()).hexdigest(),
                  "lengths": [o[4] for o in out]}))
"""


def fresh(code: str, *args: str, kernels: str) -> dict:
    env = dict(os.environ, ESACO_KERNELS=kernels, ESACO_SERVER="off")
    p = subprocess.run(
        [sys.executable, "-c", code, *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env,
        timeout=900,
    )
    assert p.returncode == 0, p.stderr[-2000:]
    return json.loads(p.stdout.splitlines()[-1])


def test_setup_built_the_kernels_for_the_current_sources():
    # ./dev.sh setup runs `python -m core.aot --if-missing`; without a module the cold plan's
    # child loads numba as before (slower, the same answers), and this says so.
    loaded = aot.load()
    assert loaded is not None, "no ahead-of-time kernels for these sources: run ./dev.sh setup"
    module, manifest = loaded
    assert manifest["key"] == aot.key()
    names = {e for variants in manifest["exports"].values() for e, _ in variants}
    assert names and all(callable(getattr(module, e)) for e in names)
    # every kernel called from Python, the colony's whole loop among them
    from core import kernels

    assert set(kernels.ENTRY) <= set(manifest["exports"]), set(kernels.ENTRY) - set(
        manifest["exports"]
    )


def test_the_ahead_of_time_kernels_plan_what_the_jit_plans_bit_for_bit():
    a = fresh(RUNS, *SCENES, kernels="aot")
    j = fresh(RUNS, *SCENES, kernels="jit")
    assert a["mode"] == "aot" and not a["numba"], a
    assert j["mode"] == "jit" and j["numba"]
    assert a["lengths"] == j["lengths"]
    assert a["digest"] == j["digest"]


# Calls the ahead-of-time build does not fit: each goes to the JIT kernel (numba loads then) and
# gives the JIT's answer, where the raw ahead-of-time function would misread the memory.
MISFITS = """
import json, sys
import numpy as np
from core import geometry_jit, jit
boxes = np.array([[0.0, 0.0, 0.0, 1.0, 1.0, 1.0]])
p, q = np.array([-1.0, 0.5, 0.5]), np.array([2.0, 0.5, 0.5])
fit = geometry_jit.segment_free(p, q, boxes, 0.0)
before = "numba" in sys.modules
ro = boxes.copy(); ro.flags.writeable = False
wide = np.zeros((1, 12)); wide[:, ::2] = boxes
calls = {
    "float32 boxes": (p, q, boxes.astype(np.float32), 0.0),
    "strided boxes": (p, q, wide[:, ::2], 0.0),
    "read-only boxes": (p, q, ro, 0.0),
    "int tolerance": (p, q, boxes, 0),
    "free float32 segment": (p + 5, q + 5, boxes.astype(np.float32), 0.0),
}
out = {k: bool(geometry_jit.segment_free(*a)) for k, a in calls.items()}
print(json.dumps({"mode": jit.mode(), "fit": bool(fit), "numba_before": before,
                  "numba_after": "numba" in sys.modules, "out": out}))
"""


def test_a_call_the_build_does_not_fit_goes_to_the_jit_and_is_never_misread():
    d = fresh(MISFITS, kernels="aot")
    assert d["mode"] == "aot"
    assert d["fit"] is False and d["numba_before"] is False  # the built signature: no numba
    assert d["numba_after"] is True  # the misfits went to the JIT
    assert d["out"] == {
        "float32 boxes": False,
        "strided boxes": False,
        "read-only boxes": False,
        "int tolerance": False,
        "free float32 segment": True,
    }


def test_a_build_for_other_sources_is_never_loaded(monkeypatch):
    assert aot.load() is not None
    monkeypatch.setattr(aot, "key", lambda: "0" * 32)
    assert aot.load() is None


def test_esaco_kernels_jit_keeps_the_jit_everywhere():
    d = fresh(RUNS, SCENES[0], kernels="jit")
    assert d["mode"] == "jit" and d["numba"]


# A cold `esaco plan`, with a note from its planning child of what that child loaded.
CHILD = """
import contextlib, io, json, os, sys
from esaco_tui import cli, overlap
note = sys.argv[1]
real = overlap._plan_in_child
def traced(*a, **k):
    try:
        return real(*a, **k)
    finally:
        from core import jit
        with open(note, "w") as f:
            json.dump({"mode": jit.mode(), "numba": "numba" in sys.modules}, f)
overlap._plan_in_child = traced
out = io.StringIO()
with contextlib.redirect_stdout(out):
    code = cli.main(sys.argv[2:])
print(json.dumps({"code": code, "out": out.getvalue(), "numba": "numba" in sys.modules}))
"""


@pytest.mark.parametrize("kernels", ["auto", "jit"])
def test_the_cold_plans_child_plans_on_the_built_kernels_without_numba(tmp_path, kernels):
    note = tmp_path / "child.json"
    env_kernels = "" if kernels == "auto" else kernels
    d = fresh(CHILD, str(note), "plan", str(PAPER), "--json", "--runs", "2", kernels=env_kernels)
    child = json.loads(note.read_text())
    assert d["code"] == 0 and not d["numba"]  # neither process loaded numba ...
    if kernels == "auto":
        assert child == {"mode": "aot", "numba": False}
    else:  # ... unless told to plan on the JIT
        assert child == {"mode": "jit", "numba": True}
    runs = [json.loads(line) for line in d["out"].splitlines()]
    assert [r["seed"] for r in runs] == [1, 2] and all(r["success"] for r in runs)


def _plan_on_a_terminal(aot_dir) -> tuple[int, str]:
    """`esaco plan` on the paper scene with its stderr on a terminal (a pty): (status, stderr)."""
    import pty

    main, sub = pty.openpty()
    env = dict(os.environ, ESACO_SERVER="off", ESACO_AOT_DIR=str(aot_dir))
    env.pop("ESACO_KERNELS", None)
    p = subprocess.Popen(
        [sys.executable, "-m", "esaco_tui.cli", "plan", str(PAPER)],
        stdout=subprocess.DEVNULL,
        stderr=sub,
        cwd=ROOT,
        env=env,
    )
    os.close(sub)
    chunks = []
    while True:
        try:
            data = os.read(main, 4096)
        except OSError:  # the pty's other end closed
            break
        if not data:
            break
        chunks.append(data)
    os.close(main)
    return p.wait(timeout=600), b"".join(chunks).decode(errors="replace")


def test_a_build_for_other_sources_is_said_on_a_terminal_and_the_plan_goes_on(tmp_path):
    import shutil

    fresh_dir, stale_dir = tmp_path / "fresh", tmp_path / "stale"
    shutil.copytree(aot.folder(), fresh_dir)
    shutil.copytree(aot.folder(), stale_dir)
    manifest = json.loads((stale_dir / "manifest.json").read_text())
    manifest["key"] = "0" * 32  # as after an edit to a kernel's source
    (stale_dir / "manifest.json").write_text(json.dumps(manifest))
    code, err = _plan_on_a_terminal(stale_dir)
    assert code == 0, err
    assert "compiled ahead of time are for other sources" in err and "./dev.sh setup" in err
    code, err = _plan_on_a_terminal(fresh_dir)
    assert code == 0 and "ahead of time" not in err, err
