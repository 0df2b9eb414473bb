"""Pilot test of the board tab on the simulated Uno (the real firmware in simavr): connect shows
HELLO, arm, send the selected result's trajectory, telemetry moves, STOP freezes it."""

from __future__ import annotations

import shutil

import pytest
from textual.widgets import Input, SelectionList

from esaco_tui.app import EsacoApp
from esaco_tui.data.document import ScenarioDocument
from tests.tui.conftest import run_async, wait_for

SIZE = (120, 40)

pytestmark = pytest.mark.skipif(
    shutil.which("make") is None or shutil.which("avr-gcc") is None,
    reason="the simulated Uno needs make and avr-gcc (./dev.sh setup installs them)",
)


def test_connect_sim_send_telemetry_moves_and_stop_freezes_it(paper_copy):
    async def go():
        app = EsacoApp(ScenarioDocument.open(paper_copy), record_dir="recordings")
        async with app.run_test(size=SIZE) as pilot:
            await pilot.pause()
            sl = app.query_one("#planners", SelectionList)
            sl.deselect_all()
            sl.select("esaco")
            app.query_one("#runs-per-planner", Input).value = "1"
            await pilot.press("ctrl+r")
            await wait_for(pilot, lambda: app.results, 60, "an ESACO result")
            await pilot.press("f7")
            await pilot.click("#connect")
            await wait_for(pilot, lambda: app.session.connected, 30, "the simulated Uno")
            await wait_for(pilot, lambda: app.telemetry is not None, 10, "telemetry")
            hello = str(app.query_one("#hello").render())
            assert "HELLO from simulated Uno" in hello and "protocol 1" in hello
            # the arm model's trajectory when the plan has one, else the labelled synthetic one
            source = "arm model" if app.results[0].trajectory is not None else "synthetic"
            assert source in str(app.query_one("#trajectory").render())
            await pilot.click("#arm")
            await wait_for(pilot, lambda: app.telemetry.state == "IDLE", 10, "armed, IDLE")
            home = app.telemetry.q_deg
            await pilot.click("#send")
            await wait_for(pilot, lambda: app.telemetry.state == "MOVING", 10, "MOVING")
            await wait_for(
                pilot,
                lambda: max(abs(a - b) for a, b in zip(app.telemetry.q_deg, home)) > 5,
                10,
                "the joints to move",
            )
            assert app.telemetry.queue_fill > 0
            await pilot.press("f9")  # STOP, from the footer key
            await wait_for(pilot, lambda: app.telemetry.state == "STOPPED", 5, "STOPPED")
            frozen = app.telemetry.q_deg
            count = app.telemetry_count
            await wait_for(pilot, lambda: app.telemetry_count >= count + 5, 5, "more telemetry")
            assert app.telemetry.q_deg == frozen  # STOP froze the arm
            assert app.telemetry.last_error == "STOP_BYTE"
            assert app.is_running
            await pilot.click("#disconnect")
            await wait_for(pilot, lambda: not app.session.connected, 10, "disconnect")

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
            assert not app.session.connected and app.is_running
            await pilot.press("f9")
            await pilot.pause()
            assert any("no board connected" in n.message for n in app._notifications)
            assert app.is_running

    run_async(go())
