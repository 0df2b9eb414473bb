"""Hostile scenario files (hypothesis): numbers at the float and integer limits, wrong types,
huge arrays, deep nesting, deep dotted keys, at any key. Through the real command, in-process
and (a few) in a subprocess with a memory limit: never exit 70, never a traceback, exit 2 with
one line per problem naming the file, `plan` never reports a problem that `check` does not, and
every run ends within a generous timeout."""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import warnings
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from core import scenario as sc
from esaco_tui.cli import main
from tests.scenario_text import toml_of

KEYS = [
    "format", "name", "units", "workspace.min", "workspace.max", "workspace.resolution",
    "workspace.clearance", "workspace.origin_in_base", "start.position", "goal.position",
    "start.orientation_rpy_deg", "obstacles.min", "obstacles.max", "obstacles.name",
    "planner.algorithm", "planner.ants", "planner.iterations", "planner.alpha", "planner.beta",
    "planner.rho", "planner.q", "planner.omega", "planner.theta", "planner.seed",
    "planner.heuristic", "planner.dead_end", "arm.preset", "part.size", "part.mass_kg",
    "workspace.nosuch",
]  # fmt: skip
BASE = {
    "format": '"esaco-scenario/1"',
    "workspace.min": "[0, 0, 0]",
    "workspace.max": "[25, 25, 25]",
    "workspace.resolution": "1.0",
    "start.position": "[1, 10, 1]",
    "goal.position": "[21, 8, 12]",
    "obstacles.name": '"B1"',
    "obstacles.min": "[3, 8, 0]",
    "obstacles.max": "[7, 12, 8]",
}
FLOATS = ["1e308", "-1e308", "1.7976931348623157e308", "5e-324", "-5e-324", "2.2250738585072014e-308",
          "nan", "inf", "-inf", "-0.0", "1e-300", "0.0"]  # fmt: skip
INTS = [str(2**63), str(2**63 - 1), str(-(2**63) - 1), str(2**64), "9" * 400, "-1", "0"]


scalars = st.one_of(
    st.sampled_from(FLOATS),
    st.sampled_from(INTS),
    st.floats(allow_nan=False, allow_infinity=False).map(repr),
    st.integers().map(str),
    st.sampled_from(['"x"', '""', "true", "1979-05-27T07:32:00Z", "{}", "[]", '"ompl-nosuch"']),
)
vectors = st.lists(scalars, min_size=0, max_size=5).map(lambda v: "[" + ", ".join(v) + "]")


@st.composite
def hostile_values(draw) -> str:
    kind = draw(st.sampled_from(["scalar", "vector", "huge array", "deep", "vector3"]))
    if kind == "scalar":
        return draw(scalars)
    if kind == "vector":
        return draw(vectors)
    if kind == "vector3":
        return "[" + ", ".join(draw(st.sampled_from(FLOATS + INTS)) for _ in range(3)) + "]"
    if kind == "huge array":
        n = draw(st.sampled_from([1000, 50_000]))
        return "[" + ", ".join(["1e308"] * n) + "]"
    depth = draw(st.sampled_from([33, 200, 5000, 60_000]))
    opener, closer = draw(st.sampled_from([("[", "]"), ("{a = ", "}")]))
    return opener * depth + "1" + closer * depth


@st.composite
def hostile_docs(draw) -> str:
    items = dict(BASE)
    for key in draw(st.lists(st.sampled_from(KEYS), min_size=1, max_size=4, unique=True)):
        items[key] = draw(hostile_values())
    if draw(st.booleans()):
        items["planner.ants"] = draw(st.sampled_from(["1000000", "10000", "1000000000"]))
        items["planner.iterations"] = draw(st.sampled_from(["1000000", "100000", "1000000000"]))
    out = toml_of(items)
    if draw(st.booleans()):  # a dotted key as deep as a file allows
        out += "\n[part]\n" + ".".join(["a"] * draw(st.sampled_from([33, 100_000]))) + " = 1\n"
    return out


def _run(capsys, argv) -> tuple[int, list[str]]:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a numpy RuntimeWarning would be a failure here
        code = main(argv)
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err and "Warning" not in captured.err, captured.err
    return code, [ln for ln in captured.err.splitlines() if ln.strip()]


@pytest.mark.timeout(900)
@settings(
    max_examples=120,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow,
                           HealthCheck.data_too_large],
)  # fmt: skip
@given(text=hostile_docs())
def test_hostile_scenario_files_exit_2_with_one_line_per_problem(tmp_path, capsys, text):
    p = tmp_path / "hostile.toml"
    p.write_text(text)
    code, lines = _run(capsys, ["check", str(p)])
    assert code in (0, 1, 2), lines
    if code != 2:
        return  # a valid scene: planning it is the planners' tests' business
    assert 1 <= len(lines) <= sc.MAX_REPORTED + 1
    for line in lines:
        assert line.startswith(f"esaco: {p}: "), line
        assert len(line.split(": ")) >= 3, line  # file: key: message
    plan_code, plan_lines = _run(capsys, ["plan", str(p)])
    assert plan_code == 2
    assert plan_lines == lines  # the same validation: every plan error is a check error


def _limited():
    # 3 GiB of data for the whole process: a bound that was not enforced would die here.
    resource.setrlimit(resource.RLIMIT_DATA, (3 * 1024**3, 3 * 1024**3))


@pytest.mark.timeout(900)
@pytest.mark.parametrize(
    "what",
    ["fifo", "/dev/zero", "nesting 50,000", "1e308 workspace", "10 MB of boxes", "ants 1e9"],
)
def test_hostile_files_in_a_real_process_exit_2_within_a_timeout(tmp_path, what):
    p = tmp_path / "hostile.toml"
    base = "\n".join(
        ['format = "esaco-scenario/1"', "[workspace]", "min = [0, 0, 0]", "max = [25, 25, 25]",
         "resolution = 1", "[start]", "position = [1, 10, 1]", "[goal]", "position = [21, 8, 12]"]
    ) + "\n"  # fmt: skip
    if what == "fifo":
        os.mkfifo(p)
    elif what == "/dev/zero":
        p = Path("/dev/zero")
    elif what == "nesting 50,000":
        p.write_text(base + "[part]\nsize = " + "[" * 50_000 + "]" * 50_000 + "\n")
    elif what == "1e308 workspace":
        p.write_text(base.replace("max = [25, 25, 25]", "max = [1e308, 1e308, 1e308]"))
    elif what == "10 MB of boxes":
        box = "[[obstacles]]\nmin = [3, 8, 0]\nmax = [7, 12, 8]\n"
        p.write_text(base + box * (10_000_000 // len(box)))
    else:
        p.write_text(base + "[planner]\nants = 1000000000\n")
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[2]))
    for command in ("check", "plan"):
        r = subprocess.run(
            [sys.executable, "-m", "esaco_tui.cli", command, str(p)],
            capture_output=True, text=True, timeout=300, preexec_fn=_limited, env=env,
            stdin=subprocess.DEVNULL,
        )  # fmt: skip
        assert r.returncode == 2, (command, r.stderr)
        lines = r.stderr.splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"esaco: {p}: "), r.stderr
        assert "Traceback" not in r.stderr and "Warning" not in r.stderr
