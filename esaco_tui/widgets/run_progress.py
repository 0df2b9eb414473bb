"""One run's line in the runs tab: its name, state and a progress bar over its iterations."""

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
