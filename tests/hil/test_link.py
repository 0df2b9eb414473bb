"""Link behaviour: failures are one clear line with their cause, refusals go to their own call,
cancel and progress, and no port write under the link's lock."""

from __future__ import annotations

import gc
import threading

import numpy as np
import pytest

from hil import measure
from hil.board import ramp_trajectory
from hil.link import Link, LinkError, LinkStalled, Rejected, realtime_thread
from hil.proxy import FaultProxy, Faults
from hil.rig import Rig
from hil.sim import F_CPU_HZ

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


def test_a_realtime_section_keeps_the_heap_that_was_there_out_of_the_collector():
    # a full collection walks every tracked object while holding the GIL: inside a realtime
    # section (a stream, a keep-alive) the objects from before it are frozen, in any thread,
    # however the sections nest, and given back when the last one ends
    base = gc.get_freeze_count()
    heap = [[i] for i in range(200_000)]
    inner = []

    def other_thread():
        with realtime_thread():
            inner.append(gc.get_freeze_count())

    with realtime_thread():
        frozen = gc.get_freeze_count()
        with realtime_thread():
            nested = gc.get_freeze_count()
        t = threading.Thread(target=other_thread)
        t.start()
        t.join()
        after_nested = gc.get_freeze_count()
    assert frozen >= base + len(heap)
    assert nested >= frozen and after_nested >= frozen and inner[0] >= frozen
    assert gc.get_freeze_count() == base
    del heap


@pytest.mark.parametrize("lost_s", [0.45, 0.9, 1.2])
def test_while_every_answer_is_lost_the_resends_keep_the_board_from_its_silence_hold(
    firmware_image, lost_s
):
    # The board holds after 250 ms without a good frame. While the host hears nothing back it
    # keeps resending, every 50 ms at most (no back-off beyond it on a serial line),
    # so the board, which hears every resend, keeps moving. Gaps measured at the chip (cycles).
    # At 0.9 s and 1.2 s more of the board's answers are lost than its frame numbers can count (256):
    # that is no restart (the uptime in STATUS tells), and the link works on.
    t, q = ramp_trajectory(3.0, 0.2)
    with Rig("sim") as rig, FaultProxy(rig.port, seed=6) as px:
        board = rig.connect(px.port)
        try:
            board.arm(q[0], GRIP)
            board.stream(t, q, GRIP, wait=False)
            since = rig.cycle()
            px.set_faults(to_host=Faults(frame_drop=1.0))  # the board hears, the host does not
            with pytest.raises(LinkStalled), realtime_thread():  # as inside Board's calls
                board.link.request_status(timeout_s=lost_s)
            until = rig.cycle()
            px.set_faults(to_host=Faults())
            st = board.status()
            cycles = [c for c, _ in measure.rx_frames(rig.uno, since) if c <= until]
        finally:
            board.close()
    # a go-back-N round writes several frames back to back: a gap over 5 ms starts a round
    c = np.array(cycles)
    rounds = c[np.concatenate([[True], np.diff(c) > 0.005 * F_CPU_HZ])]
    every = np.diff(rounds) / F_CPU_HZ
    print(f"{len(cycles)} frames in {len(rounds)} rounds at the chip in "
          f"{(until - since) / F_CPU_HZ:.2f} s of lost answers; resend rounds every "
          f"{np.median(every) * 1000:.1f} ms (median), the two longest "
          f"{np.sort(every)[-2] * 1000:.1f} and {every.max() * 1000:.1f} ms")  # fmt: skip
    assert len(rounds) >= 8
    # the back-off stops at 50 ms (plus the reader's 5 ms poll): with the old 80 ms ceiling
    # the rounds came 77-85 ms apart once it was reached. One late round is let pass (a machine
    # too busy even for a real-time thread, e.g. the VM's steal time); not two
    assert np.median(every) <= 0.060 and np.sort(every)[-2] <= 0.065
    assert st.state_name == "MOVING" and st.error_name != "TIMEOUT_HOLD"
