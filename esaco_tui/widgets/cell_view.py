"""A projection of the cell (top XY, side XZ or YZ) painted in character cells."""

from __future__ import annotations

from rich.text import Text
from textual.reactive import reactive
from textual.widget import Widget

from esaco_tui.data.projection import TITLES, Scene, project

STYLES = {
    "empty": "#3a3a3a",
    "label": "bold #ffffff on #5f5f87",
    "path": "bold #ffd75f",
    "start": "bold #000000 on #5fd75f",
    "goal": "bold #000000 on #ff5f5f",
}
BOX_COLOURS = ("#5f87af", "#875faf", "#5faf87", "#af875f", "#af5f87", "#87af5f")


class CellView(Widget):
    """One projection; set `scene` (a `Scene` or None) to redraw."""

    scene: reactive[Scene | None] = reactive(None, always_update=True)

    def __init__(self, view: str, **kw) -> None:
        super().__init__(**kw)
        self.view = view
        self.border_title = TITLES[view]

    def watch_scene(self, scene: Scene | None) -> None:
        if scene is not None:
            a, b = {"xy": ("x", "y"), "xz": ("x", "z"), "yz": ("y", "z")}[self.view]
            self.border_subtitle = f"{a} → , {b} ↑"

    def render(self) -> Text:
        w, h = self.size.width, self.size.height
        if self.scene is None or w < 2 or h < 2:
            return Text("no valid scenario", style="italic #808080")
        out = Text(no_wrap=True, overflow="crop")
        for r, row in enumerate(project(self.scene, self.view, w, h)):
            if r:
                out.append("\n")
            run, run_style = [], None
            for cell in row:
                if cell.style == "obstacle":
                    style = BOX_COLOURS[cell.index % len(BOX_COLOURS)]
                elif cell.style == "label":
                    style = f"bold #ffffff on {BOX_COLOURS[cell.index % len(BOX_COLOURS)]}"
                else:
                    style = STYLES[cell.style]
                if style != run_style and run:
                    out.append("".join(run), run_style)
                    run = []
                run_style = style
                run.append(cell.char)
            if run:
                out.append("".join(run), run_style)
        return out
