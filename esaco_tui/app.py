"""`esaco-tui [SCENARIO]`: edit a scenario, run the planners, compare, drive the board.

Textual is imported here, in the tabs and in the widgets only: `esaco` (the CLI), `core/`, `hil/`
and `esaco_tui/data/` never import it. The app lays out the three tabs (esaco_tui/tabs/: one
widget per tab, each owning its state and workers) beside the cell views, routes the keys, and
joins the tabs: the run chosen in the runs tab is drawn in the views and is what the board tab
sends. Every blocking call runs in a thread worker that reports through messages
(esaco_tui/messages.py); a worker that raises is handled in one place, `_worker_failed`.

The cell shown (`cell`, esaco_tui.data.runs.Cell) is the digest of the scenario being edited;
runs of other cells are stale (Table 4, the views) and never sent. Every way out of the app
ends in `BoardSession.shutdown` (STOP, the board recording closed complete, the port closed):
ctrl+q and the palette's Quit, ctrl+c (STOP at once, then quit), SIGTERM, SIGHUP, SIGINT, a
board worker that raised (STOP and disconnect; the app stays), and `main`'s last word when the
app itself fails.
"""

from __future__ import annotations

import argparse
import asyncio
import atexit
import importlib
import os
import signal
import sys
import threading
from pathlib import Path

from textual import on
from textual.app import App, ComposeResult, SystemCommand
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.widgets import (
    Button,
    Footer,
    Header,
    Input,
    Label,
    Static,
    Switch,
    TabbedContent,
    TabPane,
    Tabs,
)
from textual.worker import Worker, WorkerState

from core import planners
from core.scenario import ScenarioError
from esaco_tui.data import recording
from esaco_tui.data.board_session import BoardSession
from esaco_tui.data.document import ScenarioDocument
from esaco_tui.data.planning import PlanningProcess
from esaco_tui.data.projection import Scene
from esaco_tui.data.runs import Cell, cell_of, is_stale
from esaco_tui.dialogs.confirm import ConfirmDialog
from esaco_tui.messages import DocumentChanged, Recorded, RunChosen
from esaco_tui.screens.help import HelpScreen
from esaco_tui.tabs import while_shown
from esaco_tui.tabs.board import BoardTab
from esaco_tui.tabs.runs import RunsTab
from esaco_tui.tabs.scenario import ScenarioTab
from esaco_tui.widgets.cell_view import CellView


class EsacoApp(App):
    """The ESACO planner in the terminal."""

    CSS_PATH = "app.tcss"
    TITLE = "ESACO planner"
    BINDINGS = [
        Binding("f9", "stop_board", "STOP", priority=True),
        Binding("ctrl+s", "save", "Save", priority=True),
        Binding("ctrl+r", "run", "Run", priority=True),
        Binding("f8", "cancel_runs", "Cancel runs", priority=True),
        Binding("ctrl+o", "open", "Open", show=False, priority=True),
        Binding("f2", "save_as", "Save as", show=False, priority=True),
        Binding("ctrl+n", "new", "New", show=False, priority=True),
        Binding("f5", "tab('scenario')", "Scenario", show=False),
        Binding("f6", "tab('runs')", "Runs", show=False),
        Binding("f7", "tab('board')", "Board", show=False),
        Binding("f1", "help", "Help"),
        Binding("ctrl+q", "request_quit", "Quit", priority=True),
        Binding("ctrl+c", "stop_and_quit", "STOP and quit", show=False, priority=True),
        # the board tab's keys, wherever the focus is while that tab is shown (check_action)
        Binding("c", "board_key('connect')", "Connect", show=False),
        Binding("a", "board_key('arm')", "Arm", show=False),
        Binding("s", "board_key('send')", "Send", show=False),
        Binding("v", "board_key('reverify')", "Re-verify and send", show=False),
    ]
    EXIT_SIGNALS = (signal.SIGTERM, signal.SIGHUP, signal.SIGINT)
    EXIT_GRACE_S = 2.0  # after a signal, the most the app's own shutdown may take

    def __init__(
        self,
        document: ScenarioDocument | None = None,
        *,
        board_target: str = "sim",
        connect: bool = False,
        record_dir: str | None = None,
        plugins: tuple[str, ...] = (),
        record: bool = False,
    ) -> None:
        """`plugins`: modules that register planners when imported (here and in the planning
        process)."""
        super().__init__()
        for name in plugins:
            importlib.import_module(name)
        self._document = document or ScenarioDocument()
        self.planning = PlanningProcess(plugins)  # before the app runs: see its docstring
        self.board_target = board_target
        self.connect_on_start = connect
        self.record_dir = record_dir or str(Path.cwd() / "recordings")
        self.last_recording: str | None = None
        self.chosen = None  # the run drawn in the views (esaco_tui.data.runs.Run)
        self._scene_key = object()
        self.record_on_start = record
        self.board_session = BoardSession()  # the app's: its shutdown is every exit's last step
        self.cell: Cell | None = self._cell_of(self._document)
        self.exit_reason: str | None = None

    # -- layout ---------------------------------------------------------------------------------

    def compose(self) -> ComposeResult:
        yield Header()
        with Horizontal(id="body"):
            with TabbedContent(id="tabs", initial="scenario"):
                with TabPane("Scenario", id="scenario"):
                    yield ScenarioTab(self._document, id="scenario-tab")
                with TabPane("Runs", id="runs"):
                    yield RunsTab(list(planners.PLANNERS), self.planning, id="runs-panel")
                with TabPane("Board", id="board"):
                    yield BoardTab(self.board_target, self.board_session, id="board-tab")
            with Vertical(id="views"):
                yield Static("", id="view-note")
                yield CellView("xy", id="view-xy", classes="cell-view")
                yield CellView("xz", id="view-xz", classes="cell-view")
                yield CellView("yz", id="view-yz", classes="cell-view")
                with Horizontal(id="record-bar"):
                    yield Label("record", classes="field-label")
                    yield Switch(False, id="record")
                    yield Input(self.record_dir, compact=True, id="record-dir")
                yield Static("", id="record-last")
        yield Footer()

    @property
    def scenario_tab(self) -> ScenarioTab:
        return self.query_one(ScenarioTab)

    @property
    def runs_tab(self) -> RunsTab:
        return self.query_one(RunsTab)

    @property
    def board_tab(self) -> BoardTab:
        return self.query_one(BoardTab)

    @property
    def document(self) -> ScenarioDocument:
        return self.scenario_tab.document

    def on_mount(self) -> None:
        self.update_title()
        self.refresh_views()
        self.query_one("#record-last", Static).update("recording: off")
        self.runs_tab.warm_up(self.scenario_tab.last_valid)
        self.runs_tab.set_current_cell(self.cell)
        self.board_tab.cell_changed()
        self._catch_exit_signals()
        if self.record_on_start:
            self.query_one("#record", Switch).value = True
        if self.connect_on_start:
            self.board_tab.connect(self.board_target)

    # -- the document and the views -------------------------------------------------------------

    def update_title(self) -> None:
        doc = self.document
        self.title = f"ESACO planner: {doc.title}"
        where = str(doc.path) if doc.path else "not saved yet"
        self.sub_title = where + ("  ● modified" if doc.dirty else "")

    @staticmethod
    def _cell_of(doc: ScenarioDocument) -> Cell | None:
        chk = doc.check()
        return cell_of(chk.scenario) if chk.ok else None

    def shown_scenario(self):
        """The scenario shown, when it is valid (else None)."""
        chk = self.document.check()
        return chk.scenario if chk.ok else None

    @on(DocumentChanged)
    def _document_changed(self) -> None:
        self.update_title()
        cell = self._cell_of(self.document)
        if cell != self.cell:  # opened, edited, new: runs of other cells are stale now
            self.cell = cell
            self.runs_tab.set_current_cell(cell)
            self.board_tab.cell_changed()
        self.refresh_views()

    def refresh_views(self) -> None:
        chk = self.document.check()
        scn = chk.scenario or self.scenario_tab.last_valid
        path = None
        note = ""
        if self.chosen is not None and is_stale(self.chosen, self.cell):
            was = self.chosen.cell.label if self.chosen.cell is not None else "another cell"
            note = f"STALE: {self.chosen.label} was planned in {was}; not drawn"
        elif self.chosen is not None:
            path = self.chosen.result.path
            note = f"path: {self.chosen.label}"
        if not chk.ok:
            note = "scenario has problems: showing the last valid one"
        self.query_one("#view-note", Static).update(note)
        scene = Scene.of(scn, path) if scn is not None else None
        key = None if scene is None else scene.key()
        if key == self._scene_key:
            return  # nothing drawn has changed (a name, a planner parameter)
        self._scene_key = key
        for v in ("xy", "xz", "yz"):
            self.query_one(f"#view-{v}", CellView).scene = scene

    @on(RunChosen)
    @while_shown
    def _run_chosen(self, m: RunChosen) -> None:
        self.chosen = m.run
        self.refresh_views()
        self.board_tab.choose(m.run)

    # -- keys -----------------------------------------------------------------------------------

    def action_save(self) -> None:
        self.scenario_tab.save()

    def action_save_as(self) -> None:
        self.scenario_tab.save_as()

    def action_open(self) -> None:
        self.scenario_tab.open()

    def open_path(self, path: str | None) -> None:
        self.scenario_tab.open_path(path)

    def action_new(self) -> None:
        self.scenario_tab.new()

    async def action_run(self) -> None:
        chk = self.document.check()
        if not chk.ok:
            self.notify("fix the scenario's problems before planning", severity="error")
            return
        self.query_one("#tabs", TabbedContent).active = "runs"
        await self.runs_tab.run(chk.scenario, self._record_folder())

    def action_cancel_runs(self) -> None:
        self.runs_tab.cancel()

    def action_stop_board(self) -> None:
        self.board_tab.action_stop()

    def action_connect(self) -> None:
        self.board_tab.connect()

    def action_arm(self) -> None:
        self.board_tab.action_arm()

    def action_send(self) -> None:
        self.board_tab.action_send()

    def action_disconnect(self) -> None:
        self.board_tab.action_disconnect()

    @on(Button.Pressed, "#run")
    async def _run_button(self) -> None:
        await self.action_run()

    @on(Button.Pressed, "#cancel")
    def _cancel_button(self) -> None:
        self.action_cancel_runs()

    def check_action(self, action: str, parameters: tuple) -> bool | None:
        if action == "board_key":  # the board's letters only while its tab is shown
            return self.query_one("#tabs", TabbedContent).active == "board"
        return True

    def action_board_key(self, name: str) -> None:
        getattr(self.board_tab, f"action_{name}")()

    async def action_quit(self) -> None:
        """The palette's Quit asks about unsaved changes as ctrl+q does."""
        self.action_request_quit()

    def leave(self, why: str = "quit", return_code: int = 0) -> None:
        """Quit: STOP the board and close its recording first (`BoardSession.shutdown`)."""
        self.exit_reason = why
        self.board_session.shutdown(why)
        self.exit(return_code=return_code)

    def action_stop_and_quit(self) -> None:
        """ctrl+c: STOP the arm at once (no question), then quit as ctrl+q does (which asks
        only when there are unsaved changes)."""
        if self.board_session.connected:
            self.board_tab.action_stop()
        self.action_request_quit(why="ctrl+c")

    def action_request_quit(self, why: str = "quit") -> None:
        if not self.document.dirty:
            self.leave(why)
            return

        def answer(choice: str | None) -> None:
            if choice == "quit" or (choice == "save" and self.scenario_tab.save_first()):
                self.leave(why)

        self.push_screen(
            ConfirmDialog(
                "The scenario has unsaved changes. Quit anyway?",
                [
                    ("save", "Save and quit", "primary"),
                    ("quit", "Quit without saving", "error"),
                    ("cancel", "Cancel", "default"),
                ],
            ),
            answer,
        )

    def action_help(self) -> None:
        self.push_screen(HelpScreen())

    def action_tab(self, tab: str) -> None:
        # The focus goes to the tab bar first: Textual moves it out of a pane being hidden to
        # the next widget, which may be in that same pane and would switch the tabs back.
        tabs = self.query_one("#tabs", TabbedContent)
        tabs.query_one(Tabs).focus()
        tabs.active = tab

    def get_system_commands(self, screen):
        yield from super().get_system_commands(screen)
        yield SystemCommand("Run planners", "Run the selected planners (ctrl+r)", self.action_run)
        yield SystemCommand(
            "Cancel runs", "Cancel the running planners (f8)", self.action_cancel_runs
        )
        yield SystemCommand("Save scenario", "Save to its file (ctrl+s)", self.action_save)
        yield SystemCommand("Save scenario as", "Save to another file (f2)", self.action_save_as)
        yield SystemCommand("Open scenario", "Open a scenario file (ctrl+o)", self.action_open)
        yield SystemCommand("New scenario", "Start from a blank scenario (ctrl+n)", self.action_new)
        yield SystemCommand(
            "Connect board", "Connect to the chosen target (sim by default)", self.action_connect
        )
        yield SystemCommand("Arm board", "Arm the board at home", self.action_arm)
        yield SystemCommand(
            "Send trajectory", "Send the selected result's trajectory", self.action_send
        )
        yield SystemCommand(
            "Export run",
            "Export the chosen run's joint motion (.mod, .csv, .json)",
            self.runs_tab.action_export,
        )
        yield SystemCommand("STOP board", "Real-time STOP (f9)", self.action_stop_board)
        yield SystemCommand(
            "Disconnect board", "Close the board connection", self.action_disconnect
        )
        yield SystemCommand("Help", "List the keys (f1)", self.action_help)

    # -- recording ------------------------------------------------------------------------------

    def _record_folder(self) -> str | None:
        """The folder to record into, or None when the switch is off."""
        if not self.query_one("#record", Switch).value:
            return None
        return self.query_one("#record-dir", Input).value.strip() or "."

    @on(Switch.Changed, "#record")
    def _record_switch(self, event: Switch.Changed) -> None:
        last = self.query_one("#record-last", Static)
        if not event.value:
            self.board_tab.record_to(None)
            last.update(f"recording: off; last file {self.last_recording or '-'}")
            return
        why = recording.recorder_status()
        if why:
            last.update(why)
            self.notify(why, severity="warning")
            event.switch.value = False
            return
        last.update(f"recording each run and board session to {self._record_folder()}/")
        self.board_tab.record_to(self._record_folder())

    @on(Recorded)
    @while_shown
    def _recorded(self, m: Recorded) -> None:
        last = self.query_one("#record-last", Static)
        if m.error:
            self.notify(m.error, severity="error")
            last.update(m.error)
        elif m.note:
            last.update(m.note)
        else:
            self.last_recording = m.path
            last.update(f"last recording: {m.path}")

    def on_unmount(self) -> None:
        self.board_session.shutdown(self.exit_reason or "the app closed")
        self.planning.close()

    # -- signals: every way out stops the arm ---------------------------------------------------

    def _catch_exit_signals(self) -> None:
        """SIGTERM, SIGHUP (the terminal closed, ssh dropped) and SIGINT: STOP and close the
        board's recording at once, then quit. If the app's own shutdown then hangs (a closed
        terminal it cannot write to), it is cut short after EXIT_GRACE_S: the arm is already
        stopped. Only SIGKILL is left to the firmware's host-silence HOLD."""
        loop = asyncio.get_running_loop()
        for sig in self.EXIT_SIGNALS:
            try:
                loop.add_signal_handler(sig, self._exit_signal, sig)
            except (ValueError, RuntimeError, NotImplementedError):
                pass  # not the main thread (a test's pilot), or no such signal here

    def _exit_signal(self, sig: int) -> None:
        name = signal.Signals(sig).name
        self.board_session.shutdown(name)
        self.exit_reason = name
        code = 128 + sig

        def cut_short() -> None:
            self.planning.close()
            os._exit(code)

        timer = threading.Timer(self.EXIT_GRACE_S, cut_short)
        timer.daemon = True
        timer.start()
        self.exit(return_code=code)

    # -- worker failures: the one place ---------------------------------------------------------

    @on(Worker.StateChanged)
    def _worker_failed(self, event: Worker.StateChanged) -> None:
        """Every worker runs with exit_on_error=False: one that raises is shown, never fatal."""
        if event.state != WorkerState.ERROR:
            return
        err = event.worker.error
        text = f"{event.worker.name}: {type(err).__name__}: {err}"
        self.notify(text, title="background task failed", severity="error", timeout=10)
        if event.worker.group.startswith("board") or event.worker.group == "telemetry":
            self.board_tab.emergency_stop(f"{event.worker.name} raised {type(err).__name__}")
        if event.worker.group == "runs":
            self.runs_tab.worker_failed(text)


# -----------------------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="esaco-tui",
        description="The ESACO planner in the terminal: edit a scenario, plan, compare, drive the board.",
    )
    p.add_argument("scenario", nargs="?", help="scenario file (TOML, esaco-scenario/1)")
    p.add_argument(
        "--board",
        default="sim",
        metavar="TARGET",
        help="'sim' (the simulated Uno, default) or a serial port",
    )
    p.add_argument("--connect", action="store_true", help="connect to the board at start")
    p.add_argument("--record-dir", metavar="DIR", help="folder for .rrd recordings")
    p.add_argument("--record", action="store_true", help="start with recording on")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    doc = None
    if args.scenario:
        try:
            doc = ScenarioDocument.open(args.scenario)
        except ScenarioError as e:
            for line in e.lines():
                print(f"esaco-tui: {line}", file=sys.stderr)
            return 2
        except OSError as e:
            print(f"esaco-tui: {args.scenario}: {e.strerror or e}", file=sys.stderr)
            return 2
    app = EsacoApp(
        doc,
        board_target=args.board,
        connect=args.connect,
        record_dir=args.record_dir,
        record=args.record,
    )
    try:
        app.run()
    finally:  # however the app ended (a failure in the app itself too), the arm is stopped
        app.board_session.shutdown(app.exit_reason or "the app ended")
    return app.return_code or 0


def run_main() -> None:
    """The console script: `main`, then a quick end. Everything the app opened is closed by
    then (the board STOPPED, its port and recording closed, the planning process ended) and the
    atexit handlers run; what is skipped is the interpreter's module teardown, which with numba,
    pinocchio and rerun loaded took about 0.9 s after the screen was gone (measured in tmux)."""
    finish(main())


def finish(code: int) -> None:
    """End the process now with `code`, after the atexit handlers (see `run_main`)."""
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # the terminal is gone (SIGHUP)
            pass
    os._exit(code)


if __name__ == "__main__":
    run_main()
