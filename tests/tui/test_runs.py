"""Pilot tests of the runs: ESACO in the planning process with progress, a result row, a
raising planner, cancel."""

from __future__ import annotations

import numpy as np
from textual.widgets import DataTable, Input, SelectionList

from core import planners
from esaco_tui.app import EsacoApp
from esaco_tui.data.document import ScenarioDocument
from tests.tui.conftest import run_async, run_async_value, wait_for

SIZE = (120, 40)


def choose(app, *names: str) -> None:
    sl = app.query_one("#planners", SelectionList)
    sl.deselect_all()
    for n in names:
        sl.select(n)


def test_ctrl_r_runs_esaco_with_progress_and_a_result_row_shown_in_the_views(paper_copy):
    async def go():
        app = EsacoApp(ScenarioDocument.open(paper_copy), record_dir="recordings")
        async with app.run_test(size=SIZE) as pilot:
            await pilot.pause()
            choose(app, "esaco")
            app.query_one("#runs-per-planner", Input).value = "2"
            await pilot.press("ctrl+r")
            table = app.query_one("#table4", DataTable)
            await wait_for(pilot, lambda: table.row_count == 2, 180, "two ESACO result rows")
            await wait_for(pilot, lambda: not app.query_one("#run").disabled, 60, "runs done")
            # the rows came when planned; the verified motions replaced them afterwards
            assert all(not r.verifying and r.motion is not None for r in app.runs_tab.runs)
            # progress advanced from the first iteration to N = 50, never backwards
            runs = app.runs_tab
            its = [i for run, i, _ in runs.progress_log if run == 0]
            assert its[0] == 1 and its[-1] == 50 and its == sorted(its)
            assert all(of == 50 for run, _, of in runs.progress_log)
            row = table.get_row_at(0)
            assert row[-1] == app.cell.label and row[-1].startswith("paper-3-obstacles [")
            assert row[0] == "" and row[1] == "esaco" and row[2] == "1" and row[7] == "yes"
            assert float(row[3]) > 22.9  # longer than the blocked straight segment
            summary = app.query_one("#table5", DataTable).get_row_at(0)
            assert summary[-1] == app.cell.label and summary[0] == "esaco" and summary[2] == "2/2"
            # selecting a row shows that run's path in the views
            table.focus()
            table.move_cursor(row=1)
            await pilot.pause()
            assert runs.selected == 1 and app.chosen is runs.runs[1]
            scene = app.query_one("#view-xz").scene
            assert np.array_equal(scene.path, runs.runs[1].result.path)
            bar = app.query_one("#run-1").query_one("ProgressBar")
            assert bar.progress == bar.total == 50

    run_async(go())


def test_a_planner_that_raises_shows_an_error_and_keeps_the_edits(paper_copy, monkeypatch):
    monkeypatch.setattr(planners, "PLANNERS", dict(planners.PLANNERS))  # the plugin adds one

    async def go():
        app = EsacoApp(
            ScenarioDocument.open(paper_copy),
            record_dir="recordings",
            plugins=("tests.tui.exploding_planner",),
        )
        async with app.run_test(size=SIZE) as pilot:
            await pilot.pause()
            name = app.query_one("#f-name", Input)
            name.value = "edited-before-the-run"
            await pilot.pause()
            choose(app, "exploding", "astar")
            app.query_one("#runs-per-planner", Input).value = "1"
            await pilot.press("ctrl+r")
            await wait_for(pilot, lambda: not app.query_one("#run").disabled, 30, "runs done")
            status = str(app.query_one("#run-status").render())
            assert "exploding seed 1 raised RuntimeError: the pheromone matrix caught fire" in (
                " ".join(n.message for n in app._notifications)
            )
            assert "finished" in status
            # the other planner still ran; the edit is still there and still unsaved
            assert [r.result.algorithm for r in app.runs_tab.runs] == ["astar"]
            assert name.value == "edited-before-the-run"
            assert app.document.doc["name"] == "edited-before-the-run" and app.document.dirty
            assert app.is_running

    run_async(go())


def test_cancel_stops_a_long_run(paper_copy):
    async def go():
        doc = ScenarioDocument.open(paper_copy)
        doc.set_text("planner.iterations", "100000")
        app = EsacoApp(doc, record_dir="recordings")
        async with app.run_test(size=SIZE) as pilot:
            await pilot.pause()
            choose(app, "aco")
            app.query_one("#runs-per-planner", Input).value = "1"
            await pilot.press("ctrl+r")
            bar = None
            await wait_for(pilot, lambda: app.query("#run-0"), 10, "the progress row")
            bar = app.query_one("#run-0").query_one("ProgressBar")
            await wait_for(pilot, lambda: (bar.progress or 0) > 2, 30, "some iterations")
            await pilot.press("f8")
            await wait_for(pilot, lambda: not app.query_one("#run").disabled, 20, "cancel")
            assert "cancelled" in str(app.query_one("#run-status").render())
            assert app.runs_tab.runs == []

    run_async(go())


def test_e_exports_the_chosen_runs_joint_motion_and_a_point_only_run_is_refused(
    paper_copy, tmp_path
):
    import csv

    from esaco_tui.dialogs.path_dialog import PathDialog

    async def export_to(app, pilot, target) -> None:
        table = app.query_one("#table4", DataTable)
        table.focus()
        await pilot.press("e")
        await wait_for(pilot, lambda: isinstance(app.screen, PathDialog), 5, "the dialog")
        app.screen.query_one("#path", Input).value = str(target)
        await pilot.press("enter")
        await pilot.pause()

    async def go(doc, planner, target):
        app = EsacoApp(doc, record_dir="recordings")
        async with app.run_test(size=SIZE) as pilot:
            await pilot.pause()
            choose(app, planner)
            app.query_one("#runs-per-planner", Input).value = "1"
            await pilot.press("ctrl+r")
            table = app.query_one("#table4", DataTable)
            await wait_for(pilot, lambda: table.row_count == 1, 180, "the run")
            await export_to(app, pilot, target)
            return app.runs_tab.runs[0], [n.message for n in app._notifications]

    target = tmp_path / "motion.csv"
    run, said = run_async_value(go(ScenarioDocument.open(paper_copy), "astar", target))
    rows = list(csv.reader(target.open()))
    traj = run.result.trajectory
    assert rows[0][0].startswith("t_s") and len(rows) - 1 == len(traj.t)
    assert np.allclose([float(v) for v in rows[-1][1:]], traj.q[-1], atol=1e-6)
    assert any(m.startswith(f"exported astar seed 1 to {target}") for m in said)

    doc = ScenarioDocument.open(paper_copy)
    doc.set_text("arm.preset", "none")
    target = tmp_path / "point.csv"
    run, said = run_async_value(go(doc, "astar", target))
    assert run.result.success and not target.exists()
    refused = [m for m in said if m.startswith("not exported")]
    assert len(refused) == 1 and "gripper path only" in refused[0]


def test_a_rerun_seed_replaces_its_row_and_table5_counts_it_once(paper_copy):
    async def go():
        app = EsacoApp(ScenarioDocument.open(paper_copy), record_dir="recordings")
        async with app.run_test(size=(120, 40)) as pilot:
            await pilot.pause()
            choose(app, "astar")
            app.query_one("#runs-per-planner", Input).value = "1"
            table = app.query_one("#table4", DataTable)
            t5 = app.query_one("#table5", DataTable)
            for _ in range(2):
                await pilot.press("ctrl+r")
                await wait_for(pilot, lambda: table.row_count == 1, 120, "the row")
                await wait_for(pilot, lambda: not app.query_one("#run").disabled, 60, "done")
            assert len(app.runs_tab.runs) == 1 and table.row_count == 1
            assert t5.row_count == 1 and t5.get_row_at(0)[1] == "1"  # runs: 1, not 2

    run_async(go())


def test_editing_the_cell_marks_its_runs_stale_and_undoing_the_edit_makes_them_current(paper_copy):
    from tests.tui.test_editor import set_input

    async def go():
        app = EsacoApp(ScenarioDocument.open(paper_copy), record_dir="recordings")
        async with app.run_test(size=(120, 40)) as pilot:
            await pilot.pause()
            choose(app, "astar")
            app.query_one("#runs-per-planner", Input).value = "1"
            await pilot.press("ctrl+r")
            table = app.query_one("#table4", DataTable)
            await wait_for(pilot, lambda: table.row_count == 1, 120, "the row")
            assert table.get_row_at(0)[0] == ""
            await pilot.press("f5")
            app.query_one("#editor").select_obstacle(1)
            await set_input(pilot, "#ob-max", "14, 11, 9.5")  # B2 grows: another cell
            assert table.get_row_at(0)[0] == "STALE"
            assert "STALE" in str(app.query_one("#view-note").render())
            await set_input(pilot, "#ob-max", "13.5, 11, 9.5")  # as it was: the same cell
            assert table.get_row_at(0)[0] == ""
            assert "path: astar seed 1" in str(app.query_one("#view-note").render())

    run_async(go())
