"""The recording switch: each run, and each board session, goes to its own .rrd file in the
chosen folder, and the last file's path is shown."""

from __future__ import annotations

from textual.widgets import Input, SelectionList, Switch

from esaco_tui.app import EsacoApp
from esaco_tui.data import recording
from esaco_tui.data.document import ScenarioDocument
from tests.tui.conftest import run_async, wait_for

SIZE = (120, 40)


def test_recording_switch_writes_a_file_per_run_and_per_board_session(paper_copy, tmp_path):
    folder = tmp_path / "recordings"
    why = recording.recorder_status()

    async def go():
        app = EsacoApp(ScenarioDocument.open(paper_copy), record_dir=str(folder))
        async with app.run_test(size=SIZE) as pilot:
            await pilot.pause()
            app.query_one("#record", Switch).value = True
            await pilot.pause()
            last = app.query_one("#record-last")
            if why is not None:  # no recorder here: the switch says so and stays off
                assert why in str(last.render())
                assert app.query_one("#record", Switch).value is False
                return
            sl = app.query_one("#planners", SelectionList)
            sl.deselect_all()
            sl.select("astar")
            app.query_one("#runs-per-planner", Input).value = "2"
            await pilot.press("ctrl+r")
            await wait_for(pilot, lambda: len(list(folder.glob("run-*.rrd"))) == 2, 60, "2 files")
            await wait_for(pilot, lambda: app.last_recording is not None, 10, "the path shown")
            assert str(app.last_recording) in str(last.render()).replace("\n", "")
            await pilot.press("f7")
            await pilot.click("#connect")
            await wait_for(pilot, lambda: app.board_tab.telemetry_count >= 3, 30, "telemetry")
            await pilot.click("#disconnect")
            await wait_for(pilot, lambda: list(folder.glob("board-*.rrd")), 10, "board file")
            await wait_for(
                pilot, lambda: "board-" in str(app.last_recording), 10, "board file shown"
            )
        for f in folder.glob("*.rrd"):
            assert f.stat().st_size > 1000, f

    run_async(go())
