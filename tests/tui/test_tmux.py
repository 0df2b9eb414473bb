"""The app in a real terminal: tmux at 120x40, as an operator starts it.

It shows the paper scene's name and its obstacles' names, ctrl+r produces results, ctrl+q quits
cleanly (exit status 0, no traceback). Skipped only when tmux is not installed.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed")

EXE = Path(sys.executable).parent / "esaco-tui"


def capture(session: str) -> str:
    r = subprocess.run(
        ["tmux", "capture-pane", "-t", session, "-p"], capture_output=True, text=True
    )
    return r.stdout


def wait_screen(session: str, ok, timeout: float, what: str) -> str:
    deadline = time.monotonic() + timeout
    while True:
        screen = capture(session)
        if ok(screen):
            return screen
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}; the screen was:\n{screen}")
        time.sleep(0.2)


def test_app_in_tmux_shows_the_scene_runs_with_ctrl_r_and_quits_cleanly(paper_copy, tmp_path):
    assert EXE.exists(), f"{EXE} missing: run ./dev.sh setup"
    session = f"esaco-tui-test-{uuid.uuid4().hex[:8]}"
    cmd = (
        f"cd {tmp_path} && {EXE} {paper_copy.name} --record-dir rec 2>&1; "
        f'echo "__EXIT__ $?"; sleep 60'
    )
    env = dict(os.environ, TERM="xterm-256color")
    subprocess.run(
        ["tmux", "new-session", "-d", "-s", session, "-x", "120", "-y", "40", cmd],
        check=True,
        env=env,
    )
    try:
        screen = wait_screen(
            session,
            lambda s: (
                "paper-3-obstacles" in s
                and all(n in s for n in ("B1", "B2", "B3"))
                and "f9 STOP" in s
            ),  # the STOP key is in the footer
            60,
            "the paper scene",
        )
        subprocess.run(["tmux", "send-keys", "-t", session, "C-r"], check=True)
        screen = wait_screen(
            session,
            lambda s: (
                sum(
                    line.split()[:1] in (["aco"], ["eaco"], ["esaco"], ["astar"])
                    and "yes" in line.split()
                    for line in s.splitlines()
                )
                >= 2
            ),
            90,
            "result rows in the runs table",
        )
        assert "Runs (Table 4)" in screen
        # quit while the remaining runs may still be going: the worker is cancelled, no trace
        subprocess.run(["tmux", "send-keys", "-t", session, "C-q"], check=True)
        screen = wait_screen(session, lambda s: "__EXIT__" in s, 30, "the app to exit")
        assert "__EXIT__ 0" in screen
        assert "Traceback" not in screen and "Error" not in screen, screen
    finally:
        subprocess.run(["tmux", "kill-session", "-t", session], capture_output=True)
