"""The runs tab: which planners, how many runs; a progress bar per run; the convergence plot; the
results in the shape of the paper's Table 4 (every run) and Table 5 (per planner)."""

from __future__ import annotations

import math
import time

from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical, VerticalScroll
from textual.widgets import Button, DataTable, Input, Label, ProgressBar, SelectionList, Static
from textual_plotext import PlotextPlot

from esaco_tui.data.results import (
    TABLE4_COLUMNS,
    TABLE5_COLUMNS,
    RunRow,
    summarise,
    table4_cells,
    table5_cells,
)

DEFAULT_SELECTED = ("aco", "eaco", "esaco", "astar")


class RunProgress(Horizontal):
    """One run's line: its name, state and a progress bar over its iterations."""

    def __init__(self, index: int, planner: str, seed: int) -> None:
        super().__init__(id=f"run-{index}", classes="run-progress")
        self.label = f"{planner} seed {seed}"

    def compose(self) -> ComposeResult:
        yield Label(self.label, classes="run-label")
        yield ProgressBar(total=None, show_eta=False, classes="run-bar")
        yield Label("waiting", classes="run-state")

    def advance(self, it: int, n: int) -> None:
        self.query_one(ProgressBar).update(total=n, progress=it)
        self.query_one(".run-state", Label).update("running")

    def finish(self, state: str) -> None:
        bar = self.query_one(ProgressBar)
        if bar.total is None:
            bar.update(total=1, progress=1 if state == "done" else 0)
        elif state == "done":
            bar.update(progress=bar.total)
        self.query_one(".run-state", Label).update(state)
        self.set_class(state != "done", "failed")


class ConvergencePlot(PlotextPlot):
    """Best length so far (cm) against the iteration, for the finished runs and the live one."""

    def on_mount(self) -> None:
        self.series: list[tuple[str, list[float]]] = []
        self.live: tuple[str, list[float]] | None = None
        self._drawn = 0.0
        self.redraw()

    def clear_series(self) -> None:
        self.series = []
        self.live = None
        self.redraw()

    def redraw_soon(self) -> None:
        """Redraw at most four times a second while a run streams its progress."""
        if time.monotonic() - self._drawn > 0.25:
            self.redraw()

    def redraw(self) -> None:
        self._drawn = time.monotonic()
        plt = self.plt
        plt.clear_data()
        live = self.live[0] if self.live else (self.series[-1][0] if self.series else "")
        plt.title(f"best length/cm  {live}".rstrip())
        plt.xlabel("iteration")
        # the live run and the last three finished ones, unlabelled: a legend would fill the plot
        shown = self.series[-3:] + ([self.live] if self.live else [])
        for _, ys in shown:
            pts = [(i + 1, y) for i, y in enumerate(ys) if y is not None and math.isfinite(y)]
            if pts:
                plt.plot([p[0] for p in pts], [p[1] for p in pts], marker="braille")
        self.refresh()


class RunsPanel(Vertical):
    def __init__(self, planners: list[str], **kw) -> None:
        super().__init__(**kw)
        self.planners = planners
        self.rows: list[RunRow] = []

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
        t4 = DataTable(id="table4", cursor_type="row", zebra_stripes=True)
        t4.add_columns(*TABLE4_COLUMNS)
        yield t4
        yield Label("Per planner (Table 5; std = sample standard deviation)", classes="section")
        t5 = DataTable(id="table5", cursor_type="none")
        t5.add_columns(*TABLE5_COLUMNS)
        yield t5

    def selected_planners(self) -> list[str]:
        return list(self.query_one("#planners", SelectionList).selected)

    def set_running(self, running: bool) -> None:
        self.query_one("#run", Button).disabled = running
        self.query_one("#cancel", Button).disabled = not running

    def status(self, text: str) -> None:
        self.query_one("#run-status", Static).update(text)

    async def start(self, jobs: list[tuple[str, int]]) -> None:
        prog = self.query_one("#progress", VerticalScroll)
        await prog.remove_children()
        await prog.mount_all([RunProgress(i, a, s) for i, (a, s) in enumerate(jobs)])
        self.query_one(ConvergencePlot).clear_series()

    def progress_row(self, index: int) -> RunProgress | None:
        try:
            return self.query_one(f"#run-{index}", RunProgress)
        except Exception:
            return None

    def add_result(self, row: RunRow, key: str) -> None:
        t4 = self.query_one("#table4", DataTable)
        t4.add_row(*table4_cells(row), key=key)
        t5 = self.query_one("#table5", DataTable)
        t5.clear()
        for s in summarise(self.rows):
            t5.add_row(*table5_cells(s))
