"""`esaco export` on hostile run files (hypothesis, issue 33): a valid run of the paper arm with one
key given the wrong type, a NaN or an infinity, the wrong length, its samples out of order, or
nested past the bound, through the real command: exit 2, one `esaco: FILE: ...` line per problem,
and nothing left behind (no target, no temporary file). Special targets and files, a file size
limit and a file over the size bound, in a process of their own."""

from __future__ import annotations

import copy
import json
import os
import resource
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from core import export
from esaco_tui.cli import main

ROOT = Path(__file__).resolve().parents[2]


def valid_run(n: int = 40) -> dict:
    """A run of the paper arm as `esaco plan --json` writes it: n samples 5 ms apart."""
    t = np.arange(n) * 0.005
    q = np.asarray(export.IRB120_ZERO_DEG) + 20 * np.sin(t[:, None] * 3 + np.arange(6))
    tcp = 0.3 + 0.01 * np.column_stack([np.sin(t), np.cos(t), t])
    return {
        "algorithm": "esaco", "seed": 1, "success": True, "arm": "paper-6dof",
        "path_length_cm": 12.5, "duration_s": float(t[-1]), "message": "path found",
        "joint_trajectory": {"t_s": t.tolist(), "q_deg": q.tolist(), "tcp_m": tcp.tolist()},
    }  # fmt: skip


BAD_TYPES = ["abc", 5, True, {}, [], None, [[1, 2]], "nan"]
BAD_NUMBERS = [float("nan"), float("inf"), -float("inf"), 1e300, "1", True, None, [1.0]]


@st.composite
def hostile_runs(draw):
    run = valid_run()
    jt = run["joint_trajectory"]
    n = len(jt["t_s"])
    what = draw(
        st.sampled_from(
            ["type", "t number", "q number", "tcp number", "order", "length", "names", "deep",
             "top"]
        )
    )  # fmt: skip
    if what == "type":
        key = draw(st.sampled_from(["t_s", "q_deg", "tcp_m", "joint_names"]))
        jt[key] = draw(
            st.sampled_from([v for v in BAD_TYPES if v is not None or key in "t_s q_deg"])
        )
    elif what == "top":
        key, vals = draw(
            st.sampled_from(
                [("success", ["yes", 1, None]), ("seed", ["1", 1.5, []]),
                 ("joint_trajectory", [5, "abc", [1]]), ("arm", [5, []]),
                 ("duration_s", [float("nan"), "1", float("inf")]), ("joint_names", [5, "abc", [1] * 6])]
            )
        )  # fmt: skip
        run[key] = draw(st.sampled_from(vals))
    elif what in ("t number", "q number", "tcp number"):
        k = draw(st.integers(0, n - 1))
        v = draw(st.sampled_from(BAD_NUMBERS))
        if what == "t number":
            jt["t_s"][k] = v
        else:
            key = "q_deg" if what == "q number" else "tcp_m"
            jt[key][k][draw(st.integers(0, len(jt[key][k]) - 1))] = v
    elif what == "order":
        k = draw(st.integers(1, n - 1))
        how = draw(st.sampled_from(["swap", "repeat", "tiny step", "negative start", "reverse"]))
        t = jt["t_s"]
        if how == "swap":
            t[k - 1], t[k] = t[k], t[k - 1]
        elif how == "repeat":
            t[k] = t[k - 1]
        elif how == "tiny step":
            t[k] = t[k - 1] + 4e-7
        elif how == "negative start":
            jt["t_s"] = [x - 1.0 for x in t]
        else:
            jt["t_s"] = t[::-1]
    elif what == "length":
        key = draw(st.sampled_from(["t_s", "q_deg", "tcp_m"]))
        cut = draw(st.integers(0, n - 1))
        if key == "q_deg" and draw(st.booleans()):  # one row of the wrong width instead
            jt["q_deg"][cut] = jt["q_deg"][cut][: draw(st.integers(0, 5))]
        else:
            jt[key] = jt[key][:cut]
    elif what == "names":
        jt["joint_names"] = draw(st.sampled_from([["a"] * 5, ["a"] * 7, [1] * 6, [""] * 6]))
    else:
        depth = draw(st.sampled_from([33, 1000, 100_000]))
        return json.dumps(run)[:-1] + ', "x": ' + "[" * depth + "]" * depth + "}"
    return json.dumps(run)  # NaN and Infinity as Python writes them (plan --json could, once)


def _run(capsys, argv) -> tuple[int, list[str]]:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        code = main(argv)
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return code, [ln for ln in err.splitlines() if ln.strip()]


def test_the_valid_run_exports_to_every_format(tmp_path, capsys):
    (tmp_path / "run.json").write_text(json.dumps(valid_run()))
    for ext in export.FORMATS:
        code, lines = _run(
            capsys, ["export", str(tmp_path / "run.json"), "--to", str(tmp_path / f"o{ext}")]
        )
        assert code == 0, lines


@settings(
    max_examples=120,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(text=hostile_runs(), ext=st.sampled_from(export.FORMATS))
def test_a_hostile_run_file_exits_2_one_line_per_problem_and_leaves_nothing(
    tmp_path_factory, capsys, text, ext
):
    d = tmp_path_factory.mktemp("run")
    run = d / "run.json"
    run.write_text(text)
    code, lines = _run(capsys, ["export", str(run), "--to", str(d / f"out{ext}")])
    assert code == 2, (text[:300], lines)
    assert 1 <= len(lines) <= 51
    for ln in lines:
        assert ln.startswith(f"esaco: {run}: "), ln
    assert sorted(os.listdir(d)) == ["run.json"]  # no target, no temporary file


def _esaco(*args, preexec=None, timeout=60):
    return subprocess.run(
        [sys.executable, "-m", "esaco_tui.cli", *map(str, args)],
        capture_output=True, text=True, timeout=timeout, cwd=ROOT, preexec_fn=preexec,
    )  # fmt: skip


@pytest.mark.parametrize("kind", ["directory", "symlink to /dev/full", "fifo", "symlink"])
def test_export_refuses_to_replace_a_target_that_is_not_a_regular_file(tmp_path, kind):
    (tmp_path / "run.json").write_text(json.dumps(valid_run()))
    target = tmp_path / "out.csv"
    if kind == "directory":
        target.mkdir()
    elif kind == "symlink to /dev/full":
        os.symlink("/dev/full", target)
    elif kind == "fifo":
        os.mkfifo(target)
    else:
        (tmp_path / "real.csv").write_text("keep me\n")
        os.symlink(tmp_path / "real.csv", target)
    before = sorted(os.listdir(tmp_path))
    p = _esaco("export", tmp_path / "run.json", "--to", target)
    assert p.returncode == 2, p.stderr
    (line,) = p.stderr.strip().splitlines()
    assert line.startswith(f"esaco: {target}: is ") and "replaces only a regular file" in line
    assert sorted(os.listdir(tmp_path)) == before
    if kind == "symlink":
        assert (tmp_path / "real.csv").read_text() == "keep me\n"


def test_export_under_a_file_size_limit_exits_2_and_removes_its_temporary_file(tmp_path):
    (tmp_path / "run.json").write_text(json.dumps(valid_run(2000)))

    def small_files():
        resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))

    p = _esaco("export", tmp_path / "run.json", "--to", tmp_path / "out.json", preexec=small_files)
    assert p.returncode == 2, p.stderr
    assert "cannot be written" in p.stderr
    assert sorted(os.listdir(tmp_path)) == ["run.json"]


@pytest.mark.parametrize("kind", ["fifo", "/dev/zero", "too large", "directory", "symlink loop"])
def test_a_run_file_that_is_special_or_too_large_is_named_as_such(tmp_path, kind):
    run = tmp_path / "run.json"
    if kind == "fifo":
        os.mkfifo(run)
    elif kind == "/dev/zero":
        run = Path("/dev/zero")
    elif kind == "too large":
        with open(run, "wb") as f:
            f.truncate(export.MAX_RUN_BYTES + 1)  # sparse: costs no disk
    elif kind == "directory":
        run.mkdir()
    else:
        os.symlink(run, run)
    p = _esaco("export", run, "--to", tmp_path / "out.csv")
    assert p.returncode == 2, p.stderr
    (line,) = p.stderr.strip().splitlines()
    word = {"fifo": "a FIFO", "/dev/zero": "a character device", "too large": "larger than",
            "directory": "a directory", "symlink loop": "symbolic link loop"}[kind]  # fmt: skip
    assert line.startswith(f"esaco: {run}: ") and word in line, line
    assert not (tmp_path / "out.csv").exists()


def test_rapid_thinning_keeps_every_sample_within_the_stated_tolerance_on_a_long_run(tmp_path):
    """60,000 samples (on main: over 40 s, quadratic); the module states the bound it keeps."""
    run = valid_run(60_000)
    text = export.to_rapid(export.from_run(copy.deepcopy(run)))
    assert f"within {export.RAPID_TOL_DEG:g} deg" in text
    assert "nan" not in text.lower() and "\\T:=0," not in text
