"""The runs tab: pick planners and runs, plan them in the planning process, show progress, the
convergence plot and the results in the shape of the paper's Table 4 (every run) and Table 5
(per planner), each row naming the cell it was planned in.

Runs belong to their cell: `set_current_cell` (the app calls it whenever the scenario shown
changes) marks the rows of other cells STALE, and a re-run of the same (cell, planner, seed)
replaces its row, so Table 5 never counts a seed twice nor pools different cells.

The runs go to one thread worker that hands each (planner, seed) to the planning process
(`esaco_tui.data.planning`: the planners never share the app's GIL) and posts what happens as
messages; the handlers here, on the main thread, are the only code that changes the tab.
"""

from __future__ import annotations

import functools
from dataclasses import replace
from pathlib import Path

from textual import on
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical, VerticalScroll
from textual.widgets import Button, DataTable, Input, Label, SelectionList, Static
from textual.worker import get_current_worker

from esaco_tui.data import recording
from esaco_tui.data.planning import Cancelled, PlannerRaised, PlanningError, PlanningProcess
from esaco_tui.data.results import (
    TABLE4_COLUMNS,
    TABLE5_COLUMNS,
    row_of,
    summarise,
    table4_cells,
    table5_cells,
)
from esaco_tui.data.runs import Cell, Run, export, is_stale
from esaco_tui.dialogs.path_dialog import PathDialog
from esaco_tui.messages import (
    PlannerReady,
    Recorded,
    RunChosen,
    RunFailed,
    RunFinished,
    RunProgressed,
    RunsDone,
    RunStarted,
    RunVerified,
)
from esaco_tui.tabs import while_shown
from esaco_tui.widgets.convergence import ConvergencePlot
from esaco_tui.widgets.results_table import ResultsTable
from esaco_tui.widgets.run_progress import RunProgress

DEFAULT_SELECTED = ("aco", "eaco", "esaco", "astar")
MAX_RUNS = 1000


class RunsTab(Vertical):
    """The runs tab. `runs` lists every finished run in the order of Table 4. Keys (while it
    has the focus): e export the chosen run's joint motion."""

    BINDINGS = [Binding("e", "export", "Export run")]

    def __init__(self, planners: list[str], planning: PlanningProcess, **kw) -> None:
        super().__init__(**kw)
        self.planners = planners
        self.planning = planning
        self.runs: list[Run] = []
        self.selected: int | None = None
        self.jobs: list[tuple[str, int]] = []
        self.progress_log: list[tuple[int, int, int]] = []  # (run, iteration, of), as reported
        self.planner_ready: str | None = None
        self._shown_at: dict[int, int] = {}  # job index -> its place in `runs`
        self.current_cell: Cell | None = None  # the cell shown now: other cells' runs are stale
        self._t4_columns: list = []

    def compose(self) -> ComposeResult:
        with Horizontal(id="run-controls"):
            yield SelectionList[str](
                *[(p, p, p in DEFAULT_SELECTED) for p in self.planners], id="planners"
            )
            with Vertical(id="run-form"):
                yield Label("runs per planner")
                yield Input("3", compact=True, id="runs-per-planner")
                yield Button("Run (ctrl+r)", id="run", variant="primary", compact=True)
                yield Button("Cancel (f8)", id="cancel", compact=True, disabled=True)
                yield Static("", id="run-status")
            yield ConvergencePlot(id="convergence")
        yield VerticalScroll(id="progress")
        yield Label(
            "Runs (Table 4) iter: to best; coll 1: path hits a box; arm: whole arm",
            classes="section",
        )
        t4 = ResultsTable(id="table4", cursor_type="row", zebra_stripes=True)
        self._t4_columns = t4.add_columns(*TABLE4_COLUMNS)
        yield t4
        yield Label("Per planner (Table 5; std = sample standard deviation)", classes="section")
        t5 = DataTable(id="table5", cursor_type="none")
        t5.add_columns(*TABLE5_COLUMNS)
        yield t5

    # -- the planning process -------------------------------------------------------------------

    def warm_up(self, scenario) -> None:
        """Start the planning process now and warm it up on `scenario` (in the background)."""
        self.app.run_worker(
            functools.partial(self._warm_up, scenario),
            name="warm up the planner",
            group="planner-warm",
            thread=True,
            exit_on_error=False,
        )

    def _warm_up(self, scenario) -> None:  # a thread worker
        worker = get_current_worker()
        try:
            text = self.planning.start(scenario, cancelled=lambda: worker.is_cancelled)
        except Cancelled:
            return
        except PlanningError as e:
            self.post_message(PlannerReady(str(e), ok=False))
            return
        self.post_message(PlannerReady(text, ok="failed" not in text))

    @on(PlannerReady)
    def _planner_ready(self, m: PlannerReady) -> None:
        self.planner_ready = m.text
        if not m.ok:
            self.notify(m.text, title="planner", severity="warning", timeout=8)

    # -- starting and cancelling ----------------------------------------------------------------

    @property
    def running(self) -> bool:
        return any(w.group == "runs" and w.is_running for w in self.app.workers)

    async def run(self, scenario, record_to: str | None) -> None:
        """Plan every chosen planner `runs per planner` times on `scenario` (a valid one)."""
        chosen = list(self.query_one("#planners", SelectionList).selected)
        if not chosen:
            self.notify("pick at least one planner", severity="warning")
            return
        text = self.query_one("#runs-per-planner", Input).value.strip()
        try:
            n = int(text)
            if not 1 <= n <= MAX_RUNS:
                raise ValueError
        except ValueError:
            self.notify(
                f"runs per planner: must be a whole number 1..{MAX_RUNS}, got {text!r}",
                severity="error",
            )
            return
        if self.running:
            self.notify("planners are already running (f8 cancels)", severity="warning")
            return
        first = scenario.planner.seed
        self.jobs = [(a, first + i) for a in chosen for i in range(n)]
        self._shown_at = {}
        prog = self.query_one("#progress", VerticalScroll)
        await prog.remove_children()
        await prog.mount_all([RunProgress(i, a, s) for i, (a, s) in enumerate(self.jobs)])
        self.query_one(ConvergencePlot).clear_series()
        self._set_running(True)
        self._status(f"0/{len(self.jobs)} runs")
        self.app.run_worker(
            functools.partial(self._plan_runs, scenario, list(self.jobs), record_to),
            name="plan the runs",
            group="runs",
            exclusive=True,
            thread=True,
            exit_on_error=False,
        )

    def cancel(self) -> None:
        running = [w for w in self.app.workers if w.group == "runs" and w.is_running]
        if not running:
            self.notify("no runs to cancel")
            return
        for w in running:
            w.cancel()
        self._status("cancelling…")

    def _plan_runs(self, scenario, jobs: list[tuple[str, int]], record_to: str | None) -> None:
        """A thread worker: every (planner, seed) in turn through the planning process. With
        `record_to`, each run is also written to its own .rrd file in that folder."""
        worker = get_current_worker()
        finished = 0
        cancelled = False
        for idx, (algorithm, seed) in enumerate(jobs):
            if worker.is_cancelled:
                cancelled = True
                break
            self.post_message(RunStarted(idx))
            shown = []  # the run was shown before its motion was verified

            def planned(run, idx=idx, shown=shown) -> None:
                shown.append(run)
                self.post_message(RunFinished(idx, run))

            try:
                run = self.planning.plan(
                    scenario,
                    algorithm,
                    seed,
                    on_progress=functools.partial(self._progressed, idx),
                    cancelled=lambda: worker.is_cancelled,
                    on_planned=planned,
                )
            except Cancelled:
                self.post_message(RunFailed(idx, "cancelled", "cancelled"))
                cancelled = True
                break
            except (PlannerRaised, PlanningError) as e:  # the next run goes on
                if shown:  # its row is there: it stays, with no motion and the reason
                    why = f"the motion stage failed: {e}"
                    self.post_message(
                        RunVerified(idx, replace(shown[0], verifying=False, why_no_motion=why))
                    )
                self.post_message(RunFailed(idx, str(e)))
                continue
            finished += 1
            self.post_message(RunVerified(idx, run) if shown else RunFinished(idx, run))
            if record_to:
                try:
                    path = recording.record_run(record_to, scenario, run.result)
                except recording.RecordingUnavailable as e:
                    self.post_message(Recorded(error=f"recording failed: {e}"))
                else:
                    self.post_message(Recorded(path=str(path)))
        self.post_message(RunsDone(finished, len(jobs), cancelled))

    def _progressed(self, idx: int, it: int, of: int, bests_m: list[float]) -> None:
        self.post_message(RunProgressed(idx, it, of, bests_m))

    # -- what the worker reports ----------------------------------------------------------------

    def _set_running(self, running: bool) -> None:
        self.query_one("#run", Button).disabled = running
        self.query_one("#cancel", Button).disabled = not running

    def _status(self, text: str) -> None:
        # a fixed-size box (app.tcss): repainted without a layout pass of the whole screen
        self.query_one("#run-status", Static).update(text, layout=False)

    def _row(self, index: int) -> RunProgress | None:
        found = self.query(f"#run-{index}")
        return found.first(RunProgress) if found else None

    @on(RunStarted)
    @while_shown
    def _run_started(self, m: RunStarted) -> None:
        row = self._row(m.index)
        if row:
            row.advance(0, 1)
            self._keep_in_view(row)
        a, s = self.jobs[m.index]
        self.query_one(ConvergencePlot).live = (f"{a} s{s}", [])

    def _keep_in_view(self, row: RunProgress) -> None:
        """Scroll the run list a page at a time: when the running row is out of view, it becomes
        the top one. Each scroll of the list repainted the whole screen (60-75 ms here:
        Textual's scroll path found every widget moved, docs/benchmarks.md), so scrolling to each
        run in turn, a row at a time, cost a full repaint per run once the list outgrew its box."""
        prog = self.query_one("#progress", VerticalScroll)
        y, top, shown = row.virtual_region.y, prog.scroll_y, prog.scrollable_content_region.height
        if not top <= y < top + max(shown, 1):
            prog.scroll_to(y=y, animate=False)

    @on(RunProgressed)
    @while_shown
    def _run_progressed(self, m: RunProgressed) -> None:
        self.progress_log.append((m.index, m.iteration, m.of))
        row = self._row(m.index)
        if row:
            row.advance(m.iteration, m.of)
        plot = self.query_one(ConvergencePlot)
        if plot.live is not None:
            plot.live[1].extend(v * 100 for v in m.bests_m)
            plot.redraw_soon()

    @on(RunFinished)
    @while_shown
    def _run_finished(self, m: RunFinished) -> None:
        run = m.run
        r = run.result
        row = self._row(m.index)
        if row:
            row.finish("done" if r.success else "no path")
        plot = self.query_one(ConvergencePlot)
        plot.series.append((f"{r.algorithm} s{r.seed}", [v * 100 for v in r.convergence]))
        plot.live = None
        plot.redraw()
        k = self._place_of(run)
        self._shown_at[m.index] = k
        if k == len(self.runs):
            self.runs.append(run)
            self.query_one("#table4", DataTable).add_row(*table4_cells(self._row_of(k)), key=str(k))
        else:  # the same seed of the same planner in the same cell: its row is replaced
            self.runs[k] = run
            self._update_row(k)
        self._summarise()
        self._status(f"{len(self.runs)} result(s); last: {run.label}: {r.message}")
        chosen_stale = self.selected is not None and is_stale(
            self.runs[self.selected], self.current_cell
        )
        if (self.selected is None or self.selected == k or chosen_stale) and r.success:
            self.choose(k)  # a stale choice gives way to the first run of the cell shown

    def _place_of(self, run: Run) -> int:
        """Where `run` goes in `runs`: the row of the same (cell, planner, seed), else a new one."""
        me = (run.cell, run.result.algorithm, run.result.seed)
        for i, x in enumerate(self.runs):
            if (x.cell, x.result.algorithm, x.result.seed) == me:
                return i
        return len(self.runs)

    def _row_of(self, k: int):
        run = self.runs[k]
        label = run.cell.label if run.cell is not None else "?"
        return row_of(run.result, label, is_stale(run, self.current_cell))

    def _update_row(self, k: int) -> None:
        t4 = self.query_one("#table4", DataTable)
        for col, value in zip(self._t4_columns, table4_cells(self._row_of(k))):
            t4.update_cell(str(k), col, value)

    def _summarise(self) -> None:
        t5 = self.query_one("#table5", DataTable)
        t5.clear()
        for s in summarise([self._row_of(k) for k in range(len(self.runs))]):
            t5.add_row(*table5_cells(s))

    def set_current_cell(self, cell: Cell | None) -> None:
        """The cell shown changed (opened, edited, new): mark the runs of other cells stale."""
        if cell == self.current_cell:
            return
        self.current_cell = cell
        t4 = self.query_one("#table4", DataTable)
        col = self._t4_columns[0] if self._t4_columns else None
        for k in range(len(self.runs)):
            if col is not None:
                t4.update_cell(str(k), col, table4_cells(self._row_of(k))[0])
        self._summarise()

    @on(RunVerified)
    @while_shown
    def _run_verified(self, m: RunVerified) -> None:
        k = self._shown_at.get(m.index)
        if k is None:
            return
        self.runs[k] = m.run
        if self.selected == k:
            self.choose(k)  # the board tab now has the motion (or the reason there is none)

    @on(RunFailed)
    @while_shown
    def _run_failed(self, m: RunFailed) -> None:
        row = self._row(m.index)
        if row:
            row.finish(m.state)
        if m.state == "error":
            self.notify(m.text, title="planner failed", severity="error", timeout=10)
            self._status(f"error: {m.text}")

    @on(RunsDone)
    @while_shown
    def _runs_done(self, m: RunsDone) -> None:
        self._set_running(False)
        what = "cancelled" if m.cancelled else "done"
        self._status(f"{what}: {m.finished}/{m.total} runs finished")

    def worker_failed(self, text: str) -> None:
        """The runs worker itself raised (the app's one handler calls this)."""
        self._set_running(False)
        self._status(f"error: {text}")

    # -- choosing a run -------------------------------------------------------------------------

    @on(DataTable.RowSelected, "#table4")
    @on(DataTable.RowHighlighted, "#table4")
    def _result_row(self, event) -> None:
        if event.row_key is not None and event.row_key.value is not None:
            self.choose(int(event.row_key.value))

    def choose(self, index: int) -> None:
        """Make run `index` the chosen one: the views draw it, the board tab sends it."""
        self.selected = index
        self.post_message(RunChosen(self.runs[index]))

    # -- export ---------------------------------------------------------------------------------

    def action_export(self) -> None:
        """Export the chosen run's joint motion (.mod, .csv or .json, by the file's suffix)."""
        if self.selected is None:
            self.notify("choose a run in Table 4 to export it", severity="warning")
            return
        run = self.runs[self.selected]
        r = run.result
        initial = str(Path.cwd() / f"{run.scenario.name}-{r.algorithm}-seed{r.seed}.csv")

        def done(path: str | None) -> None:
            if not path:
                return
            from core.export import ExportError

            try:
                line = export(run, path)
            except ExportError as e:
                self.notify(f"not exported: {e}", title="export", severity="error", timeout=8)
                return
            self.notify(line, title="export")
            self._status(line)

        self.app.push_screen(
            PathDialog(f"Export {run.label} to (.mod ABB RAPID, .csv, .json ROS)", initial),
            done,
        )
