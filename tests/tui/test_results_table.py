"""The runs tab's screen work while a batch runs: Table 4 grows without a layout of the screen,
and the run list scrolls a page at a time (esaco_tui/widgets/results_table.py,
`RunsTab._keep_in_view`). Both count what Textual does (layouts, scroll positions), never time."""

from __future__ import annotations

from textual.app import App, ComposeResult
from textual.containers import VerticalScroll
from textual.widgets import DataTable, Static, TabbedContent

from esaco_tui.app import EsacoApp
from esaco_tui.data.document import ScenarioDocument
from esaco_tui.messages import RunStarted
from esaco_tui.widgets.results_table import ResultsTable
from esaco_tui.widgets.run_progress import RunProgress
from tests.tui.conftest import run_async_value, wait_for


class TableApp(App):
    """A fixed-height table under a fixed header, as Table 4 sits in the runs tab."""

    CSS = "#t { height: 10; } #above { height: 3; }"

    def __init__(self, table_class) -> None:
        super().__init__()
        self.table_class = table_class

    def compose(self) -> ComposeResult:
        yield Static("above", id="above")
        t = self.table_class(id="t")
        t.add_columns("run", "seed", "length/cm")
        yield t


def _grow(table_class):
    """Rows added in three steps: (layouts after each step, and what the table showed)."""

    async def go():
        app = TableApp(table_class)
        async with app.run_test(size=(60, 20)) as pilot:
            await pilot.pause()
            layouts = []
            app.screen.screen_layout_refresh_signal.subscribe(
                app, lambda _screen: layouts.append(1), immediate=True
            )
            table = app.query_one("#t", DataTable)
            seen = []

            async def add(first: int, n: int) -> None:
                for i in range(first, first + n):
                    table.add_row(f"run{i:02d}", str(i), f"{20 + i / 10:.3f}")
                await pilot.pause()
                await pilot.pause()
                seen.append(
                    {
                        "layouts": len(layouts),
                        "rows": table.row_count,
                        "scrollbar": table.show_vertical_scrollbar,
                        "thumb": table.vertical_scrollbar.window_virtual_size
                        if table.show_vertical_scrollbar
                        else None,
                        "virtual": table.virtual_size.height,
                        "screen": app.export_screenshot(),
                    }
                )

            await add(0, 3)  # room for them: the table repaints, nothing moves
            await add(3, 12)  # more than 10 lines: the scroll bar appears
            await add(15, 10)  # the scroll bar is there: its length follows
            table.focus()
            table.move_cursor(row=table.row_count - 1)
            await pilot.pause()
            await pilot.pause()
            end = (table.scroll_y, table.max_scroll_y, app.export_screenshot())
            return seen, end

    return run_async_value(go())


def test_table_4_grows_without_a_layout_of_the_screen_and_keeps_its_scroll_bar_right():
    seen, (scroll_y, max_scroll_y, screen) = _grow(ResultsTable)
    first, overflow, more = seen
    # three rows in a table with room: drawn, and no layout of the screen
    assert first["layouts"] == 0 and first["rows"] == 3 and not first["scrollbar"]
    assert "run02" in first["screen"]
    # past its height: the scroll bar appears (a layout: the visible area changes)
    assert overflow["layouts"] >= 1 and overflow["scrollbar"]
    assert overflow["thumb"] == overflow["virtual"] == 16  # the header and 15 rows
    assert "run07" in overflow["screen"]
    # ten more rows: the scroll bar's length follows them, still without a layout
    assert more["layouts"] == overflow["layouts"]
    assert more["thumb"] == more["virtual"] == 26
    # and the last row can be scrolled to
    assert scroll_y == max_scroll_y > 0 and "run24" in screen


def test_a_plain_datatable_lays_out_the_screen_for_every_row_added():
    """What the table above avoids (so the first test can fail): Textual's own DataTable asks for
    a layout of the screen whenever a row changes its scrollable size."""
    seen, _ = _grow(DataTable)
    assert seen[0]["layouts"] >= 1 and seen[2]["layouts"] > seen[1]["layouts"]


def test_the_run_list_scrolls_a_page_at_a_time_and_keeps_the_running_run_in_view(paper_copy):
    async def go():
        app = EsacoApp(ScenarioDocument.open(paper_copy), record_dir="recordings")
        async with app.run_test(size=(120, 40)) as pilot:
            await pilot.pause()
            app.query_one("#tabs", TabbedContent).active = "runs"  # as ctrl+r shows it
            runs = app.runs_tab
            runs.jobs = [("esaco", seed) for seed in range(1, 11)]
            prog = app.query_one("#progress", VerticalScroll)
            await prog.mount_all([RunProgress(i, a, s) for i, (a, s) in enumerate(runs.jobs)])
            await pilot.pause()
            shown = prog.scrollable_content_region.height
            positions = []
            for i in range(len(runs.jobs)):
                runs.post_message(RunStarted(i))
                row = app.query_one(f"#run-{i}", RunProgress)
                await wait_for(
                    pilot,
                    lambda row=row: prog.scroll_y <= row.virtual_region.y < prog.scroll_y + shown,
                    10,
                    f"run {i} in view",
                )
                positions.append(prog.scroll_y)
            return shown, positions

    shown, positions = run_async_value(go())
    assert 1 < shown < 10  # the list is longer than its box
    # the running row becomes the top one when it leaves the view: a scroll per page, not per
    # run (one row at a time would take 10 - shown + 1 positions)
    assert positions == sorted(positions) and positions[0] == 0
    assert len(set(positions)) <= -(-10 // shown)
