"""The scenario editor: every field of the scenario format, the obstacles table, checked as typed.

The widget holds no validation of its own: it writes what is typed into the `ScenarioDocument`
and shows the issues that `core.scenario.parse` reports, next to the field they name.
"""

from __future__ import annotations

from textual import on
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, VerticalScroll
from textual.coordinate import Coordinate
from textual.message import Message
from textual.widgets import Button, DataTable, Input, Label, Select, Static

from esaco_tui.data.document import FIELDS, KIND, OBSTACLE_FIELDS, Check, ScenarioDocument

SECTIONS = {
    "name": "Cell",
    "start.position": "Start and goal",
    "planner.algorithm": "Planner (defaults: the paper's section 4.1)",
    "arm.preset": "Arm (optional): a preset",
    "arm.urdf": "... or a URDF arm (instead of a preset)",
    "arm.gripper.length": "The project's gripper on the URDF's flange (optional)",
    "part.size": "Part being carried (optional)",
}
PLACEHOLDERS = {"vec3": "x, y, z", "nums": "a, b, ...", "strs": "folder, folder, ...",
                "scale": "s, or sx, sy, sz"}  # fmt: skip


def fid(key: str) -> str:
    return "f-" + key.replace(".", "-").replace("_", "-")


def obid(variant: str, key: str) -> str:
    """The input of an obstacle field: ob-name, ob-min, ob-max for a box; ob-mesh-name,
    ob-mesh, ob-position, ob-rpy-deg, ob-scale for a mesh."""
    if variant == "mesh" and key == "name":
        return "ob-mesh-name"
    return "ob-" + key.replace("_", "-")


OB_INPUTS = {obid(v, k): (v, k) for v, fs in OBSTACLE_FIELDS.items() for k, _, _ in fs}


def placeholder(kind: str) -> str:
    text = PLACEHOLDERS.get(kind.rstrip("?"), "")
    if kind.endswith("?"):
        text = (text + " (optional)").strip()
    return text


class ObstacleTable(DataTable):
    BINDINGS = [
        Binding("a", "add", "Add box"),
        Binding("d", "duplicate", "Duplicate"),
        Binding("delete,x", "delete", "Delete"),
    ]

    def action_add(self) -> None:
        self.post_message(ScenarioEditor.ObstacleCommand("add"))

    def action_duplicate(self) -> None:
        self.post_message(ScenarioEditor.ObstacleCommand("duplicate"))

    def action_delete(self) -> None:
        self.post_message(ScenarioEditor.ObstacleCommand("delete"))


class ScenarioEditor(VerticalScroll):
    """Fields in file units; posts `Edited` after every change."""

    class Edited(Message):
        """The document changed (it may be invalid now)."""

    class ObstacleCommand(Message):
        def __init__(self, command: str) -> None:
            super().__init__()
            self.command = command

    def __init__(self, document: ScenarioDocument, **kw) -> None:
        super().__init__(**kw)
        self.document = document
        self.obstacle_index = 0

    def compose(self) -> ComposeResult:
        yield Static("", id="general-issues", classes="issues")
        for key, label, kind in FIELDS:
            if key == "planner.algorithm":
                yield from self._compose_obstacles()
            if key in SECTIONS:
                yield Label(SECTIONS[key], classes="section")
            with Horizontal(classes="field"):
                yield Label(label, classes="field-label")
                if kind.startswith("choice:"):
                    names = kind.split(":", 1)[1].split(",")
                    current = self.document.text(key)
                    if current and current not in names:  # keep what the file says
                        names.append(current)
                    yield Select(
                        [(o, o) for o in names],
                        value=current if current in names else names[0],
                        allow_blank=False,
                        compact=True,
                        id=fid(key),
                    )
                else:
                    yield Input(placeholder=placeholder(kind), compact=True, id=fid(key))
            yield Static("", id=fid(key) + "-error", classes="error")

    def _compose_obstacles(self) -> ComposeResult:
        yield Label("Obstacles (boxes and meshes; a add a box, d duplicate, x delete)",
                    classes="section")  # fmt: skip
        table = ObstacleTable(id="obstacles", cursor_type="row", zebra_stripes=True)
        table.add_columns("name", "min", "max", "size")
        yield table
        for variant, fields in OBSTACLE_FIELDS.items():  # the selected obstacle's are shown
            for key, label, kind in fields:
                wid = obid(variant, key)
                with Horizontal(classes=f"field ob-field ob-{variant}", id=wid + "-row"):
                    yield Label(label, classes="field-label")
                    yield Input(placeholder=placeholder(kind), compact=True, id=wid)
        yield Static("", id="ob-error", classes="error")
        with Horizontal(id="ob-buttons"):
            yield Button("Add", id="ob-add", compact=True)
            yield Button("Duplicate", id="ob-duplicate", compact=True)
            yield Button("Delete", id="ob-delete", compact=True, variant="error")

    def on_mount(self) -> None:
        self._fields = {key: self.query_one("#" + fid(key)) for key in KIND}
        self._errors = {key: self.query_one("#" + fid(key) + "-error", Static) for key in KIND}
        self.load(self.document)

    # -- showing the document -------------------------------------------------------------------

    def load(self, document: ScenarioDocument) -> None:
        """Show another document (after open or save)."""
        self.document = document
        with self.prevent(Input.Changed, Select.Changed):
            for key, _, kind in FIELDS:
                text = document.text(key)
                if kind.startswith("choice:"):
                    sel = self.query_one("#" + fid(key), Select)
                    options = kind.split(":", 1)[1].split(",")
                    if text and text not in options:
                        options.append(text)  # what the file says, checked like the rest
                    sel.set_options([(o, o) for o in options])
                    sel.value = text if text in options else options[0]
                else:
                    self.query_one("#" + fid(key), Input).value = text
        self.obstacle_index = 0
        self.rebuild_obstacles()
        self.show_check(document.check())

    def _obstacle_cells(self, i: int) -> tuple[str, str, str, str]:
        doc = self.document
        if doc.obstacle_variant(i) == "mesh":
            return (doc.obstacle_text(i, "name"), "mesh " + doc.obstacle_text(i, "mesh"),
                    "at " + doc.obstacle_text(i, "position"),
                    "scale " + (doc.obstacle_text(i, "scale") or "1"))  # fmt: skip
        name, lo, hi = doc.obstacle_texts(i)
        o = doc.obstacles[i]
        try:
            size = " x ".join(f"{b - a:g}" for a, b in zip(o["min"], o["max"]))
        except (KeyError, TypeError):
            size = "?"
        return name, lo, hi, size

    def rebuild_obstacles(self) -> None:
        table = self.query_one("#obstacles", ObstacleTable)
        table.clear()
        n = len(self.document.obstacles)
        for i in range(n):
            table.add_row(*self._obstacle_cells(i))
        table.styles.height = min(max(n, 1), 8) + 1
        self.obstacle_index = min(self.obstacle_index, max(n - 1, 0))
        if n:
            table.move_cursor(row=self.obstacle_index)
        self._fill_obstacle_inputs()

    def _obstacle_variant(self) -> str:
        doc = self.document
        return doc.obstacle_variant(self.obstacle_index) if doc.obstacles else "box"

    def _fill_obstacle_inputs(self) -> None:
        """The selected obstacle's fields (a box's, or a mesh's), filled in."""
        has = bool(self.document.obstacles)
        variant = self._obstacle_variant()
        with self.prevent(Input.Changed):
            for wid, (v, key) in OB_INPUTS.items():
                self.query_one(f"#{wid}-row").display = v == variant
                inp = self.query_one("#" + wid, Input)
                inp.value = (
                    self.document.obstacle_text(self.obstacle_index, key)
                    if has and v == variant
                    else ""
                )
                inp.disabled = not has

    def show_check(self, check: Check) -> None:
        """Put every issue next to its field; mark fields with problems."""
        for key in KIND:
            msgs = check.for_field(key)
            err = self._errors[key]
            text = "\n".join(msgs)
            if err.display != bool(msgs) or text != getattr(err, "_shown", ""):
                err.update(text)
                err._shown = text
                err.display = bool(msgs)
            self._fields[key].set_class(bool(msgs), "invalid")
        general = check.general()
        g = self.query_one("#general-issues", Static)
        g.update("\n".join(general))
        g.display = bool(general)
        table = self.query_one("#obstacles", ObstacleTable)
        bad_rows = set()
        for i in range(len(self.document.obstacles)):
            if check.for_obstacle(i):
                bad_rows.add(i)
        msgs = check.for_obstacle(self.obstacle_index) if self.document.obstacles else []
        others = sorted(bad_rows - {self.obstacle_index})
        if others:
            msgs = msgs + [f"also problems in rows {', '.join(str(i + 1) for i in others)}"]
        ob_err = self.query_one("#ob-error", Static)
        ob_err.update("\n".join(msgs))
        ob_err.display = bool(msgs)
        for wid in OB_INPUTS:
            self.query_one("#" + wid).set_class(
                bool(check.for_obstacle(self.obstacle_index)), "invalid"
            )
        table.set_class(bool(bad_rows), "invalid")

    # -- edits ----------------------------------------------------------------------------------

    @on(Input.Changed)
    def _input_changed(self, event: Input.Changed) -> None:
        wid = event.input.id or ""
        if wid.startswith("ob-"):
            if not self.document.obstacles or wid not in OB_INPUTS:
                return
            if OB_INPUTS[wid][0] == "box":
                name = self.query_one("#ob-name", Input).value
                lo = self.query_one("#ob-min", Input).value
                hi = self.query_one("#ob-max", Input).value
                self.document.set_obstacle(self.obstacle_index, name, lo, hi)
            else:
                self.document.set_obstacle_text(self.obstacle_index, OB_INPUTS[wid][1], event.value)
            table = self.query_one("#obstacles", ObstacleTable)
            for c, text in enumerate(self._obstacle_cells(self.obstacle_index)):
                table.update_cell_at(Coordinate(self.obstacle_index, c), text)
        else:
            key = self._key_of(wid)
            if key is None:
                return
            self.document.set_text(key, event.value)
        event.stop()
        self._edited()

    @on(Select.Changed)
    def _select_changed(self, event: Select.Changed) -> None:
        key = self._key_of(event.select.id or "")
        if key is None or event.value is Select.BLANK or event.value != event.select.value:
            return
        if self.document.text(key) == event.value:
            return
        self.document.set_text(key, str(event.value))
        event.stop()
        self._edited()

    def _key_of(self, wid: str) -> str | None:
        for key in KIND:
            if fid(key) == wid:
                return key
        return None

    def _edited(self) -> None:
        self.show_check(self.document.check())
        self.post_message(self.Edited())

    @on(DataTable.RowHighlighted, "#obstacles")
    def _row(self, event: DataTable.RowHighlighted) -> None:
        if event.cursor_row != self.obstacle_index and 0 <= event.cursor_row < len(
            self.document.obstacles
        ):
            self.obstacle_index = event.cursor_row
            self._fill_obstacle_inputs()
            self.show_check(self.document.check())

    @on(Button.Pressed, "#ob-add")
    def _add(self) -> None:
        self.obstacle_command("add")

    @on(Button.Pressed, "#ob-duplicate")
    def _dup(self) -> None:
        self.obstacle_command("duplicate")

    @on(Button.Pressed, "#ob-delete")
    def _del(self) -> None:
        self.obstacle_command("delete")

    @on(ObstacleCommand)
    def _command(self, event: ObstacleCommand) -> None:
        event.stop()
        self.obstacle_command(event.command)

    def obstacle_command(self, command: str) -> None:
        doc = self.document
        if command == "add":
            self.obstacle_index = doc.add_obstacle()
        elif not doc.obstacles:
            self.app.notify("no obstacle selected", severity="warning")
            return
        elif command == "duplicate":
            self.obstacle_index = doc.duplicate_obstacle(self.obstacle_index)
        elif command == "delete":
            doc.delete_obstacle(self.obstacle_index)
            self.obstacle_index = max(0, self.obstacle_index - 1)
        self.rebuild_obstacles()
        self._edited()

    def select_obstacle(self, index: int) -> None:
        self.obstacle_index = index
        self.query_one("#obstacles", ObstacleTable).move_cursor(row=index)
        self._fill_obstacle_inputs()
        self.show_check(self.document.check())
