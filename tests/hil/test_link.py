"""Link behaviour: failures are one clear line with their cause, refusals go to their own call,
cancel and progress, and no port write under the link's lock."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from hil.board import ramp_trajectory
from hil.link import Link, LinkError, LinkStalled, Rejected
from hil.proxy import FaultProxy, Faults
from hil.rig import Rig

pytestmark = pytest.mark.hil


def test_a_port_that_does_not_exist_is_a_one_line_link_error():
    with pytest.raises(LinkError, match="cannot open /dev/ttyNOPE9") as err:
        Link("/dev/ttyNOPE9")
    assert "\n" not in str(err.value)


def test_a_board_that_vanishes_in_mid_session_is_a_one_line_link_error(firmware_image):
    rig = Rig("sim")
    board = rig.connect()
    try:
        board.arm([0] * 6, 45.0)
        rig.close()  # the simulated Uno goes away, as an unplugged USB cable would
        with pytest.raises(LinkError, match="went away|no STATUS|acknowledged nothing") as err:
            board.status()
        assert "\n" not in str(err.value)
    finally:
        board.close()


# -- errors belong to their call, stalls name their cause, threads --------------------------------

GRIP = 45.0


@pytest.fixture
def sim_board(firmware_image):
    rig = Rig("sim")
    board = rig.connect()
    try:
        yield rig, board
    finally:
        board.close()
        rig.close()


def test_each_refusal_is_raised_once_by_the_call_it_answers(sim_board):
    _, board = sim_board
    board.arm(np.zeros(6), GRIP)
    bad = np.zeros((2, 6))
    bad[1, 1] = 121.0  # q2 over its 120 deg
    for _ in range(6):
        with pytest.raises(Rejected, match="OUT_OF_LIMIT"):
            board.stream([0.0, 5.0], bad, GRIP, check=False)
    st = board.status()  # no old refusal comes out of a later call
    assert st.rejected == 6 and st.error_name == "OUT_OF_LIMIT"
    board.hold()
    board.resume()


def test_a_silent_board_is_reported_as_silent_within_the_stall_deadline(firmware_image):
    t, q = ramp_trajectory(3.0, 0.2)
    with Rig("sim") as rig, FaultProxy(rig.port, seed=4) as px:
        board = rig.connect(px.port)
        try:
            board.arm(q[0], GRIP)
            lost = Faults(frame_drop=1.0)
            px.set_faults(to_board=lost, to_host=lost)  # the board hears and says nothing
            with pytest.raises(LinkStalled) as err:
                board.stream(t, q, GRIP, stall_s=1.0)
        finally:
            board.close()
    assert err.value.cause == "board silent" and "\n" not in str(err.value)
    assert "the board is silent" in str(err.value)


def test_a_board_whose_queue_stays_full_is_reported_as_refusing(sim_board):
    _, board = sim_board
    t, q = ramp_trajectory(3.0, 0.1)  # 30 segments: more than its queue holds
    board.arm(q[0], GRIP)
    board.hold()  # nothing runs, so the queue never frees a slot
    with pytest.raises(LinkStalled) as err:
        board.stream(t, q, GRIP, stall_s=1.0)
    assert err.value.cause == "board refusing" and "queue stays full in state HOLD" in str(
        err.value
    )


def test_cancel_sends_stop_and_progress_is_reported(sim_board):
    _, board = sim_board
    t, q = ramp_trajectory(3.0, 0.1)
    board.arm(q[0], GRIP)
    cancel = threading.Event()
    seen = []

    def progress(pr):
        seen.append(pr)
        if pr.executed >= 3:
            cancel.set()

    rep = board.stream(t, q, GRIP, cancel=cancel, progress=progress)
    assert rep.cancelled
    st = board.status()
    assert st.state_name == "STOPPED" and st.error_name == "STOP_BYTE"
    assert 3 <= st.segments_executed < len(t) - 1
    sent = [pr.sent for pr in seen]
    assert sent == sorted(sent) and all(pr.total == len(t) - 1 for pr in seen)
    assert all(pr.acknowledged <= pr.sent and 0 < pr.link_quality <= 1 for pr in seen)


def test_the_link_never_writes_to_the_port_while_holding_its_lock(sim_board):
    _, board = sim_board
    link = board.link
    owned = []
    write = link._serial.write

    def spy(data):
        owned.append(link._cv._is_owned())  # does the writing thread hold the condition?
        return write(data)

    link._serial.write = spy
    t, q = ramp_trajectory(1.0, 0.05)
    board.arm(q[0], GRIP)
    board.stream(t, q, GRIP)
    board.link.sync()
    board.stop()
    assert len(owned) > 20 and not any(owned)
