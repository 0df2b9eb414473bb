"""`esaco-tui [SCENARIO]`: edit a scenario, run the planners, compare, drive the board.

Textual is imported here and in the widgets only: `esaco` (the CLI), `core/` and `hil/` never
import it. Every blocking call (planning, the board) runs in a thread worker that takes a cancel
flag and reports through messages; the domain code knows nothing of the interface (STYLE: the
toolong and harlequin habits).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from textual import on, work
from textual.app import App, ComposeResult, SystemCommand
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.css.query import NoMatches
from textual.message import Message
from textual.widgets import (
    Button,
    DataTable,
    Footer,
    Header,
    Input,
    Label,
    Static,
    Switch,
    TabbedContent,
    TabPane,
)
from textual.worker import Worker, WorkerState, get_current_worker

from core import planners
from core.scenario import ScenarioError
from esaco_tui.data import recording, trajectory
from esaco_tui.data.board_session import BoardSession, BoardSessionError, Telemetry
from esaco_tui.data.document import ScenarioDocument
from esaco_tui.data.projection import Scene
from esaco_tui.data.results import row_of
from esaco_tui.dialogs.confirm import ConfirmDialog
from esaco_tui.dialogs.path_dialog import PathDialog
from esaco_tui.screens.help import HelpScreen
from esaco_tui.widgets.board_panel import BoardPanel
from esaco_tui.widgets.cell_view import CellView
from esaco_tui.widgets.runs_panel import ConvergencePlot, RunsPanel
from esaco_tui.widgets.scenario_editor import ScenarioEditor

TELEMETRY_PERIOD_S = 0.1


def while_shown(handler):
    """A worker's message may arrive while the app is closing: then there is nothing to show."""
    import functools

    @functools.wraps(handler)
    def wrapper(self, *args, **kw):
        try:
            return handler(self, *args, **kw)
        except NoMatches:
            if self._exit or getattr(self, "_closing", False) or getattr(self, "_closed", False):
                return None
            raise

    return wrapper


PROGRESS_PERIOD_S = 0.05


# -- messages from the workers ------------------------------------------------------------------


class RunStarted(Message):
    def __init__(self, index: int) -> None:
        super().__init__()
        self.index = index


class RunProgressed(Message):
    """Iterations done so far, with the best lengths (metres) of those since the last report."""

    def __init__(self, index: int, iteration: int, of: int, bests_m: list[float]) -> None:
        super().__init__()
        self.index, self.iteration, self.of, self.bests_m = index, iteration, of, bests_m


class RunFinished(Message):
    def __init__(self, index: int, result, scenario) -> None:
        super().__init__()
        self.index, self.result, self.scenario = index, result, scenario


class RunFailed(Message):
    def __init__(self, index: int, text: str, state: str = "error") -> None:
        super().__init__()
        self.index, self.text, self.state = index, text, state


class RunsDone(Message):
    def __init__(self, finished: int, total: int, cancelled: bool) -> None:
        super().__init__()
        self.finished, self.total, self.cancelled = finished, total, cancelled


class BoardEvent(Message):
    """Something the board workers report: a log line, and optionally a new state."""

    def __init__(
        self, text: str, *, error: bool = False, connected: bool | None = None, hello=None
    ) -> None:
        super().__init__()
        self.text, self.error, self.connected, self.hello = text, error, connected, hello


class Recorded(Message):
    """A recording file was written (path) or could not be (error)."""

    def __init__(self, path: str | None = None, error: str | None = None) -> None:
        super().__init__()
        self.path, self.error = path, error


class TelemetryRead(Message):
    def __init__(self, telemetry: Telemetry) -> None:
        super().__init__()
        self.telemetry = telemetry


# -----------------------------------------------------------------------------------------------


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
    ]

    def __init__(
        self,
        document: ScenarioDocument | None = None,
        *,
        board_target: str = "sim",
        connect: bool = False,
        record_dir: str | None = None,
    ) -> None:
        super().__init__()
        self.document = document or ScenarioDocument()
        self.board_target = board_target
        self.connect_on_start = connect
        self.session = BoardSession()
        self.results: list = []  # PlanResult, in the order of the results table
        self.result_scenarios: list = []  # the scenario each result was planned on
        self.selected: int | None = None
        self.last_valid = self.document.check().scenario
        self.telemetry: Telemetry | None = None
        self.telemetry_count = 0
        self.stopped = False
        self.record_dir = record_dir or str(Path.cwd() / "recordings")
        self.last_recording: str | None = None
        self.board_recording: recording.BoardRecording | None = None
        self._jobs: list[tuple[str, int]] = []
        self._scene_key = object()
        self.progress_log: list[tuple[int, int, int]] = []  # (run, iteration, of), as reported

    # -- layout ---------------------------------------------------------------------------------

    def compose(self) -> ComposeResult:
        yield Header()
        with Horizontal(id="body"):
            with TabbedContent(id="tabs", initial="scenario"):
                with TabPane("Scenario", id="scenario"):
                    yield Static("", id="doc-state")
                    yield ScenarioEditor(self.document, id="editor")
                with TabPane("Runs", id="runs"):
                    yield RunsPanel(list(planners.PLANNERS), id="runs-panel")
                with TabPane("Board", id="board"):
                    yield BoardPanel(id="board-panel")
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

    def on_mount(self) -> None:
        self.update_title()
        self.refresh_views()
        self.query_one("#record-last", Static).update("recording: off")
        if self.board_target != "sim":
            panel = self.query_one(BoardPanel)
            panel.refresh_targets()
        if self.connect_on_start:
            self.action_connect()

    # -- the document ---------------------------------------------------------------------------

    def update_title(self) -> None:
        doc = self.document
        self.title = f"ESACO planner: {doc.title}"
        where = str(doc.path) if doc.path else "not saved yet"
        self.sub_title = where + ("  ● modified" if doc.dirty else "")
        chk = doc.check()
        state = self.query_one("#doc-state", Static)
        if chk.ok:
            text = "● unsaved changes" if doc.dirty else "saved"
            state.update(f"{text} — scenario is valid")
        else:
            n = len(chk.issues)
            state.update(
                f"{'● unsaved changes — ' if doc.dirty else ''}{n} problem"
                f"{'s' if n != 1 else ''}: cannot save or plan until fixed"
            )
        state.set_class(not chk.ok, "invalid")
        state.set_class(doc.dirty, "dirty")

    @on(ScenarioEditor.Edited)
    def _edited(self) -> None:
        chk = self.document.check()
        if chk.ok:
            self.last_valid = chk.scenario
        self.update_title()
        self.refresh_views()

    def refresh_views(self) -> None:
        chk = self.document.check()
        scn = chk.scenario or self.last_valid
        path = None
        note = ""
        if self.selected is not None and self.selected < len(self.results):
            r = self.results[self.selected]
            path = r.path
            note = f"path: {r.algorithm} seed {r.seed}"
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

    def _replace_document(self, doc: ScenarioDocument) -> None:
        self.document = doc
        self.last_valid = doc.check().scenario
        self.query_one(ScenarioEditor).load(doc)
        self.update_title()
        self.refresh_views()

    def action_save(self) -> None:
        if self.document.path is None:
            self.action_save_as()
            return
        self._save_to(self.document.path)

    def _save_to(self, path) -> bool:
        try:
            target = self.document.save(path)
        except ScenarioError as e:
            first = e.issues[0]
            self.notify(
                f"not saved: {len(e.issues)} problem(s); first: {first.key}: {first.message}",
                title="cannot save",
                severity="error",
            )
            return False
        except OSError as e:
            self.notify(f"not saved: {path}: {e.strerror or e}", severity="error")
            return False
        self.query_one(ScenarioEditor).load(self.document)
        self.update_title()
        self.notify(f"saved {target}")
        return True

    def action_save_as(self) -> None:
        initial = str(self.document.path or Path.cwd() / f"{self.document.title}.toml")

        def done(path: str | None) -> None:
            if path:
                self._save_to(path)

        self.push_screen(PathDialog("Save the scenario as", initial, ok="Save"), done)

    def _unless_dirty(self, then, question: str) -> None:
        """Run `then()` now, or after the user agrees to drop the unsaved changes."""
        if not self.document.dirty:
            then()
            return

        def answer(choice: str | None) -> None:
            if choice == "discard":
                then()
            elif choice == "save":
                if self.document.path is None:
                    self.notify("save it first (f2: save as)", severity="warning")
                elif self._save_to(self.document.path):
                    then()

        self.push_screen(
            ConfirmDialog(
                question,
                [
                    ("save", "Save first", "primary"),
                    ("discard", "Discard changes", "error"),
                    ("cancel", "Cancel", "default"),
                ],
            ),
            answer,
        )

    def action_open(self) -> None:
        def ask() -> None:
            initial = str(self.document.path.parent if self.document.path else Path.cwd()) + "/"
            self.push_screen(
                PathDialog("Open a scenario file", initial, must_exist=True, ok="Open"),
                self.open_path,
            )

        self._unless_dirty(ask, "The scenario has unsaved changes. Open another one?")

    def open_path(self, path: str | None) -> None:
        if not path:
            return
        try:
            doc = ScenarioDocument.open(path)
        except ScenarioError as e:
            self.notify(e.lines()[0], title="cannot open", severity="error")
            return
        except OSError as e:
            self.notify(f"{path}: {e.strerror or e}", title="cannot open", severity="error")
            return
        self._replace_document(doc)
        self.notify(f"opened {path}")

    def action_new(self) -> None:
        self._unless_dirty(
            lambda: self._replace_document(ScenarioDocument()),
            "The scenario has unsaved changes. Start a new one?",
        )

    async def action_quit(self) -> None:
        """The palette's Quit asks about unsaved changes as ctrl+q does."""
        self.action_request_quit()

    def action_request_quit(self) -> None:
        if not self.document.dirty:
            self.exit()
            return

        def answer(choice: str | None) -> None:
            if choice == "quit":
                self.exit()
            elif choice == "save":
                if self.document.path is None:
                    self.notify("save it first (f2: save as)", severity="warning")
                elif self._save_to(self.document.path):
                    self.exit()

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
        self.query_one("#tabs", TabbedContent).active = tab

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
        yield SystemCommand("STOP board", "Real-time STOP (f9)", self.action_stop_board)
        yield SystemCommand(
            "Disconnect board", "Close the board connection", self.action_disconnect
        )
        yield SystemCommand("Help", "List the keys (f1)", self.action_help)

    # -- runs -----------------------------------------------------------------------------------

    async def action_run(self) -> None:
        panel = self.query_one(RunsPanel)
        chk = self.document.check()
        if not chk.ok:
            self.notify("fix the scenario's problems before planning", severity="error")
            return
        chosen = panel.selected_planners()
        if not chosen:
            self.notify("pick at least one planner", severity="warning")
            return
        text = self.query_one("#runs-per-planner", Input).value.strip()
        try:
            n = int(text)
            if not 1 <= n <= 1000:
                raise ValueError
        except ValueError:
            self.notify(
                f"runs per planner: must be a whole number 1..1000, got {text!r}", severity="error"
            )
            return
        if any(w.group == "runs" and w.is_running for w in self.workers):
            self.notify("planners are already running (f8 cancels)", severity="warning")
            return
        scn = chk.scenario
        first = scn.planner.seed
        self._jobs = [(a, first + i) for a in chosen for i in range(n)]
        await panel.start(self._jobs)
        panel.set_running(True)
        panel.status(f"0/{len(self._jobs)} runs")
        self.query_one("#tabs", TabbedContent).active = "runs"
        self.plan_runs(scn, list(self._jobs), self._record_folder())

    @work(thread=True, exclusive=True, group="runs", exit_on_error=False)
    def plan_runs(self, scn, jobs: list[tuple[str, int]], record_to: str | None = None) -> None:
        """Plan every (planner, seed) in turn; report through messages; stop on cancel. With
        `record_to`, each run is also written to its own .rrd file in that folder."""
        worker = get_current_worker()
        finished = 0
        cancelled = False
        for idx, (algorithm, seed) in enumerate(jobs):
            if worker.is_cancelled:
                cancelled = True
                break
            self.post_message(RunStarted(idx))

            pending: list[float] = []
            last_post = [0.0]

            def progress(it, of, best, idx=idx, pending=pending, last_post=last_post):
                # at most one message per PROGRESS_PERIOD_S (and the first and the last), so a
                # fast colony cannot flood the interface's message queue
                pending.append(best)
                now = time.monotonic()
                if it == 1 or it == of or now - last_post[0] >= PROGRESS_PERIOD_S:
                    last_post[0] = now
                    self.post_message(RunProgressed(idx, it, of, pending[:]))
                    pending.clear()

            try:
                result = planners.plan(
                    scn, algorithm, seed, progress=progress, cancel=lambda: worker.is_cancelled
                )
            except planners.Cancelled:
                self.post_message(RunFailed(idx, "cancelled", "cancelled"))
                cancelled = True
                break
            except Exception as e:  # a planner that raises must not take the app down
                self.post_message(
                    RunFailed(idx, f"{algorithm} seed {seed} raised {type(e).__name__}: {e}")
                )
                continue
            finished += 1
            self.post_message(RunFinished(idx, result, scn))
            if record_to:
                try:
                    path = recording.record_run(record_to, scn, result)
                except Exception as e:  # a recorder failure must not stop the runs
                    self.post_message(Recorded(error=f"recording failed: {e}"))
                else:
                    self.post_message(Recorded(path=str(path)))
        self.post_message(RunsDone(finished, len(jobs), cancelled))

    def action_cancel_runs(self) -> None:
        running = [w for w in self.workers if w.group == "runs" and w.is_running]
        if not running:
            self.notify("no runs to cancel")
            return
        for w in running:
            w.cancel()
        self.query_one(RunsPanel).status("cancelling…")

    @on(RunStarted)
    @while_shown
    def _run_started(self, m: RunStarted) -> None:
        row = self.query_one(RunsPanel).progress_row(m.index)
        if row:
            row.advance(0, 1)
            self.query_one("#progress").scroll_to_widget(row, animate=False)
        plot = self.query_one(ConvergencePlot)
        a, s = self._jobs[m.index]
        plot.live = (f"{a} s{s}", [])

    @on(RunProgressed)
    @while_shown
    def _run_progressed(self, m: RunProgressed) -> None:
        self.progress_log.append((m.index, m.iteration, m.of))
        row = self.query_one(RunsPanel).progress_row(m.index)
        if row:
            row.advance(m.iteration, m.of)
        plot = self.query_one(ConvergencePlot)
        if plot.live is not None:
            plot.live[1].extend(v * 100 for v in m.bests_m)
            plot.redraw_soon()

    @on(RunFinished)
    @while_shown
    def _run_finished(self, m: RunFinished) -> None:
        panel = self.query_one(RunsPanel)
        r = m.result
        row = panel.progress_row(m.index)
        if row:
            row.finish("done" if r.success else "no path")
        plot = self.query_one(ConvergencePlot)
        plot.series.append((f"{r.algorithm} s{r.seed}", [v * 100 for v in r.convergence]))
        plot.live = None
        plot.redraw()
        self.results.append(r)
        self.result_scenarios.append(m.scenario)  # the scene it was planned on, not today's
        rr = row_of(r)
        panel.rows.append(rr)
        panel.add_result(rr, key=str(len(self.results) - 1))
        panel.status(
            f"{len(self.results)} result(s); last: {r.algorithm} seed {r.seed}: {r.message}"
        )
        if self.selected is None and r.success:
            self.select_result(len(self.results) - 1)

    @on(RunFailed)
    @while_shown
    def _run_failed(self, m: RunFailed) -> None:
        row = self.query_one(RunsPanel).progress_row(m.index)
        if row:
            row.finish(m.state)
        if m.state == "error":
            self.notify(m.text, title="planner failed", severity="error", timeout=10)
            self.query_one(RunsPanel).status(f"error: {m.text}")

    @on(RunsDone)
    @while_shown
    def _runs_done(self, m: RunsDone) -> None:
        panel = self.query_one(RunsPanel)
        panel.set_running(False)
        what = "cancelled" if m.cancelled else "done"
        panel.status(f"{what}: {m.finished}/{m.total} runs finished")

    @on(Worker.StateChanged)
    def _worker_state(self, event: Worker.StateChanged) -> None:
        """Worker failures land here (exit_on_error=False): shown, never fatal."""
        if event.state == WorkerState.ERROR:
            err = event.worker.error
            text = f"{event.worker.name}: {type(err).__name__}: {err}"
            self.notify(text, title="background task failed", severity="error", timeout=10)
            if event.worker.group == "runs":
                self.query_one(RunsPanel).set_running(False)
                self.query_one(RunsPanel).status(f"error: {text}")

    @on(DataTable.RowSelected, "#table4")
    @on(DataTable.RowHighlighted, "#table4")
    def _result_row(self, event) -> None:
        if event.row_key is not None and event.row_key.value is not None:
            self.select_result(int(event.row_key.value))

    def select_result(self, index: int) -> None:
        self.selected = index
        self.refresh_views()
        r = self.results[index]
        panel = self.query_one(BoardPanel)
        try:
            jt = trajectory.for_result(r, self.result_scenarios[index])
        except ValueError as e:
            panel.show_trajectory(f"trajectory: {r.algorithm} seed {r.seed}: {e}")
            return
        panel.show_trajectory(
            f"trajectory: {r.algorithm} seed {r.seed} — {jt.source}; {len(jt.t_s)} samples, "
            f"{jt.duration_s:.1f} s (from home, ≤ {trajectory.SPEED_FRACTION:.0%} of each "
            "joint's speed limit)"
        )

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
            self._close_board_recording()
            last.update(f"recording: off; last file {self.last_recording or '-'}")
            return
        why = recording.recorder_status()
        if why:
            last.update(why)
            self.notify(why, severity="warning")
            event.switch.value = False
            return
        last.update(f"recording each run and board session to {self._record_folder()}/")
        if self.session.connected:
            self._open_board_recording()

    @on(Recorded)
    @while_shown
    def _recorded(self, m: Recorded) -> None:
        last = self.query_one("#record-last", Static)
        if m.error:
            self.notify(m.error, severity="error")
            last.update(m.error)
        else:
            self.last_recording = m.path
            last.update(f"last recording: {m.path}")

    def _open_board_recording(self) -> None:
        folder = self._record_folder()
        if folder is None or self.board_recording is not None:
            return
        try:
            self.board_recording = recording.BoardRecording(folder, self.session.target or "board")
        except Exception as e:
            self.post_message(Recorded(error=f"recording failed: {e}"))
            return
        self.query_one("#record-last", Static).update(
            f"recording the board session to {self.board_recording.path}"
        )

    def _close_board_recording(self) -> None:
        rec, self.board_recording = self.board_recording, None
        if rec is None:
            return
        try:
            path = rec.close()
        except Exception as e:
            self.post_message(Recorded(error=f"recording failed: {e}"))
            return
        self.post_message(Recorded(path=str(path)))

    # -- the board ------------------------------------------------------------------------------

    def _board_log(self, text: str, error: bool = False) -> None:
        stamp = time.strftime("%H:%M:%S")
        self.query_one(BoardPanel).log(f"{stamp} {'ERROR ' if error else ''}{text}")
        if self.board_recording is not None:
            try:
                self.board_recording.event(text, "ERROR" if error else "INFO")
            except Exception:
                pass
        if error:
            self.notify(text, title="board", severity="error", timeout=8)

    @on(Button.Pressed, "#connect")
    def action_connect(self) -> None:
        panel = self.query_one(BoardPanel)
        if self.session.connected:
            self.notify(f"already connected to {self.session.target} (disconnect first)")
            return
        target = panel.target if not self.connect_on_start else self.board_target
        self.connect_on_start = False
        panel.set_connected(False, busy=True)
        self._board_log(f"connecting to {target}…")
        self.connect_board(target)

    @work(thread=True, exclusive=True, group="board-connect", exit_on_error=False)
    def connect_board(self, target: str) -> None:
        try:
            hello = self.session.connect(target)
        except BoardSessionError as e:
            self.post_message(BoardEvent(str(e), error=True, connected=False))
            return
        self.post_message(BoardEvent(f"connected to {target}", connected=True, hello=hello))

    @on(Button.Pressed, "#disconnect")
    def action_disconnect(self) -> None:
        self.workers.cancel_group(self, "telemetry")
        self.disconnect_board()

    @work(thread=True, exclusive=True, group="board-connect", exit_on_error=False)
    def disconnect_board(self) -> None:
        self.session.close()
        self.post_message(BoardEvent("disconnected", connected=False))

    @on(BoardEvent)
    @while_shown
    def _board_event(self, m: BoardEvent) -> None:
        self._board_log(m.text, m.error)
        panel = self.query_one(BoardPanel)
        if m.connected is not None:
            panel.set_connected(m.connected)
            if m.connected:
                self.stopped = False
                self._open_board_recording()
                self.poll_telemetry()
            else:
                self.workers.cancel_group(self, "telemetry")
                self._close_board_recording()
                panel.show_hello("not connected")
        if m.hello is not None:
            h = m.hello
            from hil.link import describe_reset

            where = self.session.target or "?"
            if self.session.rig is not None:
                where = f"simulated Uno on {self.session.rig.port}"
            panel.show_hello(
                f"HELLO from {where}: protocol {h.version}, build {h.build_id:08x}, "
                f"reset {describe_reset(h.reset_cause)}, queue {h.queue_depth} segments, "
                f"window {h.rx_window}, limits crc {h.limits_crc:04x}, {h.n_joints} channels"
            )

    @work(thread=True, exclusive=True, group="telemetry", exit_on_error=False)
    def poll_telemetry(self) -> None:
        """A STATUS every TELEMETRY_PERIOD_S (also the link's keep-alive). Three failures in a
        row mean the board is gone: say so once and disconnect."""
        worker = get_current_worker()
        failures = 0
        while not worker.is_cancelled and self.session.connected:
            try:
                tm = self.session.poll()
            except BoardSessionError as e:
                if worker.is_cancelled or not self.session.connected:
                    break
                failures += 1
                if failures >= 3:
                    self.session.close()
                    self.post_message(
                        BoardEvent(
                            f"{e}; the board is lost: disconnected", error=True, connected=False
                        )
                    )
                    break
                time.sleep(0.2)
                continue
            failures = 0
            self.post_message(TelemetryRead(tm))
            rec = self.board_recording
            if rec is not None:
                try:
                    rec.status(tm)
                except Exception as e:
                    self.post_message(Recorded(error=f"recording failed: {e}"))
                    self.board_recording = None
            time.sleep(TELEMETRY_PERIOD_S)

    @on(TelemetryRead)
    @while_shown
    def _telemetry(self, m: TelemetryRead) -> None:
        from hil.board import LIMITS

        self.telemetry = m.telemetry
        self.telemetry_count += 1
        self.query_one(BoardPanel).show_telemetry(m.telemetry, LIMITS)

    @on(Button.Pressed, "#arm")
    def action_arm(self) -> None:
        if not self.session.connected:
            self.notify("connect a board first", severity="warning")
            return
        self.arm_board()

    @work(thread=True, exclusive=True, group="board-cmd", exit_on_error=False)
    def arm_board(self) -> None:
        try:
            self.session.arm(trajectory.HOME_DEG, trajectory.GRIPPER_DEG)
        except BoardSessionError as e:
            self.post_message(BoardEvent(str(e), error=True))
            return
        self.stopped = False
        self.post_message(BoardEvent("armed at home (all joints 0°, gripper 45°)"))

    @on(Button.Pressed, "#send")
    def action_send(self) -> None:
        if not self.session.connected:
            self.notify("connect a board first", severity="warning")
            return
        if self.selected is None:
            self.notify("select a result (runs tab) to send its trajectory", severity="warning")
            return
        if any(w.group == "board-send" and w.is_running for w in self.workers):
            self.notify("a trajectory is still being sent (f9 stops the board)", severity="warning")
            return
        r = self.results[self.selected]
        try:
            jt = trajectory.for_result(r, self.result_scenarios[self.selected])
        except ValueError as e:
            self.notify(str(e), severity="error")
            return
        self._board_log(
            f"sending {r.algorithm} seed {r.seed}: {jt.source}, "
            f"{len(jt.t_s) - 1} segments, {jt.duration_s:.1f} s"
        )
        self.send_trajectory(jt, self.result_scenarios[self.selected], r)

    @work(thread=True, exclusive=True, group="board-send", exit_on_error=False)
    def send_trajectory(self, jt, scn=None, result=None) -> None:
        rec = self.board_recording
        if rec is not None and result is not None:
            try:
                rec.sent(scn, result, jt)
            except Exception as e:
                self.post_message(Recorded(error=f"recording failed: {e}"))
        try:
            rep = self.session.send(jt.t_s, jt.q_deg, trajectory.GRIPPER_DEG)
        except BoardSessionError as e:
            text = str(e)
            if self.stopped:
                text += " (after STOP)"
            self.post_message(BoardEvent(text, error=not self.stopped))
            return
        self.post_message(
            BoardEvent(
                f"sent {rep.segments} segments in {rep.wall_s:.2f} s "
                f"(resends {rep.resends}, NAKs {rep.naks}); the board runs its queue"
            )
        )

    @on(Button.Pressed, "#stop")
    def action_stop_board(self) -> None:
        if not self.session.connected:
            self.notify("STOP: no board connected", severity="warning")
            return
        self.stopped = True
        self.stop_board()

    @work(thread=True, exclusive=False, group="board-stop", exit_on_error=False)
    def stop_board(self) -> None:
        try:
            self.session.stop()
        except BoardSessionError as e:
            self.post_message(BoardEvent(str(e), error=True))
            return
        self.post_message(BoardEvent("STOP sent: the board holds until it is armed again"))

    @on(Button.Pressed, "#refresh-ports")
    def _refresh_ports(self) -> None:
        self.query_one(BoardPanel).refresh_targets()

    @on(Button.Pressed, "#run")
    async def _run_button(self) -> None:
        await self.action_run()

    @on(Button.Pressed, "#cancel")
    def _cancel_button(self) -> None:
        self.action_cancel_runs()

    def on_unmount(self) -> None:
        self.workers.cancel_group(self, "telemetry")
        self.session.close()
        rec, self.board_recording = self.board_recording, None
        if rec is not None:
            try:
                rec.close()
            except Exception:
                pass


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
    app = EsacoApp(doc, board_target=args.board, connect=args.connect, record_dir=args.record_dir)
    app.run()
    return app.return_code or 0


if __name__ == "__main__":
    sys.exit(main())
