"""The link under faults, on the simulated Uno: whole frames lost at 3, 5 and 10 %, byte flips,
a restart whose boot HELLO is lost, Ctrl-C, SIGTERM and SIGHUP during `esaco hil stream`, STOP behind a
full send queue, ARM from a far pose, SYNC with a payload. Timing from the emulator's cycle
counter and its byte log, never from host wall time."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from hil import measure
from hil import protocol as p
from hil.board import BoardError, ramp_trajectory
from hil.link import BoardRestarted, Rejected, raise_thread_priority
from hil.proxy import FaultProxy, Faults
from hil.rig import Rig
from hil.sim import F_CPU_HZ, SimulatedUno

pytestmark = pytest.mark.hil

GRIP = 45.0
HELLO = p.CODES.frame["HELLO"]
BYTE_CYCLES = F_CPU_HZ * 10 // 250000  # one 8N1 byte at 250000 baud, as the launcher feeds it
SLICE_CYCLES = 4000  # the launcher polls its pty every 4,000 cycles (250 us)
REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def q7(q, grip=GRIP):
    return np.column_stack([q, np.full(len(q), grip)])


def triangle(n: int, dt: float = 0.04):
    """q1 at a steady 40 deg/s (a triangle wave), q3 a slow sine: every segment's target differs
    from the one before, so a lost, doubled or swapped segment shows in the pulses."""
    t = np.arange(n + 1) * dt
    tri = 2 * np.abs(((t / 8.0) % 1.0) - 0.5)
    q = np.zeros((n + 1, 6))
    q[:, 0] = 160.0 * (0.5 - tri)
    q[:, 2] = 20.0 * np.sin(2 * np.pi * t / 5.0)
    return t, q


def first_segment_cycle(uno, since, segment_id=1):
    for cycle, frame in measure.rx_frames(uno, since):
        if isinstance(frame.message, p.Segment) and frame.message.segment_id == segment_id:
            return cycle
    raise AssertionError("no SEGMENT reached the chip")


def accepted_ids(uno, since):
    """The segment ids the board accepted, in the order it accepted them, from its byte log: a
    plain ACK(s) (flags 0) answers the frame with seq s it has just processed, so when that
    frame was a SEGMENT, its id was queued."""
    ev = uno.sync_events()
    events = sorted(
        [(c, 0, b) for c, b in ev.rx if c >= since] + [(c, 1, b) for c, b in ev.tx if c >= since]
    )
    rx, tx = p.FrameDecoder(strip_stop=True), p.FrameDecoder()
    last_by_seq: dict[int, p.Message] = {}
    ids = []
    for _, side, byte in events:
        for item in (tx if side else rx).feed(bytes([byte])):
            if not isinstance(item, p.Frame):
                continue
            if side == 0:
                last_by_seq[item.seq] = item.message
            elif isinstance(item.message, p.Ack) and item.message.flags == 0:
                m = last_by_seq.pop(item.message.seq, None)
                if isinstance(m, p.Segment):
                    ids.append(m.segment_id)
    return ids


# -- whole frames lost ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "frame_loss,flip",
    [(0.03, 0.001), (0.05, 0.001), (0.10, 0.001), (0.10, 0.01)],
    ids=["3%", "5%", "10%", "10%+1%flips"],
)
def test_at_frame_loss_every_segment_runs_once_in_order(firmware_image, frame_loss, flip):
    n = 200
    t, q = triangle(n)
    faults = Faults(frame_drop=frame_loss, flip=flip)
    with Rig("sim") as rig, FaultProxy(rig.port, seed=7, to_board=faults, to_host=faults) as px:
        board = rig.connect(px.port)
        try:
            board.arm(q[0], GRIP)
            since = rig.cycle()
            before = board.status()
            rep = board.stream(t, q, GRIP, timeout_s=120)
            st = board.status()
        finally:
            board.close()
        uno = rig.uno
        # the last widths go out at the next 20 ms servo frames, after the board reports IDLE
        # (the final-pose check below failed once in five CI runs without this)
        uno.run_for(0.15)
        start = first_segment_cycle(uno, since)
        frames = measure.servo_frames(uno, since=since)
        ids = accepted_ids(uno, since)
    tr = measure.tracking_error(frames, start, t, q7(q))
    end = measure.frozen_from(frames)
    motion_s = (frames.start[end] - start) / F_CPU_HZ if end is not None else float("nan")
    print(
        f"\n{frame_loss:.0%} frames lost + {flip:.1%} byte flips each way: "
        f"to board {px.stats.to_board.frames_dropped}/{px.stats.to_board.frames_in} frames "
        f"dropped, {px.stats.to_board.flipped} bytes flipped; to host "
        f"{px.stats.to_host.frames_dropped}/{px.stats.to_host.frames_in}, "
        f"{px.stats.to_host.flipped}\n"
        f"  {n} segments ({rep.duration_s:.2f} s of motion): sent in {rep.wall_s:.2f} s host "
        f"time, motion took {motion_s:.2f} s emulated; resends {rep.resends}, timeouts "
        f"{rep.timeouts}, NAKs {rep.naks}, link quality {rep.link_quality:.0%}, silence holds "
        f"{rep.silence_holds}, longest ack wait {rep.longest_ack_wait_s * 1000:.0f} ms\n"
        f"  tracking {tr.rms_deg:.3f} deg RMS, max {tr.max_abs_deg:.2f} deg, lag "
        f"{tr.lag_s * 1000:.0f} ms; board duplicates {st.duplicates - before.duplicates}, "
        f"bad frames {st.bad_crc - before.bad_crc}"
    )
    assert px.stats.to_board.frames_dropped > 0 and px.stats.to_host.frames_dropped > 0
    # exactly once, in order: the board queued and ran each of the n segments one time, and the
    # ids it accepted are 1..n in that order
    assert st.segments_queued - before.segments_queued == n
    assert st.segments_executed - before.segments_executed == n
    assert ids == list(range(1, n + 1))
    assert st.segment_id == rep.last_id == n and st.state_name == "IDLE"
    assert np.allclose(frames.angles_deg()[-1], q7(q)[-1], atol=0.2)


# -- restarts ------------------------------------------------------------------------------------


def test_a_restart_whose_boot_hello_is_lost_is_reported_as_a_restart(firmware_image):
    t, q = ramp_trajectory(3.0, 0.2)
    with Rig("sim") as rig, FaultProxy(rig.port, seed=1) as px:
        board = rig.connect(px.port)
        try:
            board.arm(q[0], GRIP)
            board.stream(t, q, GRIP, wait=False)
            board.keep_alive(0.3)
            px.set_faults(to_host=Faults(drop_types=frozenset({HELLO})))
            rig.reset(board)
            since = rig.cycle()
            with pytest.raises(BoardRestarted, match="restarted") as err:
                board.keep_alive(2.0)
            assert err.value.hello is None  # seen without its HELLO
            assert px.stats.to_host.frames_dropped >= 1  # the boot HELLO was there, and lost
            px.set_faults(to_host=Faults())  # SYNC's answer is a HELLO too
            assert board.restarted and not board.armed
            with pytest.raises(BoardError, match="re-arm"):
                board.stream(t, q, GRIP)
            st = board.status()
            assert st.state_name == "DISARMED" and st.segments_queued == 0
            rig.uno.run_for(0.2)
            assert measure.pulse_count(rig.uno, since=since) == 0  # nothing moved
            board.arm(q[0], GRIP)
            rep = board.stream(t[:4], q[:4], GRIP)
            assert board.status().segments_executed == rep.segments == 3
        finally:
            board.close()


def test_a_restart_while_disarmed_with_its_hello_lost_is_seen_by_the_uptime(firmware_image):
    with Rig("sim") as rig, FaultProxy(rig.port, seed=2) as px:
        board = rig.connect(px.port)
        try:
            rig.uno.run_for(0.3)
            board.status()  # the host now knows an uptime
            px.set_faults(to_host=Faults(drop_types=frozenset({HELLO})))
            rig.reset(board)
            rig.uno.run_for(0.05)
            with pytest.raises(BoardRestarted, match="restarted"):
                for _ in range(20):
                    board.status()
            assert board.status().state_name == "DISARMED"  # and the link works again
        finally:
            board.close()


# -- stop means stop -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143), (signal.SIGHUP, 129)]
)
def test_a_signal_during_esaco_hil_stream_sends_stop_within_5_ms(firmware_image, sig, code):
    with SimulatedUno.with_firmware() as uno:
        cmd = [sys.executable, "-m", "esaco_tui.cli", "hil", "stream", "--port", uno.port]
        cmd += ["--scene", os.path.join(REPO, "scenarios", "paper-3-obstacles.toml")]  # a pty
        proc = subprocess.Popen(
            [*cmd, "--duration", "8"], cwd=REPO, stderr=subprocess.PIPE, text=True
        )
        try:
            line = ""
            deadline = time.monotonic() + 60
            while "MOVING" not in line and time.monotonic() < deadline:
                line = proc.stderr.readline()
                assert line, "esaco hil stream ended before moving"
            assert "MOVING" in line
            raise_thread_priority()  # this thread's own delays count in the latency below
            signalled = uno.cycle()  # before the signal: the latency below is an upper bound
            proc.send_signal(sig)
            err = proc.stderr.read()
            rc = proc.wait(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
        stops = measure.stop_byte_cycles(uno, signalled)
        rx = uno.sync_events().rx
        frames = measure.servo_frames(uno, since=signalled - 10 * measure.FRAME_CYCLES)
    print(f"\n{err.strip().splitlines()[-1]}")
    assert rc == code
    assert "STOP sent; board STOPPED (STOP_BYTE)" in err and "Traceback" not in err
    assert stops, "no STOP byte reached the chip"
    # From the handler's write to the chip the STOP waits only for the bytes ahead of it on
    # the way (the handler writes it first thing); the byte log counts every byte the chip took
    # after the signal and before the STOP, an upper bound on those, at 640 cycles each.
    ahead = sum(1 for c, b in rx if signalled <= c < stops[0])
    wire = (ahead * BYTE_CYCLES + SLICE_CYCLES) / F_CPU_HZ
    print(
        f"signal handled -> STOP at the chip: behind at most {ahead} bytes = {wire * 1e3:.2f} ms;"
        f" {(stops[0] - signalled) / F_CPU_HZ * 1e3:.2f} ms (emulated) after the test's signal"
    )
    assert wire <= 0.005
    frozen = measure.freeze_latency_s(frames, stops[0])
    assert frozen is not None and frozen <= 0.005  # no new width after the next frame


def test_stop_behind_a_full_send_queue_reaches_the_chip_within_5_ms(sim_rig, board):
    uno = sim_rig.uno
    t, q = ramp_trajectory(3.0, 0.2)
    board.arm(q[0], GRIP)
    link = board.link
    before = len(uno.sync_events().rx)
    segs = [
        p.Segment(k + 1, 200, tuple(int(round(v * 10)) for v in q7(q)[k + 1])) for k in range(8)
    ]
    # the emulator's clock first (a control round trip), so nothing but the queueing lies
    # between it and the STOP: the latency below is an upper bound
    written_at = uno.cycle()
    # a full window of the largest frame, all queued at once: 8 x 28 bytes, 9 ms at wire speed
    for seg in segs:
        link.send(seg)
    with link._cv:
        unwritten = len(link._unacked) - link._send_from
    link.send_stop()
    uno.run_for(0.05)
    ev = uno.sync_events()
    stop = next(c for c, b in ev.rx[before:] if b == p.STOP_BYTE and c >= written_at)
    # the bytes the chip took between the clock read and the STOP: an upper bound on what was
    # ahead of it on the way when it was written (the queue's own 200 B would be 8 ms)
    ahead = sum(1 for c, b in ev.rx[before:] if written_at <= c < stop)
    queued = 8 * len(p.encode(0, p.Segment(1, 200, (0,) * 7)))
    wire = (ahead * BYTE_CYCLES + SLICE_CYCLES) / F_CPU_HZ
    print(
        f"\nSTOP behind {unwritten} unwritten of 8 queued SEGMENTs (~{queued} B, "
        f"{queued / 25:.1f} ms of wire): behind at most {ahead} bytes on the way = "
        f"{wire * 1e3:.2f} ms; at the chip {(stop - written_at) / F_CPU_HZ * 1e3:.2f} ms "
        "(emulated) after the clock read before the queueing"
    )
    assert unwritten >= 4  # the queue really was behind the port
    assert wire <= 0.005
    board.link.sync()
    assert board.status().state_name == "STOPPED"


# -- ARM within the limits, SYNC's length --------------------------------------------------------


def test_arm_from_a_far_pose_ramps_within_every_speed_limit(sim_rig, board):
    uno = sim_rig.uno
    far = np.array([150.0, 100.0, -100.0, 170.0, -110.0, 340.0])
    board.arm(np.zeros(6), GRIP)
    since = uno.cycle()
    board.arm(far, 80.0)  # the board knows its pose: it ramps, and arm() waits for IDLE
    st = board.status()
    assert st.state_name == "IDLE" and st.segments_executed == 0  # the ramp is no segment
    uno.run_for(0.05)  # the last widths go out at the next 20 ms servo frame, after the IDLE
    frames = measure.servo_frames(uno, since=since)
    ang = frames.angles_deg()
    step = np.abs(np.diff(ang, axis=0)).max(axis=0)  # the largest change in one 20 ms frame
    vmax = np.array([j.max_speed_deg_s for j in p.load_limits()])
    # What a measured change of width can carry beyond the commanded one: each width is rounded
    # to Timer1's 0.5 us tick (0.25 us each way) and its edges deviate by up to 0.5 us from the
    # aligned compare (hil.measure), in both frames of a difference: 2 * (0.25 + 0.5) = 1.5 us.
    # (1.0 us, the edge jitter alone, failed about 1 run in 10: q6 changed by up to 1.3 us more
    # than its limit allows in one frame.)
    tol = 1.5 / np.array([j.us_per_deg for j in p.load_limits()])
    window = np.abs(ang[5:] - ang[:-5]).max(axis=0)  # over 100 ms the same error is 5x smaller
    print(
        "\nlargest change per 20 ms frame, deg: "
        + ", ".join(f"{s:.2f}/{v * 0.02:.2f}" for s, v in zip(step, vmax, strict=True))
        + "; per 100 ms: "
        + ", ".join(f"{s:.2f}/{v * 0.1:.2f}" for s, v in zip(window, vmax, strict=True))
    )
    assert np.all(step <= vmax * 0.02 + tol)
    assert np.all(window <= vmax * 0.1 + tol)
    assert np.allclose(ang[-1], [*far, 80.0], atol=0.3)
    # a jump would be one frame; the ramp takes as long as the slowest joint needs (q1, q6)
    moving = np.any(np.abs(np.diff(ang, axis=0)) > tol, axis=1).sum()
    assert moving >= int(max(np.abs([*far, 35.0]) / vmax) / 0.02) - 2


def test_sync_with_a_payload_is_refused_bad_length_and_changes_nothing(board):
    board.arm(np.zeros(6), GRIP)
    before = board.status()
    wire = p.encode(
        before.expected_seq, p.Malformed(p.CODES.frame["SYNC"], b"\x01\x02\x03\x04\x05")
    )
    board.link.write_raw(wire)
    st = board.status()  # the link still agrees with the board: nothing to resync
    assert st.error_name == "BAD_LENGTH" and st.rejected == before.rejected + 1
    assert st.state_name == "IDLE" and board.link.stats.resyncs == 0
    with pytest.raises(Rejected, match="OUT_OF_LIMIT"):  # refusals still go to their own call
        bad = np.zeros((2, 6))
        bad[1, 1] = 121.0
        board.stream([0.0, 5.0], bad, GRIP, check=False)
    assert board.status().error_name == "OUT_OF_LIMIT"
