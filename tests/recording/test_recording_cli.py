"""`esaco plan ... --record FILE.rrd` as a user runs it: the file passes `rerun rrd verify`, holds
every run under its own entity path, and survives Ctrl-C (and even SIGKILL) halfway."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from esaco_tui.cli import main
from tests.recording import readback
from tests.recording.conftest import PAPER, REPO

BIN = Path(sys.executable).parent
ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}


def _default_sigint() -> None:
    # a child of a shell that ignores SIGINT (a background job) would inherit SIG_IGN
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_esaco_plan_record_leaves_a_file_that_rerun_rrd_verify_accepts(tmp_path):
    (tmp_path / "scenarios").symlink_to(REPO / "scenarios")
    cmd = "esaco plan scenarios/paper-3-obstacles.toml --record out.rrd".split()
    done = subprocess.run(
        [str(BIN / cmd[0]), *cmd[1:]],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        env=ENV,
        timeout=120,
    )
    # 0: path found; 1: the planner or the arm stage found none (said on one line): either
    # way the run is recorded
    assert done.returncode in (0, 1), done.stderr
    assert "Traceback" not in done.stderr and "internal error" not in done.stderr
    verify = subprocess.run(
        [str(BIN / "rerun"), "rrd", "verify", "out.rrd"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert verify.returncode == 0, verify.stdout + verify.stderr
    assert "verified without error" in verify.stdout + verify.stderr
    out = tmp_path / "out.rrd"
    got = readback.entities(out)
    assert {"/cell/obstacles", "/runs/esaco-1/summary"} <= got
    if done.returncode == 0:
        assert {"/runs/esaco-1/path", "/runs/esaco-1/convergence"} <= got
    if "/runs/esaco-1/arm/links" in got:  # the arm model gave a trajectory: the arm drawn by FK
        _, strips = readback.rows(out, "/runs/esaco-1/arm/links", "LineStrips3D:strips", "time")
        _, path = readback.rows(out, "/runs/esaco-1/path", "LineStrips3D:strips")
        tcp = np.array([s[0][-1] for s in strips])  # the last point of each arm is the TCP
        path = np.asarray(path[0][0])
        np.testing.assert_allclose(tcp[[0, -1]], path[[0, -1]], atol=1e-3)  # start, goal
        gap = np.linalg.norm(tcp[:, None, :] - path[None, :, :], axis=2).min(axis=1)
        assert gap.max() < 0.5  # cm: the gripper follows the planned path
        _, q1 = readback.scalars(out, "/runs/esaco-1/joints/q1", "time")
        assert len(q1) == len(strips)


def test_every_run_of_one_invocation_goes_into_the_file_under_its_own_path(tmp_path, capsys):
    out = tmp_path / "runs.rrd"
    rc = main(
        [
            "plan",
            str(PAPER),
            "-a",
            "aco",
            "--seed",
            "4",
            "--runs",
            "2",
            "--json",
            "--iterations",
            "10",
            "--record",
            str(out),
        ]
    )
    assert rc == 0
    lines = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    got = readback.entities(out)
    for d in lines:
        run = f"aco-{d['seed']}"
        assert f"/runs/{run}/path" in got
        _, strips = readback.rows(out, f"/runs/{run}/path", "LineStrips3D:strips")
        np.testing.assert_allclose(strips[0][0], d["path_cm"], atol=1e-5)
    assert {d["seed"] for d in lines} == {4, 5}


@pytest.mark.parametrize(
    "target, message",
    [("nowhere/x.rrd", "folder {d}/nowhere does not exist"), ("x.json", "must end in .rrd")],
)
def test_record_into_a_missing_folder_is_one_line_and_exit_2(tmp_path, capsys, target, message):
    rc = main(["plan", str(PAPER), "--record", str(tmp_path / target)])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert err.startswith("esaco plan: --record ") and message.format(d=tmp_path) in err
    assert "\n" not in err and "Traceback" not in err


def _start_many_runs(tmp_path, scenario: Path) -> tuple[subprocess.Popen, Path]:
    out = tmp_path / "halfway.rrd"
    p = subprocess.Popen(
        [
            str(BIN / "esaco"),
            "plan",
            str(scenario),
            "--runs",
            "1000",
            "--json",
            "--record",
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
        preexec_fn=_default_sigint,
    )
    return p, out


def _wait_for_runs(p: subprocess.Popen, n: int, timeout_s: float = 120) -> list[dict]:
    """The first n JSON lines (each printed after its run was recorded and flushed)."""
    deadline = time.monotonic() + timeout_s
    seen = []
    while len(seen) < n:
        assert time.monotonic() < deadline, "the recording subprocess printed too few runs"
        line = p.stdout.readline()
        assert line, f"esaco plan ended early: {p.stderr.read()}"
        seen.append(json.loads(line))
    return seen


@pytest.mark.parametrize("how", ["SIGINT", "SIGKILL"])
def test_a_recording_killed_halfway_still_reads_with_what_was_logged(
    tmp_path, how, point_only_scenario
):
    """Ctrl-C closes the file properly (footer, final blueprint); even SIGKILL leaves a file
    whose every flushed run reads back (through the stream reader, there being no footer)."""
    p, out = _start_many_runs(tmp_path, point_only_scenario)
    try:
        seen = _wait_for_runs(p, 3)
        p.send_signal(getattr(signal, how))
        rest, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    if how == "SIGINT":
        assert p.returncode == 130 and "esaco: interrupted" in err
        footer = True  # read through .store(): needs the footer close() writes
        assert readback.blueprint_views(out)
    else:
        assert p.returncode == -signal.SIGKILL
        footer = False
    printed = seen + [json.loads(x) for x in rest.splitlines() if x.strip()]
    got = readback.entities(out, footer=footer)
    runs = {e.split("/")[2] for e in got if e.startswith("/runs/")}
    assert len(runs) < 1000  # it was stopped halfway
    for d in printed:  # every run printed was recorded before, and reads back equal
        run = f"esaco-{d['seed']}"
        assert run in runs
        _, strips = readback.rows(out, f"/runs/{run}/path", "LineStrips3D:strips", footer=footer)
        np.testing.assert_allclose(strips[0][0], d["path_cm"], atol=1e-5)


CHILD = """
import sys, time
import numpy as np
from core.recording import Recorder
rec = Recorder(sys.argv[1], handle_sigint=True)
run = rec.new_run("demo", 1)
rec.trajectory(run, np.arange(5.0), np.zeros((5, 6)))
print("logged", flush=True)
time.sleep(60)
rec.log_more_that_never_happens()
"""


def test_the_recorders_own_sigint_handler_closes_the_file_then_interrupts(tmp_path):
    out = tmp_path / "own.rrd"
    p = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
        cwd=REPO,
        preexec_fn=_default_sigint,
    )
    try:
        assert p.stdout.readline().strip() == "logged"
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert "KeyboardInterrupt" in err  # it goes on to interrupt the program as usual
    got = readback.entities(out)  # .store(): the footer was written by the handler
    assert {f"/runs/demo-1/joints/{q}" for q in ("q1", "q6")} <= got
    assert readback.blueprint_views(out)[0]["timeline"] == "time"
