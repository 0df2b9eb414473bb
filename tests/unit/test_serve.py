"""`esaco serve`: a served `esaco plan` is the same command as one in its own process (same
output, same errors, same exit status), is used only for the same sources and import
environment, hears Ctrl-C, and reports a worker that died. Real processes, a real socket."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from esaco_tui import serve

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenarios" / "paper-3-obstacles.toml"
ESACO = [sys.executable, "-m", "esaco_tui.cli"]
STATUS = "import json; from esaco_tui import serve; print(json.dumps(serve.control('status')))"
TIMING = {"runtime_s", "arm_s"}  # wall-clock figures: the only keys allowed to differ


def env_for(sock_dir: Path, **extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "ESACO_SERVER"}
    # the test process's own environment (so that it, too, finds the server: the app test);
    # "manual": a plan that finds no server starts none, unless a test asks for "auto"
    env.update(ESACO_SERVER="manual", ESACO_SERVER_DIR=str(sock_dir))
    env.update(extra)
    return env


def esaco(env, *args, timeout=300):
    return subprocess.run(
        [*ESACO, *map(str, args)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def status(env) -> dict | None:
    """The server's own answer to `status` (pid, served count, running children), or None."""
    p = subprocess.run(
        [sys.executable, "-c", STATUS],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout)


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    sock_dir = tmp_path_factory.mktemp("srv")
    env = env_for(sock_dir)
    p = esaco(env, "serve", "--detach", "--idle", "300", timeout=600)
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("esaco serve: ready, pid ")
    yield env
    esaco(env, "serve", "--stop", timeout=60)


def served(env) -> int:
    info = status(env)
    assert info is not None, "the server is gone"
    return info["served"]


def test_a_served_plan_prints_what_its_own_process_prints(server):
    before = served(server)
    a = esaco(server, "plan", PAPER, "--json", "--seed", "3")
    assert served(server) == before + 1  # it really went through the server
    b = esaco(server, "plan", PAPER, "--json", "--seed", "3", "--no-server")
    assert served(server) == before + 1  # and --no-server did not
    assert a.returncode == b.returncode == 0, (a.stderr, b.stderr)
    ja, jb = json.loads(a.stdout), json.loads(b.stdout)
    assert ja.keys() == jb.keys()
    assert {k: v for k, v in ja.items() if k not in TIMING} == {
        k: v for k, v in jb.items() if k not in TIMING
    }
    assert a.stderr == b.stderr


def test_the_table_and_the_exit_status_of_a_failed_plan_come_through(server, tmp_path):
    walled = tmp_path / "walled.toml"
    text = PAPER.read_text()
    # a wall across the whole workspace between start and goal: no path (exit 1)
    walled.write_text(
        text + '\n[[obstacles]]\nname = "WALL"\nmin = [12, 0, 0]\nmax = [13, 25, 25]\n'
    )
    before = served(server)
    a = esaco(server, "plan", walled, "--iterations", "3")
    assert served(server) == before + 1
    b = esaco(server, "plan", walled, "--iterations", "3", "--no-server")
    assert a.returncode == b.returncode == 1
    assert a.stdout.splitlines()[0] == b.stdout.splitlines()[0]
    assert a.stderr == b.stderr and a.stderr.count("\n") == 1


@pytest.mark.parametrize(
    "case",
    [
        ("missing", None),
        ("garbled", 'format = "esaco-scenario/1"\n[workspace\nmin = 0\n'),
        ("usage", None),
    ],
    ids=lambda c: c[0],
)
def test_bad_input_gets_the_same_one_line_and_exit_2(server, tmp_path, case):
    name, text = case
    path = tmp_path / f"{name}.toml"
    if text is not None:
        path.write_text(text)
    args = [path] if name != "usage" else [PAPER, "--runs", "many"]
    a = esaco(server, "plan", *args)
    b = esaco(server, "plan", *args, "--no-server")
    assert a.returncode == b.returncode == 2
    assert a.stderr == b.stderr and "Traceback" not in a.stderr
    if name != "usage":
        assert a.stderr.count("\n") == 1 and str(path) in a.stderr


def test_another_import_environment_is_not_served(server):
    before = served(server)
    other = dict(server, NUMBA_WARNINGS="0")  # read when numba is imported: another warm state
    p = esaco(other, "plan", PAPER, "--json", "--iterations", "5")
    assert p.returncode == 0, p.stderr
    assert served(server) == before


def long_served_plan(server, act):
    """Start a long `esaco plan` through the server, wait for its child, call `act(client,
    child_pid)`, and return (exit status, stdout, stderr) of the client."""
    client = subprocess.Popen(
        [*ESACO, "plan", str(PAPER), "--runs", "1000"],
        cwd=ROOT,
        env=server,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 120
        while not status(server)["children"]:
            assert time.monotonic() < deadline and client.poll() is None
            time.sleep(0.2)
        act(client, status(server)["children"][0])
        out, err = client.communicate(timeout=120)
    finally:
        client.kill()
    return client.returncode, out, err


def test_ctrl_c_stops_the_served_run_and_says_so(server):
    seen = []

    def interrupt(client, child):
        seen.append(child)
        client.send_signal(signal.SIGINT)

    code, out, err = long_served_plan(server, interrupt)
    assert code == 130, err
    assert err.strip().splitlines()[-1] == "esaco: interrupted"
    assert "successes" not in out  # stopped long before its 1000 runs
    deadline = time.monotonic() + 60
    while seen[0] in status(server)["children"]:
        assert time.monotonic() < deadline, "the served run outlived its Ctrl-C"
        time.sleep(0.2)


def test_a_worker_killed_by_a_signal_is_reported_by_its_status(server):
    code, _out, _err = long_served_plan(server, lambda client, child: os.kill(child, 9))
    assert code == 128 + signal.SIGKILL
    assert status(server) is not None  # the server itself lives on


def test_the_key_follows_the_sources_and_the_import_environment(tmp_path, monkeypatch):
    for pkg in serve.PACKAGES:
        (tmp_path / pkg).mkdir()
        (tmp_path / pkg / "m.py").write_text("x = 1\n")
    monkeypatch.setattr(serve, "root", lambda: tmp_path)
    env = {"HOME": "/x"}
    k0 = serve.server_key(env)
    assert serve.server_key(dict(env, HOME="/y", ESACO_THREADS="1")) == k0  # read per run
    assert serve.server_key(dict(env, NUMBA_NUM_THREADS="1")) != k0
    (tmp_path / "core" / "m.py").write_text("x = 22\n")
    k1 = serve.server_key(env)
    assert k1 != k0
    (tmp_path / "hil" / "new.py").write_text("")
    assert serve.server_key(env) != k1


def test_status_and_stop_without_a_server_say_so(tmp_path):
    env = env_for(tmp_path / "none")
    for flag in ("--status", "--stop"):
        p = esaco(env, "serve", flag, timeout=60)
        assert p.returncode == 1
        assert p.stdout.startswith("esaco serve: no server for these sources")


def test_the_apps_planning_process_is_forked_warm_and_plans_the_same(server, monkeypatch):
    from core import scenario as sc
    from esaco_tui.data.planning import PlanningProcess

    s = sc.load(PAPER)
    runs = {}
    for use_server in (True, False):
        if use_server:
            monkeypatch.setenv("ESACO_SERVER_DIR", server["ESACO_SERVER_DIR"])
            monkeypatch.delenv("ESACO_SERVER", raising=False)
        else:
            monkeypatch.setenv("ESACO_SERVER", "off")
        before = status(server)["served"]
        proc = PlanningProcess()
        try:
            seen = []
            proc.start(s)
            run = proc.plan(
                s, "esaco", 4, on_progress=lambda it, of, best, seen=seen: seen.append(it)
            )
            assert proc.served is use_server
            assert status(server)["served"] == before + (1 if use_server else 0)
            assert seen and seen[-1] == s.planner.iterations  # progress crosses the socket
        finally:
            proc.close()
        runs[use_server] = run
    a, b = runs[True].result, runs[False].result
    assert a.success and b.success
    assert a.path_length == b.path_length
    assert (a.path == b.path).all()


def test_a_socket_folder_others_can_enter_is_not_trusted(server):
    # a client hands over its environment and its terminal: only to a server in a folder that
    # is this user's alone (and, checked after connecting, running as this user)
    folder = Path(server["ESACO_SERVER_DIR"])
    before = served(server)
    folder.chmod(0o755)
    try:
        p = esaco(server, "plan", PAPER, "--json", "--iterations", "5")
        assert p.returncode == 0, p.stderr
        assert status(server) is None  # nor does --status talk to it
    finally:
        folder.chmod(0o700)
    assert served(server) == before  # it planned in its own process
    sock = next(folder.glob("serve-*.sock"))
    assert serve.trusted(sock)
    assert not serve.trusted(folder / "missing.sock")


def wait_for_server(env, timeout_s: float = 300.0) -> dict:
    """The status of the server that comes up in env's folder (a hang guard, not a timing)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        info = status(env)
        if info is not None:
            return info
        time.sleep(0.2)
    raise AssertionError(f"no server answered in {env['ESACO_SERVER_DIR']}")


def test_a_plan_that_finds_no_server_starts_one_and_the_next_plan_is_served(tmp_path):
    folder = tmp_path / "auto"
    env = env_for(folder, ESACO_SERVER="auto")
    a = esaco(env, "plan", PAPER, "--json", "--seed", "2")
    assert a.returncode == 0, a.stderr
    assert a.stderr == ""  # not a terminal: the notice is for people, not for logs
    try:
        info = wait_for_server(env)
        assert info["served"] == 0
        b = esaco(env, "plan", PAPER, "--json", "--seed", "2")
        assert b.returncode == 0, b.stderr
        assert served(env) == 1  # the second plan went through the server it started
        ja, jb = json.loads(a.stdout), json.loads(b.stdout)
        assert {k: v for k, v in ja.items() if k not in TIMING} == {
            k: v for k, v in jb.items() if k not in TIMING
        }
        # a served plan starts nothing more: still the one server, no second log line of one
        assert status(env)["pid"] == info["pid"]
    finally:
        esaco(env, "serve", "--stop", timeout=60)


@pytest.mark.parametrize("how", ["manual", "off", "--no-server", "check"])
def test_nothing_starts_a_server_when_told_not_to_or_for_a_command_it_does_not_run(tmp_path, how):
    folder = tmp_path / "none"
    env = env_for(folder, ESACO_SERVER=how if how in ("manual", "off") else "auto")
    if how == "check":
        args = ["check", PAPER]
    else:
        args = [
            "plan",
            PAPER,
            "--iterations",
            "3",
            *(["--no-server"] if how == "--no-server" else []),
        ]
    p = esaco(env, *args)
    assert p.returncode == 0, p.stderr
    # a start writes its log beside the socket before it launches anything
    assert not folder.exists() or not list(folder.glob("serve-*.log"))


def test_two_servers_started_at_once_for_the_same_sources_leave_one(tmp_path):
    env = env_for(tmp_path / "race")
    cmd = [*ESACO, "serve", "--idle", "300"]
    procs = [
        subprocess.Popen(
            cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        for _ in range(2)
    ]
    try:
        info = wait_for_server(env)
        loser = [p for p in procs if p.pid != info["pid"]]
        assert len(loser) == 1
        _out, err = loser[0].communicate(timeout=120)
        assert loser[0].returncode == 2
        assert err.count("\n") == 1 and "already starting or running" in err
    finally:
        esaco(env, "serve", "--stop", timeout=60)
        for p in procs:
            try:
                p.communicate(timeout=120)
            except subprocess.TimeoutExpired:
                p.kill()


REAPED = r"""
import os, sys, time
from esaco_tui import serve
assert serve.start_in_background(["plan"])
deadline = time.monotonic() + 300
while serve.control("status") is None:
    assert time.monotonic() < deadline, "no server came up"
    time.sleep(0.2)
pid = serve.control("stop")["pid"]
deadline = time.monotonic() + 60
while os.path.exists(f"/proc/{pid}"):  # a zombie keeps its /proc entry (State: Z)
    assert time.monotonic() < deadline, open(f"/proc/{pid}/status").read().splitlines()[2]
    time.sleep(0.1)
print("reaped", pid)
"""


def test_a_server_started_by_a_long_lived_process_is_reaped_when_it_exits(tmp_path):
    # the app outlives its server's idle exit: the server must not stay behind as a zombie
    env = env_for(tmp_path / "reap", ESACO_SERVER="auto")
    p = subprocess.run(
        [sys.executable, "-c", REAPED],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("reaped ")
