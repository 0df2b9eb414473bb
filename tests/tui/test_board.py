"""Pilot tests of the board tab on the simulated Uno (the real firmware in simavr): connect shows
HELLO, arm, send the chosen run's motion, telemetry moves, STOP freezes it; a failed plan and a
point-only plan are refused with one line and nothing reaches the board."""

from __future__ import annotations

import shutil

import pytest
from textual.widgets import DataTable, Input, Log, SelectionList

from esaco_tui.app import EsacoApp
from esaco_tui.data.document import ScenarioDocument
from tests.tui.conftest import run_async, wait_for

SIZE = (120, 40)

needs_sim = pytest.mark.skipif(
    shutil.which("make") is None or shutil.which("avr-gcc") is None,
    reason="the simulated Uno needs make and avr-gcc (./dev.sh setup installs them)",
)


def plan_one(app, planner: str):
    sl = app.query_one("#planners", SelectionList)
    sl.deselect_all()
    sl.select(planner)
    app.query_one("#runs-per-planner", Input).value = "1"


async def connect_and_arm(app, pilot) -> None:
    board = app.board_tab
    await pilot.press("f7")
    await pilot.click("#connect")
    await wait_for(pilot, lambda: board.session.connected, 30, "the simulated Uno")
    await wait_for(pilot, lambda: board.telemetry is not None, 10, "telemetry")
    await pilot.click("#arm")
    await wait_for(pilot, lambda: board.telemetry.state == "IDLE", 10, "armed, IDLE")


@needs_sim
def test_connect_sim_send_telemetry_moves_and_stop_freezes_it(paper_copy):
    async def go():
        app = EsacoApp(ScenarioDocument.open(paper_copy), record_dir="recordings")
        async with app.run_test(size=SIZE) as pilot:
            await pilot.pause()
            plan_one(app, "esaco")
            await pilot.press("ctrl+r")
            runs = app.runs_tab.runs
            await wait_for(pilot, lambda: runs and not runs[0].verifying, 180, "a verified run")
            board = app.board_tab
            await connect_and_arm(app, pilot)
            hello = str(app.query_one("#hello").render())
            assert "HELLO from simulated Uno" in hello and "protocol 1" in hello
            run = app.runs_tab.runs[0]
            assert run.result.success and run.motion is not None
            assert "verified motion" in str(app.query_one("#trajectory").render())
            home = board.telemetry.q_deg
            await pilot.click("#send")
            await wait_for(pilot, lambda: board.telemetry.state == "MOVING", 10, "MOVING")
            await wait_for(
                pilot,
                lambda: max(abs(a - b) for a, b in zip(board.telemetry.q_deg, home)) > 5,
                10,
                "the joints to move",
            )
            assert board.telemetry.queue_fill > 0
            # the send's progress, from Board.stream's callback, as it went
            sent = app.query_one("#send-progress")
            await wait_for(pilot, lambda: "segments sent" in str(sent.render()), 10, "progress")
            total = len(run.motion.trajectory) - 1
            assert f"/{total} segments sent" in str(sent.render())
            await pilot.press("f9")  # STOP, from the footer key
            await wait_for(pilot, lambda: board.telemetry.state == "STOPPED", 5, "STOPPED")
            frozen = board.telemetry.q_deg
            count = board.telemetry_count
            await wait_for(pilot, lambda: board.telemetry_count >= count + 5, 5, "more telemetry")
            assert board.telemetry.q_deg == frozen  # STOP froze the arm
            assert board.telemetry.last_error == "STOP_BYTE"
            assert app.is_running
            # Arm after the STOP: the board knows where it stands, and an ARM at home would ramp
            # there along a line no check passed; it is armed where it stands, nothing moves...
            assert board.telemetry.pose_known
            await pilot.click("#arm")
            await wait_for(pilot, lambda: board.telemetry.state == "IDLE", 10, "armed again")
            assert board.telemetry.q_deg[:6] == frozen[:6]
            log = app.query_one("#board-log", Log)
            assert any("armed where it stands" in line for line in log.lines)
            # ... and the send plans and verifies the approach from there, then moves
            queued = board.telemetry.segments_queued
            await pilot.click("#send")
            await wait_for(
                pilot,
                lambda: any("approach planned and verified from there" in x for x in log.lines),
                60,
                "the approach from the stopped pose",
            )
            await wait_for(pilot, lambda: board.telemetry.state == "MOVING", 10, "MOVING again")
            await wait_for(
                pilot, lambda: board.telemetry.segments_queued > queued, 10, "segments queued"
            )
            await pilot.press("f9")
            await wait_for(pilot, lambda: board.telemetry.state == "STOPPED", 5, "STOPPED again")
            await pilot.click("#disconnect")
            await wait_for(pilot, lambda: not board.session.connected, 10, "disconnect")

    run_async(go())


def walled(paper_copy):
    """The paper scene with a wall across x = 10..11 cm: no planner can find a path."""
    text = paper_copy.read_text() + (
        '\n[[obstacles]]\nname = "wall"\nmin = [10, 0, 0]\nmax = [11, 25, 25]\n'
    )
    paper_copy.write_text(text)
    return ScenarioDocument.open(paper_copy)


def point_only(paper_copy):
    """The paper scene with `[arm] preset = "none"`: a path for the gripper point, no joints."""
    doc = ScenarioDocument.open(paper_copy)
    doc.set_text("arm.preset", "none")
    return doc


@needs_sim
@pytest.mark.parametrize(
    "make_doc, planner, line",
    [
        (walled, "astar", "not sent: astar seed 1 did not succeed (no path"),
        (point_only, "esaco", "not sent: esaco seed 1 has no arm trajectory (a point-only plan"),
    ],
    ids=["failed-plan", "point-only-plan"],
)
def test_a_run_without_a_verified_motion_is_refused_and_nothing_reaches_the_board(
    paper_copy, make_doc, planner, line
):
    async def go():
        app = EsacoApp(make_doc(paper_copy), record_dir="recordings")
        async with app.run_test(size=SIZE) as pilot:
            await pilot.pause()
            assert app.document.check().ok
            plan_one(app, planner)
            await pilot.press("ctrl+r")
            await wait_for(pilot, lambda: app.runs_tab.runs, 180, "the run")
            table = app.query_one("#table4", DataTable)
            table.focus()
            table.move_cursor(row=0)  # choose it (a failed run is not chosen by itself)
            await pilot.pause()
            assert app.chosen is app.runs_tab.runs[0]
            assert line in str(app.query_one("#trajectory").render())
            await connect_and_arm(app, pilot)
            board = app.board_tab
            queued = board.telemetry.segments_queued
            await pilot.click("#send")
            await wait_for(
                pilot,
                lambda: any(n.message.startswith(line) for n in app._notifications),
                5,
                "the refusal",
            )
            refusals = [n.message for n in app._notifications if n.message.startswith("not sent")]
            assert len(refusals) == 1 and "\n" not in refusals[0]
            count = board.telemetry_count
            await wait_for(pilot, lambda: board.telemetry_count >= count + 3, 5, "telemetry")
            assert board.telemetry.segments_queued == queued  # nothing reached the board
            assert board.telemetry.state == "IDLE"
            assert not any(w.group == "board-send" for w in app.workers)

    run_async(go())


def test_a_missing_port_and_stop_without_a_board_are_messages_not_crashes(paper_copy):
    async def go():
        app = EsacoApp(
            ScenarioDocument.open(paper_copy), board_target="/dev/ttyNOPE0", connect=True
        )
        async with app.run_test(size=SIZE) as pilot:
            await wait_for(
                pilot,
                lambda: any(
                    "cannot connect to /dev/ttyNOPE0" in n.message for n in app._notifications
                ),
                10,
                "the error",
            )
            assert not app.board_tab.session.connected and app.is_running
            await pilot.press("f9")
            await pilot.pause()
            assert any("no board connected" in n.message for n in app._notifications)
            assert app.is_running

    run_async(go())


WALL = '\n[[obstacles]]\nname = "wall"\nmin = [10, 4, 9.5]\nmax = [11, 12, 17]\n'


def refusals(app) -> list[str]:
    return [n.message for n in app._notifications if n.message.startswith("not sent")]


@needs_sim
def test_a_motion_verified_in_another_cell_is_refused_until_replanned_and_armed_in_this_one(
    paper_copy, tmp_path
):
    """Plan the paper scene, connect and arm, then open a copy with a wall across that path:
    Send is refused in one line naming both cells and nothing reaches the board; Table 4 and the
    views say the run is stale. Re-planned in the new cell, the send is refused until Arm binds
    the board to it; then it goes."""
    walled = tmp_path / "walled.toml"
    walled.write_text(paper_copy.read_text().replace("paper-3-obstacles", "walled") + WALL)

    async def go():
        app = EsacoApp(ScenarioDocument.open(paper_copy), record_dir="recordings")
        async with app.run_test(size=SIZE) as pilot:
            await pilot.pause()
            plan_one(app, "astar")
            await pilot.press("ctrl+r")
            runs = app.runs_tab.runs
            await wait_for(pilot, lambda: runs and not runs[0].verifying, 180, "a verified run")
            paper_cell = app.cell
            await connect_and_arm(app, pilot)
            board = app.board_tab
            assert board.session.cell == paper_cell
            app.open_path(str(walled))
            await wait_for(
                pilot, lambda: app.cell is not None and app.cell != paper_cell, 10, "open"
            )
            walled_cell = app.cell
            assert "STALE" in str(app.query_one("#view-note").render())
            t4 = app.query_one("#table4", DataTable)
            assert t4.get_row_at(0)[0] == "STALE" and t4.get_row_at(0)[-1] == paper_cell.label
            queued = board.telemetry.segments_queued
            await pilot.press("f7")  # the board tab shown, the focus on the tab bar: keys work
            await pilot.press("s")
            await wait_for(pilot, lambda: refusals(app), 5, "the refusal")
            (line,) = refusals(app)
            assert "\n" not in line
            assert paper_cell.label in line and walled_cell.label in line
            count = board.telemetry_count
            await wait_for(pilot, lambda: board.telemetry_count >= count + 3, 5, "telemetry")
            assert board.telemetry.segments_queued == queued  # nothing reached the board
            assert board.telemetry.state == "IDLE"
            # re-planned in the walled cell: the new run is chosen, fresh; the board still
            # stands in the paper cell as far as the app knows, so Arm must bind it first
            await pilot.press("ctrl+r")
            await wait_for(
                pilot,
                lambda: len(runs) == 2 and not runs[1].verifying and runs[1].motion is not None,
                180,
                "the run in the walled cell",
            )
            assert app.chosen is runs[1] and runs[1].cell == walled_cell
            assert t4.get_row_at(1)[0] == "" and t4.get_row_at(1)[-1] == walled_cell.label
            await pilot.press("f7")
            await pilot.press("s")
            await wait_for(pilot, lambda: len(refusals(app)) == 2, 5, "the second refusal")
            assert "Arm binds the board" in refusals(app)[1]
            await pilot.press("a")
            await wait_for(pilot, lambda: board.session.cell == walled_cell, 10, "armed")
            await wait_for(pilot, lambda: board.telemetry.state == "IDLE", 10, "IDLE")
            await pilot.press("s")
            await wait_for(
                pilot, lambda: board.telemetry.segments_queued > queued, 20, "segments queued"
            )
            assert len(refusals(app)) == 2
            await pilot.press("f9")
            await wait_for(pilot, lambda: board.telemetry.state == "STOPPED", 5, "STOPPED")

    run_async(go())


def numbers_after(text: str, label: str) -> list[int]:
    """The whole numbers in `text` after `label` (up to the next ';')."""
    import re

    part = text.split(label, 1)[1].split(";")[0]
    return [int(v) for v in re.findall(r"\d+", part)]


@needs_sim
def test_after_two_sends_and_a_stop_the_panel_shows_what_the_boards_status_says(paper_copy):
    async def go():
        app = EsacoApp(ScenarioDocument.open(paper_copy), record_dir="recordings")
        async with app.run_test(size=SIZE) as pilot:
            await pilot.pause()
            plan_one(app, "astar")
            await pilot.press("ctrl+r")
            runs = app.runs_tab.runs
            await wait_for(pilot, lambda: runs and runs[0].motion is not None, 180, "a motion")
            await connect_and_arm(app, pilot)
            board = app.board_tab
            first = board.telemetry.segments_executed
            await pilot.press("s")  # the first send runs to its end
            await wait_for(pilot, lambda: board.telemetry.state == "MOVING", 10, "MOVING")
            await wait_for(
                pilot,
                lambda: board.telemetry.state == "IDLE" and board.telemetry.queue_fill == 0,
                60,
                "the first send's end",
            )
            assert board.telemetry.segments_executed > first
            ex0, qu0 = board.telemetry.segments_executed, board.telemetry.segments_queued
            await pilot.press("s")  # the second: from where the first ended, then STOP
            await wait_for(pilot, lambda: board.telemetry.segments_executed > ex0 + 3, 60, "run")
            await pilot.press("f9")
            await pilot.pause()
            # STOPPED on the panel at once, before any STATUS says so
            assert "STOPPED" in str(app.query_one("#state").render())
            await wait_for(pilot, lambda: board.telemetry.state == "STOPPED", 5, "STOPPED")
            count = board.telemetry_count
            await wait_for(pilot, lambda: board.telemetry_count >= count + 3, 5, "telemetry")
            st = board.session.poll()  # the board's own STATUS, read now (the arm is frozen)
            await wait_for(pilot, lambda: board.telemetry_count >= count + 5, 5, "telemetry")
            state = str(app.query_one("#state").render())
            assert f"state {st.state}" in state and f"last error {st.last_error}" in state
            assert st.state == "STOPPED" and st.last_error == "STOP_BYTE"
            queue = str(app.query_one("#queue-text").render())
            assert numbers_after(queue, "board since boot:") == [
                st.segments_executed,
                st.segments_queued,
            ]
            sent = str(app.query_one("#send-progress").render())
            queued, executed = numbers_after(sent, "board:")
            assert (queued, executed) == (st.segments_queued - qu0, st.segments_executed - ex0)
            s, total, acked = numbers_after(sent, "this send:")
            assert acked <= s <= total and executed <= queued
            health = str(app.query_one("#health").render())
            written, resends = numbers_after(health, "%:")[:2]
            assert resends <= written  # counts that cannot exceed each other
            await pilot.click("#disconnect")
            await wait_for(pilot, lambda: not board.session.connected, 10, "disconnect")
            await pilot.pause()
            for name in ("#state", "#telemetry", "#queue-text", "#health"):
                assert str(app.query_one(name).render()).strip() == "", name

    run_async(go())


def test_at_80x24_stop_and_send_are_on_screen_and_the_board_keys_work_without_focus(paper_copy):
    async def go():
        app = EsacoApp(ScenarioDocument.open(paper_copy), record_dir="recordings")
        async with app.run_test(size=(80, 24)) as pilot:
            await pilot.press("f7")
            await pilot.pause()
            screen = app.screen.region
            for name in ("#stop", "#send"):
                button = app.query_one(name)
                region = button.region
                assert region.width > 0 and screen.contains_region(region), name
                assert app.screen.get_widget_at(region.x + 1, region.y)[0] is button, name
            # the focus stays where f7 left it (the tab bar), and "c" connects
            assert app.focused is not None and app.board_tab not in app.focused.ancestors
            await pilot.press("c")
            await pilot.pause()
            log = app.query_one("#board-log", Log)
            assert any("connecting to" in line for line in log.lines)

    run_async(go())


@needs_sim
def test_v_reverifies_a_stale_run_in_the_cell_shown_and_sends_it_only_if_it_passes(
    paper_copy, tmp_path
):
    """A stale run re-verified on request: through a wall across its path it is refused (the
    motion stage's reason, one line, nothing queued); in a cell that changed away from its
    path (a box in a far corner) it passes and is sent."""
    walled = tmp_path / "walled.toml"
    walled.write_text(paper_copy.read_text().replace("paper-3-obstacles", "walled") + WALL)
    corner = tmp_path / "corner.toml"
    corner.write_text(
        paper_copy.read_text().replace("paper-3-obstacles", "corner")
        + '\n[[obstacles]]\nname = "far"\nmin = [23, 22, 22]\nmax = [25, 25, 25]\n'
    )

    async def go():
        app = EsacoApp(ScenarioDocument.open(paper_copy), record_dir="recordings")
        async with app.run_test(size=SIZE) as pilot:
            await pilot.pause()
            plan_one(app, "astar")
            await pilot.press("ctrl+r")
            runs = app.runs_tab.runs
            await wait_for(pilot, lambda: runs and runs[0].motion is not None, 180, "a motion")
            stale = runs[0]
            board = app.board_tab
            await pilot.press("f7")
            await pilot.press("c")
            await wait_for(pilot, lambda: board.telemetry is not None, 30, "telemetry")
            log = app.query_one("#board-log", Log)
            for path, passes in ((walled, False), (corner, True)):
                app.open_path(str(path))
                await wait_for(pilot, lambda p=path: app.cell.name == p.stem, 10, "opened")
                assert board.chosen is stale  # no run of this cell yet: the stale one stays
                await pilot.press("f7")
                await pilot.press("a")  # the board now stands in this cell
                await wait_for(pilot, lambda: board.session.cell == app.cell, 10, "armed")
                await wait_for(pilot, lambda: board.telemetry.state == "IDLE", 10, "IDLE")
                queued = board.telemetry.segments_queued
                await pilot.press("s")  # stale: refused
                await wait_for(
                    pilot, lambda: any("the cell is now" in x for x in log.lines), 5, "refusal"
                )
                await pilot.press("v")
                if not passes:
                    await wait_for(
                        pilot,
                        lambda: any(
                            f"re-verified in cell {app.cell.label}:" in x for x in log.lines
                        ),
                        120,
                        "the re-verification's refusal",
                    )
                    line = next(x for x in log.lines if "re-verified in cell" in x)
                    assert "not sent" in line and "refused" in line
                    count = board.telemetry_count
                    await wait_for(pilot, lambda c=count: board.telemetry_count >= c + 3, 5, "tm")
                    assert board.telemetry.segments_queued == queued
                else:
                    await wait_for(
                        pilot,
                        lambda q=queued: board.telemetry.segments_queued > q,
                        120,
                        "the re-verified motion sent",
                    )
                    assert any("it passes; sending" in x for x in log.lines)
                    await pilot.press("f9")
                    await wait_for(pilot, lambda: board.telemetry.state == "STOPPED", 5, "STOP")

    run_async(go())
