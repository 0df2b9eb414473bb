"""The HIL conformance suite: the real firmware image in the simulated Uno (always) and a real board
(with --hil-port). Timing is taken from the emulator's cycle counter, never from host wall time;
checks that need the pins run only on `sim`."""

from __future__ import annotations

import random
import subprocess
import sys
import threading

import numpy as np
import pytest

from hil import measure
from hil import protocol as p
from hil.board import BoardError, ramp_trajectory, resample, synthetic_trajectory
from hil.link import BoardRestarted, Rejected
from hil.proxy import FaultProxy, Faults
from hil.sim import F_CPU_HZ

pytestmark = pytest.mark.hil

HOME = np.zeros(6)
GRIP = 45.0


def q7(q, grip=GRIP):
    return np.column_stack([q, np.full(len(q), grip)])


def first_segment_cycle(uno, since, segment_id=None):
    for cycle, frame in measure.rx_frames(uno, since):
        if isinstance(frame.message, p.Segment) and (
            segment_id is None or frame.message.segment_id == segment_id
        ):
            return cycle
    raise AssertionError("no SEGMENT reached the chip")


# -- boot ---------------------------------------------------------------------------------------


def test_board_says_hello_on_open_with_its_version_limits_and_queue(rig, board):
    h = board.hello
    assert (h.version, h.n_joints, h.reason) == (1, 7, 0)
    assert h.limits_crc == p.limits_crc(p.load_limits())
    assert h.queue_depth == 16 and h.rx_window == 8
    if rig.is_sim:
        assert h.reset_cause & p.CODES.reset["EXTRF"]  # the emulated DTR reset on open


def test_board_boots_disarmed_and_emits_no_servo_pulse(rig, board):
    since = rig.cycle()
    assert board.status().state_name == "DISARMED"
    if rig.is_sim:
        rig.uno.run_for(0.3)
        assert measure.pulse_count(rig.uno, since=since) == 0
        board.arm(HOME, GRIP)
        rig.uno.run_for(0.1)
        assert measure.pulse_count(rig.uno, since=since) >= 7 * 4


# -- streaming ----------------------------------------------------------------------------------


def test_streamed_trajectory_is_followed_within_half_a_degree_rms_and_20_ms(rig, board):
    t, q = synthetic_trajectory(4.0, 0.04, amplitude_deg=30.0, seed=1)
    board.arm(HOME, GRIP)
    since = rig.cycle()
    before = board.status()
    rep = board.stream(t, q, GRIP)
    st = board.status()
    assert st.segments_executed - before.segments_executed == rep.segments == len(t) - 1
    assert st.state_name == "IDLE" and st.segment_id == rep.last_id
    if rig.is_sim:
        # the last widths go out at the next 20 ms servo frames, after the board reports IDLE
        rig.uno.run_for(0.15)
        frames = measure.servo_frames(rig.uno, since=since)
        tr = measure.tracking_error(frames, first_segment_cycle(rig.uno, since), t, q7(q))
        print(
            f"tracking: {tr.rms_deg:.3f} deg RMS, max {tr.max_abs_deg:.3f} deg, "
            f"lag {tr.lag_s * 1000:.0f} ms over {tr.frames} servo frames"
        )
        assert tr.rms_deg <= 0.5
        assert tr.lag_s <= 0.020
        # and the final pose is the trajectory's last sample, to the pulse resolution
        last = frames.angles_deg()[-1]
        assert np.allclose(last, q7(q)[-1], atol=0.2)


def test_the_planned_trajectory_of_the_paper_scene_is_followed_within_half_a_degree_and_20_ms(
    rig, board, paper_plan
):
    t_plan, q_plan = paper_plan
    factor = 1.0  # timed at the board's limits by the pipeline: never slowed here
    t, q = resample(t_plan, q_plan, 0.02)  # one segment per servo frame
    board.arm(q[0], GRIP)
    since = rig.cycle()
    rep = board.stream(t, q, GRIP)
    st = board.status()
    assert st.segments_executed >= rep.segments and st.state_name == "IDLE"
    if rig.is_sim:
        frames = measure.servo_frames(rig.uno, since=since)
        # against the plan itself (every sample of it), not the resampled segments
        start = first_segment_cycle(rig.uno, since)
        tr = measure.tracking_error(frames, start, t_plan, q7(q_plan))
        print(
            f"paper scene: {len(t_plan)} planned samples, {rep.segments} segments over "
            f"{t[-1]:.2f} s (slowed x{factor:.3f}): "
            f"{tr.rms_deg:.3f} deg RMS, max {tr.max_abs_deg:.3f} deg, lag {tr.lag_s * 1000:.0f} ms"
        )
        assert tr.rms_deg <= 0.5
        assert tr.lag_s <= 0.020


def test_a_trajectory_that_breaks_a_limit_is_refused_on_the_host_before_sending(board):
    board.arm(HOME, GRIP)
    t = np.array([0.0, 0.1])
    q = np.zeros((2, 6))
    q[1, 0] = 100.0  # 1000 deg/s on q1
    with pytest.raises(BoardError, match="q1 needs 1000 deg/s"):
        board.stream(t, q, GRIP)
    assert board.status().segments_queued == 0


def test_an_out_of_limit_segment_is_refused_with_its_code_and_nothing_moves(rig, board):
    board.arm(HOME, GRIP)
    since = rig.cycle()
    q = np.zeros((2, 6))
    q[1, 1] = 121.0  # q2 max is 120
    with pytest.raises(Rejected) as err:
        board.stream([0.0, 5.0], q, GRIP, check=False)
    assert err.value.code == "OUT_OF_LIMIT" and err.value.reject.detail == 1
    q[1, 1] = 0.0
    q[1, 4] = 60.0  # q5 at 600 deg/s, its limit is 180
    with pytest.raises(Rejected) as err:
        board.stream([0.0, 0.1], q, GRIP, check=False)
    assert err.value.code == "OVER_SPEED" and err.value.reject.detail == 4
    st = board.status()
    assert st.segments_queued == 0 and st.q_ddeg == (0, 0, 0, 0, 0, 0, 450)
    assert st.error_name == "OVER_SPEED" and st.rejected == 2
    if rig.is_sim:
        rig.uno.run_for(0.2)
        frames = measure.servo_frames(rig.uno, since=since)
        assert len(frames.start) >= 10
        assert measure.widths_constant(frames)  # not one pulse changed beyond ISR jitter


def test_a_thousand_corrupted_frames_change_no_servo_pulse(rig, board):
    board.arm(HOME, GRIP)
    since = rig.cycle()
    before = board.status()
    rng = random.Random(4)
    junk = bytearray()
    made = 0
    while made < 1000:
        target = tuple(rng.randrange(-400, 400) for _ in range(6)) + (450,)
        wire = bytearray(p.encode(rng.randrange(256), p.Segment(made + 1, 500, target)))
        for _ in range(rng.randint(1, 3)):  # flips, drops and inserts inside the frame
            pos = rng.randrange(1, len(wire) - 1)
            how = rng.random()
            if how < 0.6:
                wire[pos] ^= 1 << rng.randrange(8)
            elif how < 0.8:
                del wire[pos]
            else:
                wire.insert(pos, rng.choice([b for b in range(256) if b not in p.ESCAPED]))
        if p.STOP_BYTE in wire:
            continue  # a STOP byte would (rightly) stop the board: not a corrupted frame
        if any(isinstance(f, p.Frame) for f in p.FrameDecoder().feed(bytes(wire))):
            continue  # the mutation happened to leave a valid frame
        junk += wire
        made += 1
    board.link.write_raw(bytes(junk))
    board.link.sync(timeout_s=15)  # 30 kB at wire speed first; then seq numbers agree again
    st = board.status()
    assert st.bad_crc - before.bad_crc >= 900  # several mutations may merge into one bad frame
    assert st.segments_queued == before.segments_queued
    assert st.q_ddeg == before.q_ddeg and st.state_name == "IDLE"
    if rig.is_sim:
        frames = measure.servo_frames(rig.uno, since=since)
        assert len(frames.start) >= 25
        print(f"largest width deviation at rest: {measure.jitter_us(frames):.3f} us")
        assert measure.widths_constant(frames)


def test_through_the_proxy_500_segments_run_exactly_once_in_order_without_stalling(rig):
    # 40 ms segments; q1 moves at a steady 40 deg/s (a triangle wave), so any stall shows in
    # its pulse width, and every segment's target differs from the one before
    n = 500
    t = np.arange(n + 1) * 0.04
    tri = 2 * np.abs(((t / 8.0) % 1.0) - 0.5)  # 0..1, period 8 s
    q = np.zeros((n + 1, 6))
    q[:, 0] = 160.0 * (0.5 - tri)  # -80..80 deg at 40 deg/s: 4.4 us of pulse width a frame
    q[:, 2] = 20.0 * np.sin(2 * np.pi * t / 5.0)
    faults = Faults(drop=0.01, flip=0.001)
    with FaultProxy(rig.port, seed=11, to_board=faults, to_host=faults) as proxy:
        board = rig.connect(proxy.port)
        try:
            board.arm(q[0], GRIP)
            since = rig.cycle()
            before = board.status()
            rep = board.stream(t, q, GRIP, timeout_s=60)
            st = board.status()
        finally:
            board.close()
    print(f"proxy: to board {proxy.stats.to_board}, to host {proxy.stats.to_host}")
    print(
        f"link: {rep}; board: executed {st.segments_executed}, queued {st.segments_queued}, "
        f"duplicates {st.duplicates}, bad frames {st.bad_crc}, naks {st.naks}"
    )
    assert proxy.stats.to_board.dropped > 50 and proxy.stats.to_host.dropped > 5
    assert st.segments_queued - before.segments_queued == n
    assert st.segments_executed - before.segments_executed == n
    assert st.segment_id == rep.last_id == n
    assert st.state_name == "IDLE" and st.error_name != "TIMEOUT_HOLD"
    assert rep.silence_holds == 0  # the board never held for want of a frame
    if rig.is_sim:
        start = first_segment_cycle(rig.uno, since, segment_id=1)
        frames = measure.servo_frames(rig.uno, since=since)
        tr = measure.tracking_error(frames, start, t, q7(q))
        moving = measure.ServoFrames(
            frames.start[
                (frames.start >= start + 2 * measure.FRAME_CYCLES)
                & (frames.start < start + int(t[-1] * F_CPU_HZ))
            ],
            frames.width_us[
                (frames.start >= start + 2 * measure.FRAME_CYCLES)
                & (frames.start < start + int(t[-1] * F_CPU_HZ))
            ],
        )
        stall = measure.longest_constant_run_s(moving, 0)
        silence, _ = measure.longest_host_silence_s(rig.uno, start)
        print(
            f"tracking through the proxy {tr.rms_deg:.3f} deg RMS, lag {tr.lag_s * 1000:.0f} ms;"
            f" longest stall of q1 {stall * 1000:.0f} ms; longest the chip went without a good"
            f" frame {silence * 1000:.0f} ms"
        )
        # in order and once each: the pulses follow the trajectory as sent
        assert tr.rms_deg <= 0.5 and tr.lag_s <= 0.020
        assert stall < 0.250


# -- stopping and holding -----------------------------------------------------------------------


def assert_moving_before(frames, cycle):
    """The pulses were changing by several microseconds a frame up to `cycle`."""
    before = frames.width_us[(frames.start < cycle)][-5:]
    assert len(before) == 5
    assert np.ptp(before[:, 0]) > 4 * measure.JITTER_US


def test_stop_byte_freezes_the_pulses_within_5_ms_with_the_receive_buffer_full(rig, board):
    t, q = ramp_trajectory(3.0, 0.2)  # 15 segments: all queued at once, then a steady ramp
    board.arm(q[0], GRIP)
    since = rig.cycle()
    board.stream(t, q, GRIP, wait=False)
    board.keep_alive(0.8)
    before = board.status()
    assert before.state_name == "MOVING"
    # Fill the receive ring at wire speed: each STATUS_REQ asks for ~60 bytes of answer, so the
    # transmit ring fills, the main loop waits on it, and received bytes pile up behind it.
    seq0 = board.link.next_seq
    flood = b"".join(p.encode((seq0 + i) % 256, p.StatusReq()) for i in range(120))
    board.link.write_raw(flood + bytes([p.STOP_BYTE]) * 3)
    if rig.is_sim:
        rig.uno.run_for(0.3)
    board.link.sync()
    st = board.status()
    assert st.state_name == "STOPPED" and st.flags & 2  # STOP latched
    assert st.error_name == "STOP_BYTE"  # kept while STOPPED, whatever damage followed
    assert st.rx_overruns > before.rx_overruns  # the ring was full while STOP came in
    if rig.is_sim:
        stop = measure.stop_byte_cycles(rig.uno, since)[0]
        frames = measure.servo_frames(rig.uno, since=since)
        lat = measure.freeze_latency_s(frames, stop)
        nxt = measure.first_frame_after_s(frames, stop)
        print(
            f"STOP byte at cycle {stop}: frozen widths from {lat * 1e3:+.2f} ms (the next servo "
            f"frame, {nxt * 1e3:.2f} ms after the byte, already repeats the last widths)"
        )
        assert lat is not None and lat <= 0.005
        assert_moving_before(frames, stop)
    # STOP latches: nothing moves until an explicit ARM
    with pytest.raises(BoardError, match="not armed"):
        board.stream(t, q, GRIP)
    board.arm(HOME, GRIP)
    assert board.status().state_name == "IDLE"


@pytest.mark.parametrize("offset_cycles", [-2400, 1000])
def test_stop_byte_latency_to_the_cycle(sim_rig, board, offset_cycles):
    """The STOP byte injected into the UART at a chosen cycle next to a servo frame start: 2,400
    cycles (150 us) before it, that frame already repeats the last widths; 1,000 cycles after it,
    that frame still has its new widths and the next one is frozen. So no new width is loaded
    later than 150 us after the byte reaches the chip (704 cycles of it are the byte's own time
    in simavr's UART), and the measurement can tell a frame late."""
    uno = sim_rig.uno
    t, q = ramp_trajectory(3.0, 0.2)
    board.arm(q[0], GRIP)
    since = uno.cycle()
    board.stream(t, q, GRIP, wait=False)
    board.keep_alive(0.4)
    last = measure.servo_frames(uno, since=since).start[-1]
    ahead = uno.cycle() + int(0.15 * F_CPU_HZ) - last
    target = last + (ahead // measure.FRAME_CYCLES + 1) * measure.FRAME_CYCLES
    uno.inject(target + offset_cycles, bytes([p.STOP_BYTE]))
    board.keep_alive(0.4)
    assert board.status().error_name == "STOP_BYTE"
    stop = measure.stop_byte_cycles(uno, since)[0]
    assert abs(stop - (target + offset_cycles)) <= 8  # a timer fires on an instruction boundary
    frames = measure.servo_frames(uno, since=since)
    n = int(np.argmin(np.abs(frames.start - target)))
    assert abs(int(frames.start[n]) - target) < 500  # the predicted frame start
    w, tol = frames.width_us, measure.JITTER_US
    first_frozen = n if offset_cycles < 0 else n + 1
    assert np.abs(w[first_frozen - 1] - w[first_frozen:]).max() <= tol  # frozen from here on
    assert np.abs(w[first_frozen - 1] - w[first_frozen - 2]).max() > tol  # moving up to it
    print(
        f"STOP byte {offset_cycles:+d} cycles from a servo frame start: frozen from the frame "
        f"starting {(int(frames.start[first_frozen]) - stop) / F_CPU_HZ * 1e3:+.3f} ms after it"
    )


def test_host_silence_means_hold_within_300_ms(rig, board):
    t, q = ramp_trajectory(3.0, 0.2)
    board.arm(q[0], GRIP)
    since = rig.cycle()
    board.stream(t, q, GRIP, wait=False)
    sent = rig.cycle()
    if rig.is_sim:
        rig.uno.run_for(0.6)
    else:
        threading.Event().wait(0.6)
    st = board.status()
    assert st.state_name == "HOLD" and st.error_name == "TIMEOUT_HOLD"
    if rig.is_sim:
        last = max(c for c, _ in rig.uno.events().rx if c <= sent)
        frames = measure.servo_frames(rig.uno, since=since, until=last + int(0.55 * F_CPU_HZ))
        lat = measure.freeze_latency_s(frames, last)
        print(f"hold: pulses frozen {lat * 1000:.0f} ms after the last byte from the host")
        assert lat is not None and 0.2 <= lat <= 0.300
        assert_moving_before(frames, last + int(lat * F_CPU_HZ))
    board.resume()
    board.wait_idle()
    assert board.status().segments_executed == len(t) - 1


def test_hold_pauses_and_resume_continues(rig, board):
    t, q = ramp_trajectory(2.0, 0.2)
    board.arm(q[0], GRIP)
    board.stream(t, q, GRIP, wait=False)
    board.keep_alive(0.3)
    board.hold()
    a = board.keep_alive(0.3)
    b = board.status()
    assert a.state_name == b.state_name == "HOLD" and a.q_ddeg == b.q_ddeg
    board.resume()
    board.wait_idle()
    assert board.status().segments_executed == len(t) - 1


def test_a_reset_in_mid_run_is_detected_and_nothing_moves_until_rearmed(rig, board):
    t, q = ramp_trajectory(3.0, 0.2)
    board.arm(q[0], GRIP)
    board.stream(t, q, GRIP, wait=False)
    board.keep_alive(0.4)
    rig.reset(board)
    with pytest.raises(BoardRestarted, match="restarted"):
        board.keep_alive(2.0)
    assert board.restarted and not board.armed
    since = rig.cycle()
    with pytest.raises(BoardError, match="re-arm"):
        board.stream(t, q, GRIP)
    with pytest.raises(BoardError, match="re-arm"):
        board.resume()
    st = board.status()
    assert st.state_name == "DISARMED" and st.segments_queued == 0
    if rig.is_sim:
        rig.uno.run_for(0.3)
        assert measure.pulse_count(rig.uno, since=since) == 0
    board.arm(q[0], GRIP)
    rep = board.stream(t[:4], q[:4], GRIP)
    assert board.status().segments_executed == rep.segments == 3


# -- the key and display modules (emulator only: the buttons and LCD are simavr parts) -----------


def test_the_stop_button_freezes_the_pulses_like_the_stop_byte(sim_rig, board):
    uno = sim_rig.uno
    t, q = ramp_trajectory(3.0, 0.2)
    board.arm(q[0], GRIP)
    since = uno.cycle()
    board.stream(t, q, GRIP, wait=False)
    board.keep_alive(0.8)
    pressed = uno.press("stop")
    uno.run_for(0.05)
    uno.release("stop")
    uno.run_for(0.2)
    st = board.status()
    assert st.state_name == "STOPPED" and st.error_name == "STOP_BUTTON"
    frames = measure.servo_frames(uno, since=since)
    lat = measure.freeze_latency_s(frames, pressed)
    print(f"STOP button: frozen widths from {lat * 1e3:+.2f} ms after the press")
    assert lat is not None and lat <= 0.005
    assert_moving_before(frames, pressed)
    # ARM is refused while the STOP button is held; the ARM button re-arms where the arm stands
    uno.press("stop")
    uno.run_for(0.05)
    with pytest.raises(Rejected, match="STOPPED_LATCHED"):
        board.arm(q[0], GRIP)
    uno.release("stop")
    uno.run_for(0.05)
    uno.press("arm")
    uno.run_for(0.1)
    uno.release("arm")
    uno.run_for(0.1)
    assert board.status().state_name == "IDLE"


def _lcd_expect(st: p.Status) -> tuple[str, str]:
    state = p.CODES.lcd[("state", st.state)]
    err = p.CODES.lcd[("error", st.last_error)]
    return (f"{state:<8}{st.segments_executed:>8}", f"E{st.last_error:02d} {err}"[:16].ljust(16))


def test_the_lcd_shows_the_state_the_board_reports(sim_rig, board):
    uno = sim_rig.uno

    def shown():
        uno.run_for(0.15)  # the display is refreshed from the main loop
        return uno.lcd()

    st = board.status()
    assert shown() == _lcd_expect(st)
    assert shown()[0].startswith("DISARMED")
    board.arm(HOME, GRIP)
    t, q = synthetic_trajectory(0.8, 0.04, amplitude_deg=10.0)
    board.stream(t, q, GRIP)
    st = board.status()
    assert st.state_name == "IDLE"
    assert shown() == _lcd_expect(st)
    bad = np.zeros((2, 6))
    bad[1, 1] = 121.0
    with pytest.raises(Rejected):
        board.stream([0.0, 5.0], bad, GRIP, check=False)
    st = board.status()
    assert shown() == _lcd_expect(st)
    assert shown()[1] == "E07 OUT_OF_LIMIT"


# -- the command line ---------------------------------------------------------------------------


def test_esaco_hil_selftest_on_sim_passes_and_prints_a_summary(firmware_image):
    r = subprocess.run(
        [sys.executable, "-m", "esaco_tui.cli", "hil", "selftest", "--port", "sim"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    print(r.stdout)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "PASS: 7/7 checks passed" in r.stdout
    assert "FAIL" not in r.stdout


def test_esaco_hil_on_a_port_that_does_not_exist_is_one_clear_line():
    r = subprocess.run(
        [sys.executable, "-m", "esaco_tui.cli", "hil", "hello", "--port", "/dev/ttyNOPE9"],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert r.returncode == 1
    assert r.stderr.count("\n") == 1 and "cannot open /dev/ttyNOPE9" in r.stderr
    assert "Traceback" not in r.stderr


def test_esaco_hil_selftest_on_a_missing_port_fails_with_a_summary():
    r = subprocess.run(
        [sys.executable, "-m", "esaco_tui.cli", "hil", "selftest", "--port", "/dev/ttyNOPE9"],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert r.returncode == 1
    assert "FAIL  hello on open" in r.stdout and "FAIL: 0/1 checks passed" in r.stdout
    assert "Traceback" not in r.stdout + r.stderr
