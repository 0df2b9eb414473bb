"""One run's line in the runs tab: its name, state and a progress bar over its iterations.

Cheap to show while the planning process runs beside it on the same cores: a waiting run's bar
is an empty one, not Textual's indeterminate bar (animated at 15 frames a second, one per row),
and the state label, whose size is fixed by the stylesheet, is repainted without a layout pass
(a layout pass of the whole screen costs tens of milliseconds)."""

from __future__ import annotations

from textual.app import ComposeResult
from textual.containers import Horizontal
from textual.widgets import Label, ProgressBar


class RunProgress(Horizontal):
    """One run's line: its name, state and a progress bar over its iterations."""

    def __init__(self, index: int, planner: str, seed: int) -> None:
        super().__init__(id=f"run-{index}", classes="run-progress")
        self.label = f"{planner} seed {seed}"

    def compose(self) -> ComposeResult:
        yield Label(self.label, classes="run-label")
        yield ProgressBar(total=1, show_eta=False, classes="run-bar")
        yield Label("waiting", classes="run-state")

    def advance(self, it: int, n: int) -> None:
        self.query_one(ProgressBar).update(total=n, progress=it)
        self.query_one(".run-state", Label).update("running", layout=False)

    def finish(self, state: str) -> None:
        bar = self.query_one(ProgressBar)
        if state == "done":
            bar.update(progress=bar.total)
        self.query_one(".run-state", Label).update(state, layout=False)
        self.set_class(state != "done", "failed")
