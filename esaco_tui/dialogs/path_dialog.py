"""Ask for a file or folder path; dismisses with the text (or None on cancel)."""

from __future__ import annotations

from pathlib import Path

from textual import on
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import ModalScreen
from textual.widgets import Button, Footer, Input, Label, Static


class PathDialog(ModalScreen[str | None]):
    BINDINGS = [
        Binding("f9", "app.stop_board", "STOP"),  # in every footer (STOP from every screen)
        Binding("escape", "dismiss(None)", "Cancel"),
    ]

    def __init__(self, title: str, initial: str = "", must_exist: bool = False, ok: str = "OK"):
        super().__init__(classes="dialog-screen")
        self.title_text = title
        self.initial = initial
        self.must_exist = must_exist
        self.ok = ok

    def compose(self) -> ComposeResult:
        with Vertical(classes="dialog"):
            yield Label(self.title_text, id="question")
            yield Input(self.initial, id="path")
            yield Static("", id="path-error", classes="error")
            with Horizontal(classes="dialog-buttons"):
                yield Button(self.ok, id="ok", variant="primary")
                yield Button("Cancel", id="cancel")
        yield Footer()

    def on_mount(self) -> None:
        self.query_one("#path-error").display = False
        self.query_one("#path", Input).focus()

    @on(Input.Submitted)
    @on(Button.Pressed, "#ok")
    def _ok(self) -> None:
        text = self.query_one("#path", Input).value.strip()
        err = self.query_one("#path-error", Static)
        problem = None
        if not text:
            problem = "type a file name"
        elif self.must_exist and not Path(text).expanduser().is_file():
            problem = f"{text}: no such file"
        if problem:
            err.update(problem)
            err.display = True
            return
        self.dismiss(str(Path(text).expanduser()))

    @on(Button.Pressed, "#cancel")
    def _cancel(self) -> None:
        self.dismiss(None)
