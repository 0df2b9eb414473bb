"""Pilot tests of the scenario editor: open, edit an obstacle, invalid values, save atomically."""

from __future__ import annotations

import os

from textual.widgets import DataTable, Input, Static
from textual.widgets._footer import FooterKey

from core import scenario as sc
from esaco_tui.app import EsacoApp
from esaco_tui.data.document import ScenarioDocument
from esaco_tui.dialogs.confirm import ConfirmDialog
from tests.tui.conftest import run_async, wait_for

SIZE = (120, 40)


def text_of(widget) -> str:
    return str(widget.render())


def new_app(path) -> EsacoApp:
    return EsacoApp(ScenarioDocument.open(path), record_dir="recordings")


async def set_input(pilot, selector: str, text: str, typed: bool = False) -> None:
    """Put `text` in an input: assigned (an Input.Changed, as typing gives) or typed key by key."""
    inp = pilot.app.query_one(selector, Input)
    inp.focus()
    if typed:
        inp.value = ""
        await pilot.press(*list(text))
    else:
        inp.value = text
    await pilot.pause()


def test_open_edit_an_obstacle_invalid_value_refused_fix_and_save_atomically(paper_copy):
    async def go():
        before = paper_copy.read_bytes()
        app = new_app(paper_copy)
        async with app.run_test(size=SIZE) as pilot:
            await pilot.pause()
            # open: the scene's name and its obstacles
            assert "paper-3-obstacles" in app.title
            table = app.query_one("#obstacles", DataTable)
            names = [table.get_row_at(i)[0] for i in range(table.row_count)]
            assert names == ["B1", "B2", "B3"]
            assert app.query_one("#f-start-position", Input).value == "1, 10, 1"
            assert not app.document.dirty and "modified" not in app.sub_title

            # edit an obstacle: the table, the document and the views follow
            app.query_one("#editor").select_obstacle(1)
            await set_input(pilot, "#ob-max", "14, 11, 9.5")
            assert table.get_row_at(1)[2] == "14, 11, 9.5"
            assert app.document.obstacles[1]["max"] == [14, 11, 9.5]
            assert app.document.dirty and "modified" in app.sub_title
            assert app.query_one("#view-xy").scene.boxes[1][2][0] == 0.14  # metres

            # an invalid value: its message, as `esaco check` words it, and no save
            app.query_one("#editor").select_obstacle(0)
            await set_input(pilot, "#ob-max", "2, 12, 8")  # max below min on x
            err = text_of(app.query_one("#ob-error", Static))
            # the same message `esaco check` prints for this file
            bad = sc.to_dict(sc.load(paper_copy))
            bad["obstacles"][0]["max"] = [2, 12, 8]
            try:
                sc.parse(bad)
            except sc.ScenarioError as e:
                expected = f"{e.issues[0].key}: {e.issues[0].message}"
            assert expected in err
            assert "must be below max" in err
            await pilot.press("ctrl+s")
            await pilot.pause()
            assert paper_copy.read_bytes() == before  # nothing written
            assert app.document.dirty

            await set_input(pilot, "#f-workspace-resolution", "fine", typed=True)
            res_err = text_of(app.query_one("#f-workspace-resolution-error", Static))
            assert "workspace.resolution: must be a number, got a string 'fine'" in res_err

            # fix both
            await set_input(pilot, "#f-workspace-resolution", "1")
            await set_input(pilot, "#ob-max", "7.5, 12, 8")
            assert not app.query_one("#ob-error", Static).display
            assert app.document.check().ok
            inode = os.stat(paper_copy).st_ino
            await pilot.press("ctrl+s")
            await pilot.pause()
            saved = sc.load(paper_copy)
            assert saved.obstacles[0].max[0] == 0.075
            assert saved.obstacles[1].max[0] == 0.14
            assert os.stat(paper_copy).st_ino != inode  # replaced by rename: atomic
            assert not [p for p in paper_copy.parent.iterdir() if p.name.endswith(".tmp")]
            assert not app.document.dirty and "modified" not in app.sub_title

    run_async(go())


def test_quit_with_unsaved_changes_asks_first(paper_copy):
    async def go():
        app = new_app(paper_copy)
        async with app.run_test(size=SIZE) as pilot:
            await pilot.pause()
            # the command palette offers the main actions
            titles = {c.title for c in app.get_system_commands(app.screen)}
            for action in (
                "Run planners",
                "Save scenario",
                "Open scenario",
                "Connect board",
                "Send trajectory",
                "STOP board",
                "Help",
            ):
                assert action in titles
            await set_input(pilot, "#f-name", "renamed")
            await pilot.press("ctrl+q")
            await pilot.pause()
            assert isinstance(app.screen, ConfirmDialog)
            # STOP is in the dialog's footer and works from it (no board here: it says so)
            keys = {(k.key, k.description) for k in app.screen.query(FooterKey)}
            assert ("f9", "STOP") in keys
            await pilot.press("f9")
            await pilot.pause()
            assert any("STOP: no board connected" in n.message for n in app._notifications)
            assert isinstance(app.screen, ConfirmDialog)
            await pilot.click("#cancel")
            await pilot.pause()
            assert not isinstance(app.screen, ConfirmDialog) and app.is_running
            assert app.query_one("#f-name", Input).value == "renamed"
            await app.action_quit()  # the palette's Quit asks too
            await pilot.pause()
            assert isinstance(app.screen, ConfirmDialog)
            await pilot.click("#cancel")
            await pilot.pause()
            await pilot.press("ctrl+q")
            await pilot.pause()
            await pilot.click("#quit")
            await wait_for(pilot, lambda: not app.is_running, 5, "the app to quit")
        assert sc.load(paper_copy).name == "paper-3-obstacles"  # not saved

    run_async(go())


def test_add_duplicate_delete_boxes_then_save_as_and_open_again(paper_copy, tmp_path):
    async def go():
        app = new_app(paper_copy)
        target = tmp_path / "copy.toml"
        async with app.run_test(size=SIZE) as pilot:
            await pilot.pause()
            table = app.query_one("#obstacles", DataTable)
            table.focus()
            await pilot.press("a")
            await pilot.pause()
            assert table.row_count == 4
            await pilot.press("d")
            await pilot.pause()
            assert table.row_count == 5
            names = [table.get_row_at(i)[0] for i in range(5)]
            assert len(set(names)) == 5  # duplicates get a new name
            await pilot.press("x", "x")
            await pilot.pause()
            assert table.row_count == 3
            assert app.document.check().ok
            await set_input(pilot, "#f-goal-position", "21, 9, 12")
            await pilot.press("f2")
            await pilot.pause()
            app.screen.query_one("#path", Input).value = str(target)
            await pilot.press("enter")
            await pilot.pause()
            assert sc.load(target).goal.position == (0.21, 0.09, 0.12)
            assert app.document.path == target and not app.document.dirty
            app.open_path(str(paper_copy))
            await pilot.pause()
            assert app.query_one("#f-goal-position", Input).value == "21, 8, 12"

    run_async(go())
