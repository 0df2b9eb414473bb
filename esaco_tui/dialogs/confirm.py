"""A question with a few answers; dismisses with the chosen answer's id (or "cancel")."""

from __future__ import annotations

from textual import on
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import ModalScreen
from textual.widgets import Button, Footer, Label


class ConfirmDialog(ModalScreen[str]):
    BINDINGS = [
        Binding("f9", "app.stop_board", "STOP"),  # in every footer (STOP from every screen)
        Binding("escape", "dismiss('cancel')", "Cancel"),
    ]

    def __init__(self, question: str, answers: list[tuple[str, str, str]]) -> None:
        """`answers`: (id, label, button variant)."""
        super().__init__(classes="dialog-screen")
        self.question = question
        self.answers = answers

    def compose(self) -> ComposeResult:
        with Vertical(classes="dialog"):
            yield Label(self.question, id="question")
            with Horizontal(classes="dialog-buttons"):
                for aid, label, variant in self.answers:
                    yield Button(label, id=aid, variant=variant)  # type: ignore[arg-type]
        yield Footer()

    @on(Button.Pressed)
    def _pressed(self, event: Button.Pressed) -> None:
        self.dismiss(event.button.id or "cancel")
