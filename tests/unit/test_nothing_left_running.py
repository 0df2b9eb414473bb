"""Nothing the product starts outlives the command that started it (no settings given): after
the real `esaco plan`, `esaco check` and `esaco-tui` (opened on a terminal, a plan run, quit),
no process they started is left, found by a marker in the environment every child inherits
and by the command's session (a daemon that clears its environment keeps its session unless it
calls setsid, and one that calls setsid keeps the marker)."""

from __future__ import annotations

import fcntl
import os
import pty
import re
import select
import struct
import subprocess
import sys
import termios
import time
import uuid
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenarios" / "paper-3-obstacles.toml"
BIN = Path(sys.executable).parent
GRACE_S = 3.0  # a child may take this long to see its parent gone (multiprocessing's helper)


def _env(marker: str) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("ESACO_", "NUMBA_"))}
    env["ESACO_TEST_MARKER"] = marker
    return env


def _ours(marker: str, sid: int) -> list[str]:
    """The processes (pid and command line) that carry `marker` or belong to session `sid`."""
    found = []
    needle = f"ESACO_TEST_MARKER={marker}".encode()
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            environ = (entry / "environ").read_bytes()
            session = os.getsid(int(entry.name))
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except (OSError, ProcessLookupError):
            continue  # gone, or another user's
        if needle in environ.split(b"\0") or session == sid:
            found.append(f"{entry.name}: {cmdline.strip()}")
    return found


def _left_after(marker: str, sid: int) -> list[str]:
    deadline = time.monotonic() + GRACE_S
    while True:
        left = _ours(marker, sid)
        if not left or time.monotonic() > deadline:
            return left
        time.sleep(0.05)


@pytest.fixture(autouse=True)
def _linux_proc():
    if not Path("/proc/self/environ").exists():
        pytest.skip("needs /proc")


@pytest.mark.parametrize("command", [["plan", str(PAPER)], ["check", str(PAPER)]])
def test_an_esaco_command_leaves_no_process_behind(command, tmp_path):
    marker = uuid.uuid4().hex
    p = subprocess.Popen(
        [str(BIN / "esaco"), *command],
        cwd=tmp_path,
        env=_env(marker),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    sid = p.pid  # the session leader's pid is the session's id
    out, err = p.communicate(timeout=600)
    assert p.returncode == 0, err.decode()
    assert out  # it did its work
    assert _left_after(marker, sid) == []


_ESCAPES = re.compile(rb"\x1b\[[0-9;?<>=$]*[a-zA-Z~]")


def _read_until(fd: int, want: bytes, timeout: float, seen: bytearray) -> bool:
    """Read the terminal into `seen` until its text (escape sequences left out) holds `want`."""
    deadline = time.monotonic() + timeout
    while want not in _ESCAPES.sub(b"", seen):
        left = deadline - time.monotonic()
        if left <= 0:
            return False
        ready, _, _ = select.select([fd], [], [], min(left, 0.2))
        if ready:
            try:
                seen += os.read(fd, 65536)
            except OSError:  # the app closed its terminal
                return want in _ESCAPES.sub(b"", seen)
    return True


def test_the_app_opened_planned_and_quit_leaves_no_process_behind(tmp_path):
    """The real `esaco-tui` on a pseudo-terminal: it opens the paper scene, ctrl+r plans it (its
    planning process, multiprocessing's helper), ctrl+q quits; then none of them is left."""
    marker = uuid.uuid4().hex
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 120, 0, 0))
    env = dict(_env(marker), TERM="xterm-256color")
    p = subprocess.Popen(
        [str(BIN / "esaco-tui"), str(PAPER), "--record-dir", str(tmp_path / "rec")],
        cwd=tmp_path,
        env=env,
        stdin=slave,
        stdout=slave,
        stderr=slave,
        start_new_session=True,
        close_fds=True,
    )
    os.close(slave)
    sid = p.pid
    seen = bytearray()
    try:
        # the footer drawn: the app is up (its planning process starts beside it)
        assert _read_until(master, b"Cancel runs", 120, seen), bytes(seen[-2000:])
        time.sleep(1.0)
        os.write(master, b"\x12")  # ctrl+r: run the selected planners
        del seen[:]
        planned = _read_until(master, b"done", 300, seen)  # the runs' progress bar: 100% done
        assert planned, bytes(seen[-2000:])
        os.write(master, b"\x11")  # ctrl+q
        deadline = time.monotonic() + 60
        while p.poll() is None and time.monotonic() < deadline:
            _read_until(master, b"\0never", 0.2, seen)  # keep the terminal drained
        assert p.poll() is not None, "the app did not quit on ctrl+q"
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
        os.close(master)
    assert _left_after(marker, sid) == []
