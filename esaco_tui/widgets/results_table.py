"""Table 4 of the runs tab: a DataTable that grows by a row per run without a layout of the
whole screen.

Textual's DataTable sets its scrollable size (`virtual_size`) when a row is added, and that
reactive asks for a layout: in Textual a layout is of the whole screen (48-62 ms on the runs
tab, with the repaint after it). A 10-run batch made about ten of them for Table 4 alone.
Measured (`git show 2f642e7:docs/benchmarks.md`, its fourth part): over 30 runs this table takes the
screen's layouts from 45-51 to 16-17, but the app's CPU over the batch about the same, as the
repaints a new row still needs are most of that cost.

Table 4's size is set by the stylesheet (`height: 1fr`, the full width), not by its rows, so a
new row changes what it draws, not where anything is. Here its scrollable size repaints the
table only. A layout is still asked for where one is needed: where the table's own size depends
on its content (an `auto` dimension), and where a scroll bar must appear or go (the table's
visible area changes). Otherwise the scroll bars' lengths are set here, as a layout would.
"""

from __future__ import annotations

from textual.geometry import Size
from textual.reactive import Reactive
from textual.widgets import DataTable


class ResultsTable(DataTable):
    """A DataTable whose growth repaints it, and lays out the screen only when it must."""

    virtual_size = Reactive(Size(0, 0), layout=False)

    def watch_virtual_size(self, new: Size) -> None:
        if self.styles.auto_dimensions:
            self.refresh(layout=True)  # the table's size follows its rows
            return
        width, height = self.container_size
        if (new.height > height) != self.show_vertical_scrollbar or (
            new.width > width
        ) != self.show_horizontal_scrollbar:
            self.refresh(layout=True)  # a scroll bar appears or goes
            return
        if self.show_vertical_scrollbar:
            self.vertical_scrollbar.window_virtual_size = new.height
        if self.show_horizontal_scrollbar:
            self.horizontal_scrollbar.window_virtual_size = new.width
