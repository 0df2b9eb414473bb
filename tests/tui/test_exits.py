"""Every way out of the app stops the arm: the real app in a real terminal (a tmux pane), on the
simulated Uno (the real firmware in simavr, started here so that it outlives the app), a send
under way; then quit (ctrl+q), Ctrl-C, SIGTERM, SIGHUP (the terminal closed), or a worker that
raises during the send. Afterwards the board is STOPPED by the STOP byte (not HOLD for host
silence, which is what a vanished host gets), and the board recording is complete
(`rerun rrd verify`). Skipped when tmux or the firmware toolchain is missing."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

from tests.tui.conftest import REPO

pytestmark = [
    pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed"),
    pytest.mark.skipif(
        shutil.which("make") is None or shutil.which("avr-gcc") is None,
        reason="the simulated Uno needs make and avr-gcc (./dev.sh setup installs them)",
    ),
]

RERUN = Path(sys.executable).parent / "rerun"


class Uno:
    """The simulated Uno that outlives the app: no reset when its port is opened again (a
    real Uno's DTR auto-reset would clear the state the test reads)."""

    def __init__(self) -> None:
        from hil.sim import SimulatedUno

        self.sim = SimulatedUno.with_firmware(reset_on_open=False)
        self.port = self.sim.port

    def connect(self):
        from hil.board import Board

        return Board.connect(self.port, hello_timeout_s=0.5)


@pytest.fixture
def uno():
    u = Uno()
    try:
        yield u
    finally:
        u.sim.close()


def notes_of(path: Path) -> list[str]:
    return path.read_text().splitlines() if path.exists() else []


def wait_note(path: Path, word: str, timeout: float, session: str) -> None:
    deadline = time.monotonic() + timeout
    while word not in notes_of(path):
        if any(n.startswith("timeout") for n in notes_of(path)) or time.monotonic() > deadline:
            screen = subprocess.run(
                ["tmux", "capture-pane", "-t", session, "-p"], capture_output=True, text=True
            ).stdout
            raise AssertionError(f"no {word!r}; notes {notes_of(path)}; the screen:\n{screen}")
        time.sleep(0.1)


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def run_and_end(uno, paper_copy, tmp_path, end, fault: bool = False) -> float:
    """Start the driven app on `uno`, wait until the arm moves, `end(session, pid)`, wait for
    the process to end; returns the seconds from the end's delivery to the process's end."""
    notes = tmp_path / "notes"
    session = f"esaco-exit-{uuid.uuid4().hex[:8]}"
    cmd = [
        sys.executable,
        "-m",
        "tests.tui.exit_driver",
        str(paper_copy),
        uno.port,
        str(tmp_path / "rec"),
        str(notes),
    ] + (["--fault"] if fault else [])
    env = dict(os.environ, TERM="xterm-256color", PYTHONPATH=str(REPO))
    subprocess.run(
        ["tmux", "new-session", "-d", "-s", session, "-x", "120", "-y", "40", "-c", str(REPO)]
        + [" ".join(cmd)],
        check=True,
        env=env,
    )
    try:
        deadline = time.monotonic() + 30
        while not notes_of(notes) and time.monotonic() < deadline:
            time.sleep(0.1)
        pid = int(notes_of(notes)[0].split()[1])
        wait_note(notes, "moving", 240, session)
        if fault:
            wait_note(notes, "faulted", 30, session)
        t0 = time.monotonic()
        end(session, pid)
        deadline = t0 + 30
        while alive(pid) and time.monotonic() < deadline:
            time.sleep(0.02)
        took = time.monotonic() - t0
        assert not alive(pid), "the app did not end"
        return took
    finally:
        subprocess.run(["tmux", "kill-session", "-t", session], capture_output=True)


def assert_stopped_and_recorded(uno, tmp_path) -> None:
    board = uno.connect()
    try:
        st = board.status()
    finally:
        board.link.close()  # not Board.close: nothing more is sent
    assert not uno.sim.sync_events().resets[1:], "the board was reset: its state is lost"
    assert (st.state_name, st.error_name) == ("STOPPED", "STOP_BYTE")
    (rrd,) = (tmp_path / "rec").glob("board-*.rrd")
    assert "paper-3-obstacles" in rrd.name
    r = subprocess.run([str(RERUN), "rrd", "verify", str(rrd)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr + r.stdout
    assert_auditable(rrd)


def assert_auditable(rrd: Path) -> None:
    """The board recording holds, on one timeline, the angles the board reported (measured)
    beside those sent (commanded), the HELLO first, and the STOP as a warning."""
    from tests.recording import readback

    names = readback.entities(rrd)
    (root,) = {n.split("/board/")[0] for n in names if "/board/measured/" in n}
    t_meas, _ = readback.scalars(rrd, f"{root}/board/measured/q1", "time")
    t_cmd, _ = readback.scalars(rrd, f"{root}/board/commanded/q1", "time")
    assert len(t_meas) > 5 and len(t_cmd) > 5
    assert t_meas[0] < t_cmd[0] < t_meas[-1]  # the same timeline: sent while it was read
    _, texts = readback.rows(rrd, f"{root}/board/events", "TextLog:text", "time")
    _, levels = readback.rows(rrd, f"{root}/board/events", "TextLog:level", "time")
    texts = [v[0] if isinstance(v, list) else v for v in texts]
    levels = [v[0] if isinstance(v, list) else v for v in levels]
    assert texts[0].startswith("HELLO: protocol 1, firmware build")
    stops = [lv for tx, lv in zip(texts, levels) if tx.startswith("STOP sent")]
    assert stops and all(lv == "WARN" for lv in stops)


def keys(*k: str):
    def end(session: str, pid: int) -> None:
        subprocess.run(["tmux", "send-keys", "-t", session, *k], check=True)

    return end


def kill(sig: int):
    def end(session: str, pid: int) -> None:
        os.kill(pid, sig)

    return end


def close_terminal(session: str, pid: int) -> None:
    """The terminal goes away: tmux hangs up the pane, the app gets SIGHUP."""
    subprocess.run(["tmux", "kill-session", "-t", session], check=True)


@pytest.mark.parametrize(
    "end",
    [keys("C-q"), keys("C-c"), kill(signal.SIGTERM), close_terminal],
    ids=["quit", "ctrl-c", "sigterm", "sighup"],
)
def test_every_way_out_of_the_app_stops_the_arm_and_closes_the_recording(
    uno, paper_copy, tmp_path, end
):
    took = run_and_end(uno, paper_copy, tmp_path, end)
    print(f"the app ended {took:.2f} s after the exit was delivered")
    assert_stopped_and_recorded(uno, tmp_path)


def test_a_worker_that_raises_during_a_send_stops_the_arm_and_closes_the_recording(
    uno, paper_copy, tmp_path
):
    """The send worker raises once its segments are queued (the arm still runs them): the one
    worker-failure handler STOPs and disconnects; the app is then quit with nothing connected,
    so the STOP the board shows is the handler's."""
    run_and_end(uno, paper_copy, tmp_path, keys("C-q"), fault=True)
    assert_stopped_and_recorded(uno, tmp_path)
