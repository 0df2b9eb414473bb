"""The app's board session (esaco_tui.data.board_session) on the simulated Uno, the real
firmware in simavr: what its telemetry poll does after the host fell silent during a send."""

from __future__ import annotations

import time

import pytest

from esaco_tui.data.board_session import BoardSession
from hil.board import ramp_trajectory

pytestmark = pytest.mark.hil

GRIP = 45.0


@pytest.fixture
def session(firmware_image):
    s = BoardSession()
    s.connect("sim")
    try:
        yield s
    finally:
        s.shutdown("the test ended")


def test_a_silence_hold_during_a_send_is_resumed_by_the_next_poll_and_the_motion_ends(session):
    """The app streams with wait=False: after the send returns, only its telemetry poll talks
    to the board. A host silent for 0.6 s of emulated time makes the board hold (TIMEOUT_HOLD);
    the next poll resumes it and the motion runs to its end, every segment executed. An
    operator's HOLD is not resumed (hil.board's own rule, tests/hil/test_conformance.py)."""
    t, q = ramp_trajectory(3.0, 0.2)
    session.arm(q[0], GRIP)
    session.send(t, q, GRIP)  # every segment acknowledged: the board runs its queue now
    session.rig.uno.run_for(0.6)  # the host says nothing meanwhile
    assert session.board.status().error_name == "TIMEOUT_HOLD"  # held (status does not resume)
    deadline = time.monotonic() + 30
    tm = session.poll()
    while not (tm.state == "IDLE" and tm.queue_fill == 0):
        assert tm.state in ("MOVING", "IDLE"), f"the board is {tm.state} ({tm.last_error})"
        assert time.monotonic() < deadline, "the motion did not end"
        time.sleep(0.05)
        tm = session.poll()
    assert tm.segments_executed == len(t) - 1
    assert session.board.silence_holds == 1
