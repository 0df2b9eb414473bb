"""The scenario tab: the document being edited, its state line and the editor; open, new, save
and save as (each asking first where changes would be lost).

It owns the `ScenarioDocument` and posts `DocumentChanged` after every edit, open or save, so
the app can retitle itself and redraw the views.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from textual import on
from textual.app import ComposeResult
from textual.containers import Vertical
from textual.widgets import Static

from core.scenario import ScenarioError
from esaco_tui.data.document import ScenarioDocument
from esaco_tui.dialogs.confirm import ConfirmDialog
from esaco_tui.dialogs.path_dialog import PathDialog
from esaco_tui.messages import DocumentChanged
from esaco_tui.widgets.scenario_editor import ScenarioEditor


class ScenarioTab(Vertical):
    def __init__(self, document: ScenarioDocument, **kw) -> None:
        super().__init__(**kw)
        self.document = document
        self.last_valid = document.check().scenario  # what the views show while it has problems

    def compose(self) -> ComposeResult:
        yield Static("", id="doc-state")
        yield ScenarioEditor(self.document, id="editor")

    def on_mount(self) -> None:
        self.show_state()

    def show_state(self) -> None:
        doc = self.document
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

    def _changed(self) -> None:
        self.show_state()
        self.post_message(DocumentChanged(self.document))

    @on(ScenarioEditor.Edited)
    def _edited(self) -> None:
        chk = self.document.check()
        if chk.ok:
            self.last_valid = chk.scenario
        self._changed()

    def replace(self, doc: ScenarioDocument) -> None:
        self.document = doc
        self.last_valid = doc.check().scenario
        self.query_one(ScenarioEditor).load(doc)
        self._changed()

    # -- saving ---------------------------------------------------------------------------------

    def save(self) -> None:
        if self.document.path is None:
            self.save_as()
            return
        self.save_to(self.document.path)

    def save_to(self, path) -> bool:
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
        self._changed()
        self.notify(f"saved {target}")
        return True

    def save_as(self) -> None:
        initial = str(self.document.path or Path.cwd() / f"{self.document.title}.toml")

        def done(path: str | None) -> None:
            if path:
                self.save_to(path)

        self.app.push_screen(PathDialog("Save the scenario as", initial, ok="Save"), done)

    def save_first(self) -> bool:
        """Save before going on (the "save" answer of a question); False if it did not."""
        if self.document.path is None:
            self.notify("save it first (f2: save as)", severity="warning")
            return False
        return self.save_to(self.document.path)

    # -- replacing the document -----------------------------------------------------------------

    def unless_dirty(self, then: Callable[[], None], question: str) -> None:
        """Run `then()` now, or after the user agrees to drop the unsaved changes."""
        if not self.document.dirty:
            then()
            return

        def answer(choice: str | None) -> None:
            if choice == "discard" or (choice == "save" and self.save_first()):
                then()

        self.app.push_screen(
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

    def open(self) -> None:
        def ask() -> None:
            doc = self.document
            initial = str(doc.path.parent if doc.path else Path.cwd()) + "/"
            self.app.push_screen(
                PathDialog("Open a scenario file", initial, must_exist=True, ok="Open"),
                self.open_path,
            )

        self.unless_dirty(ask, "The scenario has unsaved changes. Open another one?")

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
        self.replace(doc)
        self.notify(f"opened {path}")

    def new(self) -> None:
        self.unless_dirty(
            lambda: self.replace(ScenarioDocument()),
            "The scenario has unsaved changes. Start a new one?",
        )
