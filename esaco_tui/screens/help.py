"""The help screen: every key of the app."""

from __future__ import annotations

from rich.table import Table
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import VerticalScroll
from textual.screen import ModalScreen
from textual.widgets import Footer, Static

KEYS = (
    ("f9", "STOP the board (real-time STOP byte), from every screen"),
    ("ctrl+s", "save the scenario (refused while it has problems)"),
    ("f2", "save the scenario as another file"),
    ("ctrl+o", "open a scenario file"),
    ("ctrl+n", "new scenario"),
    ("ctrl+r", "run the selected planners"),
    ("f8", "cancel the runs"),
    ("f5 / f6 / f7", "scenario / runs / board tab"),
    ("ctrl+p", "command palette (every action by name)"),
    ("f1", "this help"),
    ("ctrl+q", "quit (asks first when there are unsaved changes)"),
    ("tab / shift+tab", "next / previous field"),
    ("a / d / x", "in the obstacles table: add / duplicate / delete a box"),
    ("enter / arrows", "in the results table: show that run's path in the views"),
    ("e", "in the runs tab: export the chosen run (.mod / .csv / .json)"),
    ("c / a / s / r", "in the board tab: connect / arm at home / send / refresh ports"),
)


class HelpScreen(ModalScreen[None]):
    BINDINGS = [
        Binding("f9", "app.stop_board", "STOP"),  # in every footer (STOP from every screen)
        Binding("escape,f1,q", "dismiss", "Close"),
    ]

    def compose(self) -> ComposeResult:
        t = Table(title="ESACO planner: keys", expand=True, show_lines=False)
        t.add_column("key", style="bold cyan", no_wrap=True)
        t.add_column("what it does")
        for k, what in KEYS:
            t.add_row(k, what)
        with VerticalScroll(classes="dialog help"):
            yield Static(t)
            yield Static(
                "Values are in the scenario's units (cm by default), angles in degrees. "
                "Problems are checked as you type, with the messages of `esaco check`.",
                classes="hint",
            )
        yield Footer()
