"""The real app, driven to a moving arm, for the exit tests (tests/tui/test_exits.py).

`python -m tests.tui.exit_driver SCENARIO PORT RECORD_DIR NOTES [--fault]` starts `esaco-tui`'s
app in this process's terminal (a tmux pane), connected to the board on PORT with recording on;
plans A* once, arms, sends, and writes `moving` to the NOTES file once the board is MOVING. The
test then ends the app its own way (a key, a signal, the terminal closing). With `--fault`, the
send worker raises after its segments are acknowledged (the board still runs its queue): the
app's one worker-failure handler must STOP the board; `faulted` is written once it has.
"""

from __future__ import annotations

import asyncio
import os
import sys
from pathlib import Path

from textual.widgets import Input, SelectionList

from esaco_tui.app import EsacoApp, finish
from esaco_tui.data import board_session
from esaco_tui.data.document import ScenarioDocument


class InjectedFault(RuntimeError):
    pass


def inject_fault() -> None:
    real = board_session.BoardSession.send

    def send(self, *a, **kw):
        real(self, *a, **kw)  # every segment acknowledged: the arm runs its queue now
        raise InjectedFault("injected after the send, while the arm moves")

    board_session.BoardSession.send = send


class DrivenApp(EsacoApp):
    CSS_PATH = str(Path(sys.modules[EsacoApp.__module__].__file__).with_name("app.tcss"))

    def __init__(self, notes: Path, **kw) -> None:
        super().__init__(**kw)
        self.notes = notes

    def note(self, text: str) -> None:
        with self.notes.open("a") as f:
            f.write(text + "\n")

    def on_ready(self) -> None:
        self.run_worker(self._drive(), group="driver")

    async def _until(self, cond, timeout: float, what: str) -> None:
        loop = asyncio.get_running_loop()
        end = loop.time() + timeout
        while not cond():
            if loop.time() > end:
                self.note(f"timeout {what}")
                return
            await asyncio.sleep(0.05)

    async def _drive(self) -> None:
        sl = self.query_one("#planners", SelectionList)
        sl.deselect_all()
        sl.select("astar")
        self.query_one("#runs-per-planner", Input).value = "1"
        board = self.board_tab
        await self._until(lambda: board.telemetry is not None, 60, "connect")
        await self.action_run()
        runs = self.runs_tab.runs
        await self._until(lambda: runs and runs[0].motion is not None, 120, "plan")
        self.action_tab("board")
        board.action_arm()
        await self._until(lambda: board.session.cell is not None, 20, "arm")
        await self._until(lambda: board.telemetry.state == "IDLE", 20, "idle")
        board.action_send()
        await self._until(
            lambda: board.telemetry is not None and board.telemetry.state == "MOVING", 30, "move"
        )
        # A second of motion (the whole is about 3 s) before the test ends the app, so the board
        # recording holds several STATUS readings beside the commanded samples on a busy machine.
        await asyncio.sleep(1.0)
        self.note("moving")
        await self._until(lambda: not board.session.connected, 60, "fault")
        if self.board_session.board is None and board.telemetry is None:
            self.note("faulted")


def main(argv: list[str]) -> int:
    scenario, port, record_dir, notes = argv[:4]
    if "--fault" in argv:
        inject_fault()
    app = DrivenApp(
        Path(notes),
        document=ScenarioDocument.open(scenario),
        board_target=port,
        connect=True,
        record_dir=record_dir,
        record=True,
    )
    Path(notes).write_text(f"pid {os.getpid()}\n")
    try:
        app.run()
    finally:
        app.board_session.shutdown(app.exit_reason or "the app ended")
    return app.return_code or 0


if __name__ == "__main__":
    finish(main(sys.argv[1:]))  # as `esaco-tui` ends (esaco_tui.app.run_main)
