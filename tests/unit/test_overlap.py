"""`esaco plan` in a cold process plans in a child while it loads the arm stage's libraries
(esaco_tui/overlap.py): the same output as in one process, the same failures, Ctrl-C stops both
processes, and a child that dies is a one-line error. Real processes throughout."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from core import scenario as sc
from esaco_tui import overlap
from tests.unit.test_cli import PAPER, ROOT
from tests.unit.test_planners import WALLED

# The run's own clocks: the only keys allowed to differ between one process and two.
TIMING = {"runtime_s", "arm_s", "grid_s", "arm_mask_s"}

# `esaco ARGS` in a fresh interpreter that says afterwards which modules it loaded itself.
PROBE = """
import contextlib, io, json, sys
from esaco_tui import cli
out = io.StringIO()
with contextlib.redirect_stdout(out):
    code = cli.main(sys.argv[1:])
print(json.dumps({"code": code, "out": out.getvalue(), "modules": sorted(sys.modules)}))
"""


def probe(*args, overlap_env: str | None = None, tmp_path=None, code: str = PROBE, **extra_env):
    env = dict(os.environ, ESACO_SERVER="off", **extra_env)
    env.pop(overlap.ENV, None)
    if overlap_env is not None:
        env[overlap.ENV] = overlap_env
    p = subprocess.run(
        [sys.executable, "-c", code, *map(str, args)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env,
        timeout=600,
    )
    d = json.loads(p.stdout.splitlines()[-1])
    d["stderr"] = p.stderr
    return d


def runs(d) -> list[dict]:
    return [json.loads(line) for line in d["out"].splitlines()]


def same_but_clocks(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    differ = {k for k in a if a[k] != b[k]}
    assert differ <= TIMING, {k: (a[k], b[k]) for k in differ - TIMING}


def test_a_cold_plan_is_planned_in_a_child_and_prints_what_one_process_prints():
    two = probe("plan", PAPER, "--json", "--runs", "2")
    one = probe("plan", PAPER, "--json", "--runs", "2", overlap_env="off")
    assert two["code"] == one["code"] == 0, two["stderr"] + one["stderr"]
    # The colony ran elsewhere: this process never loaded numba, and still printed the runs
    # with their verified motions.
    assert "numba" not in two["modules"] and "numba" in one["modules"]
    assert "toppra" in two["modules"]
    a, b = runs(two), runs(one)
    assert [r["seed"] for r in a] == [1, 2] and all(r["motion"] == "verified" for r in a)
    for ra, rb in zip(a, b, strict=True):
        same_but_clocks(ra, rb)


def test_a_walled_goal_fails_the_same_way_in_the_child(tmp_path):
    f = tmp_path / "walled.toml"
    f.write_text(WALLED)
    two = probe("plan", f, "--json")
    one = probe("plan", f, "--json", overlap_env="off")
    assert two["code"] == one["code"] == 1
    assert "no path" in two["stderr"] and "Traceback" not in two["stderr"]
    assert two["stderr"] == one["stderr"]
    same_but_clocks(runs(two)[0], runs(one)[0])


def test_only_a_cold_process_with_an_arm_stage_splits(tmp_path):
    import numba  # noqa: F401 - as a warm process has it

    assert not overlap.worth_it(sc.load(PAPER))  # nothing to gain
    point = tmp_path / "point.toml"
    point.write_text(PAPER.read_text() + '\n[arm]\npreset = "none"\n')
    code = (
        "import sys; from core import scenario as sc; from esaco_tui import overlap; "
        "print(overlap.worth_it(sc.load(sys.argv[1])), overlap.worth_it(sc.load(sys.argv[2])))"
    )
    env = dict(os.environ)
    env.pop(overlap.ENV, None)
    p = subprocess.run(
        [sys.executable, "-c", code, str(PAPER), str(point)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env,
        timeout=120,
    )
    assert p.stdout.split() == ["True", "False"], p.stderr
    p = subprocess.run(
        [sys.executable, "-c", code, str(PAPER), str(point)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=dict(env, ESACO_OVERLAP="off"),
        timeout=120,
    )
    assert p.stdout.split() == ["False", "False"], p.stderr


def test_a_child_that_ends_without_a_result_is_a_one_line_error():
    from multiprocessing.connection import Pipe

    recv_end, send_end = Pipe(duplex=False)
    pid = os.fork()
    if pid == 0:  # a planning child that dies before it sends anything
        os._exit(3)
    send_end.close()
    child = overlap.PlanningChild(sc.load(PAPER), pid, recv_end)
    child._ready = True  # what this process loads for the arm stage is not what is tested
    with pytest.raises(overlap.ChildFailed, match=r"ended without a result \(exit status 3\)"):
        child.next()
    child.close()


def test_an_error_in_the_child_is_raised_here_as_it_would_be_in_one_process():
    from multiprocessing.connection import Pipe

    recv_end, send_end = Pipe(duplex=False)
    send_end.send(("error", ValueError("bad cell 7")))
    send_end.close()
    child = overlap.PlanningChild(sc.load(PAPER), None, recv_end)
    child._ready = True
    with pytest.raises(ValueError, match="bad cell 7"):
        child.next()


def test_a_ctrl_c_the_child_alone_got_stops_the_command_too():
    # SIGINT to the whole process group reaches this process as well; this is the child's word
    # for it when it alone was interrupted.
    from multiprocessing.connection import Pipe

    recv_end, send_end = Pipe(duplex=False)
    send_end.send(("cancelled", None))
    send_end.close()
    child = overlap.PlanningChild(sc.load(PAPER), None, recv_end)
    child._ready = True
    with pytest.raises(KeyboardInterrupt):
        child.next()


def test_ctrl_c_stops_the_command_and_its_planning_child():
    env = dict(os.environ, ESACO_SERVER="off")
    env.pop(overlap.ENV, None)
    p = subprocess.Popen(
        [sys.executable, "-m", "esaco_tui.cli", "plan", str(PAPER), "--runs", "1000", "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
        env=env,
        start_new_session=True,  # its own process group, as a terminal's foreground job
    )
    try:
        first = p.stdout.readline()  # one run has gone through both processes
        assert json.loads(first)["success"], p.stderr.read() if p.poll() is not None else first
        children = _children(p.pid)
        assert children, "no planning child"
        os.killpg(p.pid, signal.SIGINT)  # what Ctrl-C in the terminal does
        out, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert p.returncode == 130, err
    assert err.strip().splitlines()[-1] == "esaco: interrupted"
    assert len(out.splitlines()) < 999
    deadline = time.monotonic() + 30
    while any(_alive(c) for c in children):
        assert time.monotonic() < deadline, "the planning child outlived the command"
        time.sleep(0.1)


def _children(pid: int) -> list[int]:
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as f:
            return [int(c) for c in f.read().split()]
    except OSError:
        return []


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(") ")[-1].split()[0] != "Z"
    except OSError:
        return False


def test_the_servers_warm_up_plans_in_its_own_process():
    # A server warmed up in a child would have nothing warm to fork its runs from: every served
    # plan would load numba again (it did, 1.1-1.4 s a served plan instead of 0.3-0.5 s).
    code = (
        "import sys; from esaco_tui import serve; serve._warm_up(lambda m: None); "
        "print('numba' in sys.modules, 'toppra' in sys.modules)"
    )
    env = dict(os.environ, ESACO_SERVER="off")
    env.pop(overlap.ENV, None)
    p = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env,
        timeout=600,
    )
    assert p.stdout.split()[-2:] == ["True", "True"], p.stderr


def test_a_fork_that_fails_leaves_the_runs_to_this_process(monkeypatch):
    def no_fork():
        raise BlockingIOError(11, "Resource temporarily unavailable")

    monkeypatch.setattr(overlap, "worth_it", lambda scenario: True)
    monkeypatch.setattr(os, "fork", no_fork)
    assert overlap.start(sc.load(PAPER), [1]) is None


# `esaco plan ARGS` whose arm stage's libraries load only once the child is through its first
# run (and has sent its approach, on the built kernels), so that the child is surely ahead, and
# a note of where the board motion's approach was found.
SLOW_PARENT = """
import contextlib, io, json, os, sys, tempfile, time
from core import pipeline
from core.arm import motion, pipeline as arm_pipeline
from esaco_tui import cli, overlap
seen = {"kept": 0, "found_here": 0}
flag = os.path.join(tempfile.mkdtemp(), "child-ahead")
real_plan_half, real_send = pipeline.plan_half, overlap._send_approach
real_preload, real_keep, real_prepare = arm_pipeline.preload, motion.keep_leg, motion.prepare_approach
def plan_half(*a, **k):  # the child's: on the JIT, the flag after its first run
    r = real_plan_half(*a, **k)
    if os.environ["ESACO_KERNELS"] == "jit":
        open(flag, "a").close()
    return r
def send(*a, **k):  # the child's, on the built kernels: the flag once its approach is sent
    try:
        return real_send(*a, **k)
    finally:
        open(flag, "a").close()
def preload():  # this process's: waits for the flag (at most a minute)
    for _ in range(6000):
        if os.path.exists(flag):
            break
        time.sleep(0.01)
    real_preload()
pipeline.plan_half, overlap._send_approach = plan_half, send
def keep(entry):
    seen["kept"] += 1
    real_keep(entry)
def prepare(*a, **k):
    seen["found_here"] += 1
    return real_prepare(*a, **k)
arm_pipeline.preload, motion.keep_leg, motion.prepare_approach = preload, keep, prepare
out = io.StringIO()
with contextlib.redirect_stdout(out):
    code = cli.main(sys.argv[1:])
print(json.dumps({"code": code, "out": out.getvalue(), **seen}))
"""


@pytest.mark.parametrize("kernels", ["aot", "jit"])
def test_the_child_ahead_finds_the_board_motions_approach_for_the_command(kernels):
    d = probe("plan", PAPER, "--json", "--runs", "2", code=SLOW_PARENT, ESACO_KERNELS=kernels)
    assert d["code"] == 0, d["stderr"]
    if kernels == "aot":  # the child, on the kernels compiled ahead of time, sent it
        assert (d["kept"], d["found_here"]) == (1, 0)
    else:  # a child on numba's JIT has no time to spare: the command finds it, as before
        assert (d["kept"], d["found_here"]) == (0, 1)
    one = probe("plan", PAPER, "--json", "--runs", "2", overlap_env="off")
    a, b = [json.loads(line) for line in d["out"].splitlines()], runs(one)
    assert all(r["motion"] == "verified" for r in a)
    for ra, rb in zip(a, b, strict=True):
        same_but_clocks(ra, rb)  # the same motion: approach_s, samples, clearance, duration
