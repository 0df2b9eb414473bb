"""Every resource bound of docs/limits.md, through the real command (`esaco check` and `esaco
plan`, in-process): exit 2, one line naming the file and the key, no traceback; `check` reports
every problem `plan` does. And the memory estimate stays above what a plan really allocates."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from core import scenario as sc
from esaco_tui.cli import main
from tests.scenario_text import toml_of

BASE = {
    "format": '"esaco-scenario/1"',
    "workspace.min": "[0, 0, 0]",
    "workspace.max": "[25, 25, 25]",
    "workspace.resolution": "1.0",
    "workspace.clearance": "0.5",
    "start.position": "[1, 10, 1]",
    "goal.position": "[21, 8, 12]",
}
BOX = '[[obstacles]]\nname = "B1"\nmin = [3, 8, 0]\nmax = [7, 12, 8]\n'


def doc(extra_tables: str = "", box: str = BOX, **values: str) -> str:
    """A scenario text: the paper scene's keys, with `values` ("table.key" spelled table__key)."""
    items = dict(BASE)
    items.update({k.replace("__", "."): v for k, v in values.items()})
    return toml_of(items) + "\n" + box + extra_tables


def run_cli(capsys, *argv: str) -> tuple[int, list[str]]:
    code = main(list(argv))
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return code, [line for line in err.splitlines() if line.strip()]


def assert_exit_2(capsys, path, fragment: str, key: str, plan_args=()):
    for argv in (["check", str(path)], ["plan", str(path), *plan_args]):
        code, lines = run_cli(capsys, *argv)
        assert code == 2, (argv, lines)
        hits = [ln for ln in lines if fragment in ln]
        assert hits, (argv, lines)
        assert all(ln.startswith("esaco") and str(path) in ln for ln in lines), lines
        assert key in hits[0], hits


CASES = [
    # (id, text, key named, message fragment)
    (
        "subnormal resolution",
        doc(workspace__resolution="5e-324"),
        "workspace.resolution",
        "must be >= 0.001",
    ),
    (
        "workspace near 1e308",
        doc(workspace__max="[1e308, 1e308, 1e308]"),
        "workspace.max",
        "must lie within ±100000 cm",
    ),
    (
        "integer beyond a float",
        doc(workspace__max=f"[{10**400}, 25, 25]"),
        "workspace.max",
        "must be finite",
    ),
    ("5000-digit integer", doc(workspace__clearance="9" * 5000), "(syntax)", "not valid TOML"),
    (
        "coordinates the grid cannot resolve",
        doc(**{"start.position": "[1e9, 10, 1]"}),
        "start.position",
        "must lie within",
    ),
    (
        "too many cells",
        doc(workspace__resolution="0.05"),
        "workspace.resolution",
        "at most 20,000,000 are supported",
    ),
    (
        "memory over the budget",
        doc(workspace__resolution="0.2"),
        "workspace.resolution",
        "over the 2.0 GiB budget",
    ),
    (
        "ants x iterations",
        doc(planner__ants="10000", planner__iterations="100000"),
        "planner.ants x planner.iterations",
        "at most 10,000,000",
    ),
    ("ants", doc(planner__ants="1000000000"), "planner.ants", "must be <= 10,000"),
    ("iterations", doc(planner__iterations="1000000"), "planner.iterations", "must be <= 100,000"),
    (
        "seed 2^63",
        doc(planner__seed=str(2**63)),
        "planner.seed",
        "must be <= 9,223,372,036,854,775,807",
    ),
    ("alpha", doc(planner__alpha="1e308"), "planner.alpha", "must be <= 10"),
    ("theta overflow", doc(planner__theta="1e200"), "planner.theta", "must be <= 1000"),
    (
        "unknown ompl planner",
        doc(planner__algorithm='"ompl-nosuch"'),
        "planner.algorithm",
        "must be one of",
    ),
    (
        "deep nesting",
        doc(extra_tables="[part]\nsize = " + "[" * 50_000 + "]" * 50_000 + "\n"),
        "(syntax)",
        "nested deeper than 32 levels",
    ),
    (
        "deep dotted key",
        doc(extra_tables="[part]\n" + ".".join(["a"] * 200_000) + " = 1\n"),
        "(syntax)",
        "a dotted key of more than 32 parts",
    ),
    (
        "too many boxes",
        doc(box=BOX.replace("B1", "B1") * 1001, extra_tables=""),
        "obstacles",
        "at most 1,000 are supported",
    ),
    (
        "start on the inflated boundary",
        doc(**{"start.position": "[2.5, 10, 1]"}),
        "start.position",
        "within the clearance of obstacle B1",
    ),
]


@pytest.mark.parametrize("text,key,fragment", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_each_bound_exits_2_with_one_line_in_check_and_plan(tmp_path, capsys, text, key, fragment):
    p = tmp_path / "s.toml"
    p.write_text(text)
    assert_exit_2(capsys, p, fragment, key)


def test_a_fifo_is_refused_without_blocking(tmp_path, capsys):
    p = tmp_path / "fifo.toml"
    os.mkfifo(p)  # nobody writes: an open without O_NONBLOCK would wait forever
    assert_exit_2(capsys, p, "is a FIFO, not a regular file", "(file)")


def test_a_device_is_refused_without_reading(capsys):
    assert_exit_2(capsys, "/dev/zero", "is a character device, not a regular file", "(file)")


def test_a_file_over_the_size_bound_is_refused(tmp_path, capsys):
    p = tmp_path / "big.toml"
    p.write_text(doc() + "# " + "x" * sc.MAX_FILE_BYTES + "\n")
    assert_exit_2(capsys, p, "is larger than 1,048,576 bytes", "(file)")


def test_flags_are_bounded_like_the_file(tmp_path, capsys):
    p = tmp_path / "s.toml"
    p.write_text(doc())
    for args, key, fragment in [
        (["--seed", str(2**63)], "--seed", "must be <= 9223372036854775807"),
        (["--seed", str(2**63 - 2), "--runs", "3"], "--seed", "must be <="),
        (["--ants", "1000000000"], "--ants", "must be <= 10,000"),
        (["--ants", "10000", "--iterations", "100000"], "--ants x --iterations", "at most"),
        (["--algorithm", "ompl-nosuch"], "algorithm", "unknown algorithm"),
    ]:
        code, lines = run_cli(capsys, "plan", str(p), *args)
        assert code == 2, (args, lines)
        assert len(lines) == 1 and key in lines[0] and fragment in lines[0], (args, lines)


def test_many_problems_give_one_line_each_up_to_a_bound(tmp_path, capsys):
    boxes = "".join(f'[[obstacles]]\nname = "b{i}"\nmin = [1, 1, 1]\nmax = [0, 0, 0]\n'
                    for i in range(200))  # fmt: skip
    p = tmp_path / "s.toml"
    p.write_text(doc(box=boxes))
    code, lines = run_cli(capsys, "check", str(p))
    assert code == 2
    assert len(lines) == sc.MAX_REPORTED + 1
    assert "150 more problems not shown" in lines[-1]


MEASURE = """
import json, math, sys
from core import planners
from core import scenario as sc
s = sc.loads(sys.stdin.read())
planners.warm_up()


def status(field):
    for line in open("/proc/self/status"):
        if line.startswith(field + ":"):
            return int(line.split()[1])


base = status("VmRSS")
with open("/proc/self/clear_refs", "w") as f:
    f.write("5")  # the peak (VmHWM) starts again from now: the compile's peak is not the plan's
problem = planners.make_problem(s, warm=False)
planners.get_planner("esaco").solve(problem, 1, s.planner)
peak = status("VmHWM")
cells = math.prod(sc.grid_shape(s.workspace.min, s.workspace.max, s.workspace.resolution))
print(json.dumps({"cells": cells, "used": (peak - base) * 1024,
                  "estimate": sc.estimate_memory(cells, s.planner.ants, arm=True)}))
"""


def test_the_memory_estimate_is_above_what_a_plan_allocates(tmp_path):
    # 132,651 cells, the arm's mask and a colony of 200 ants, in a process of its own: the rise
    # of its peak resident memory (numpy's and the compiled kernels' allocations alike) over the
    # warmed-up process stays under the estimate the budget is checked against.
    text = doc(workspace__resolution="0.5", planner__ants="200", planner__iterations="2")
    env = dict(os.environ, ESACO_CACHE=str(tmp_path), PYTHONPATH=str(Path(__file__).parents[2]))
    r = subprocess.run([sys.executable, "-c", MEASURE], input=text, capture_output=True,
                       text=True, env=env, timeout=600)  # fmt: skip
    assert r.returncode == 0, r.stderr
    m = json.loads(r.stdout)
    assert m["cells"] == 51**3
    assert 0 < m["used"] < m["estimate"], m
