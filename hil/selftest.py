"""`esaco hil selftest`: the core conformance checks, from the command line, on `sim` or a port.

Each check connects afresh (a real Uno resets on open) and returns a one-line result; pulse
measurements are made only where the emulator can see the pins."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hil import measure
from hil import protocol as p
from hil.board import BoardError, ramp_trajectory, synthetic_trajectory
from hil.link import BoardRestarted, LinkError, Rejected
from hil.rig import Rig
from hil.sim import F_CPU_HZ, SimError

HOME = np.zeros(6)


@dataclass(frozen=True)
class CheckResult:
    name: str
    passed: bool
    detail: str


class CheckFailed(AssertionError):
    pass


def _require(cond: bool, message: str) -> None:
    if not cond:
        raise CheckFailed(message)


def check_hello(rig: Rig) -> str:
    with rig.connect() as b:
        h = b.hello
        _require(h.version == 1, f"protocol version {h.version}")
        _require(h.n_joints == 7, f"{h.n_joints} joints")
        return (
            f"protocol {h.version}, build {h.build_id:08x}, queue {h.queue_depth}, "
            f"window {h.rx_window}, limits crc {h.limits_crc:04x} matches"
        )


def check_boots_disarmed(rig: Rig) -> str:
    with rig.connect() as b:
        since = rig.cycle()
        st = b.status()
        _require(st.state_name == "DISARMED", f"state {st.state_name} after boot")
        if rig.uno:
            rig.uno.run_for(0.2)
            n = measure.pulse_count(rig.uno, since=since)
            _require(n == 0, f"{n} servo pulses before arming")
            return "DISARMED, no servo pulse in 200 ms"
        return "DISARMED"


def check_stream(rig: Rig) -> str:
    t, q = synthetic_trajectory(2.0, 0.04, amplitude_deg=25.0)
    with rig.connect() as b:
        b.arm(HOME, 45.0)
        since = rig.cycle()
        before = b.status()
        rep = b.stream(t, q, 45.0)
        st = b.status()
        n = st.segments_executed - before.segments_executed
        _require(n == rep.segments, f"{n} segments executed of {rep.segments}")
        detail = f"{rep.segments} segments executed"
        if rig.uno:
            first = next(
                c for c, f in measure.rx_frames(rig.uno, since) if isinstance(f.message, p.Segment)
            )
            frames = measure.servo_frames(rig.uno, since=since)
            q7 = np.column_stack([q, np.full(len(q), 45.0)])
            tr = measure.tracking_error(frames, first, t, q7)
            _require(tr.rms_deg <= 0.5, f"tracking error {tr.rms_deg:.3f} deg RMS")
            _require(tr.lag_s <= 0.020, f"lag {tr.lag_s * 1000:.0f} ms")
            detail += (
                f"; pulses follow it within {tr.rms_deg:.3f} deg RMS, lag {tr.lag_s * 1000:.0f} ms"
            )
        return detail


def check_out_of_limit(rig: Rig) -> str:
    with rig.connect() as b:
        b.arm(HOME, 45.0)
        since = rig.cycle()
        before = b.status()
        bad = np.zeros((2, 6))
        bad[1, 1] = 121.0  # q2's limit is 120 deg
        try:
            b.stream([0.0, 5.0], bad, 45.0, check=False)
        except Rejected as e:
            _require(e.code == "OUT_OF_LIMIT", f"refused with {e.code}")
            _require(e.reject.detail == 1, f"refused for joint index {e.reject.detail}")
        else:
            raise CheckFailed("the board accepted a segment outside q2's limit")
        st = b.status()
        _require(st.segments_queued == before.segments_queued, "the segment was queued")
        _require(st.q_ddeg == before.q_ddeg, "the commanded angles moved")
        if rig.uno:
            rig.uno.run_for(0.1)
            frames = measure.servo_frames(rig.uno, since=since)
            _require(measure.widths_constant(frames), "a pulse width changed")
        return "refused with OUT_OF_LIMIT for q2, nothing queued, no motion"


def check_silence_holds(rig: Rig) -> str:
    t, q = ramp_trajectory(3.0, 0.2)  # 15 segments: all fit in the queue at once
    with rig.connect() as b:
        b.arm(q[0], 45.0)
        since = rig.cycle()
        b.stream(t, q, 45.0, wait=False)
        sent = rig.cycle()
        # now the host says nothing at all
        if rig.uno:
            rig.uno.run_for(0.6)
        else:
            time.sleep(0.6)
        st = b.status()
        _require(st.state_name == "HOLD", f"state {st.state_name} after 600 ms of silence")
        _require(st.error_name == "TIMEOUT_HOLD", f"last error {st.error_name}")
        if rig.uno:
            last = max(c for c, _ in rig.uno.events().rx if c <= sent)
            frames = measure.servo_frames(rig.uno, since=since, until=last + int(0.55 * F_CPU_HZ))
            lat = measure.freeze_latency_s(frames, last)
            _require(lat is not None and lat <= 0.300, f"held {lat} s after the last byte")
            return f"HOLD (TIMEOUT_HOLD), pulses frozen {lat * 1000:.0f} ms after the last byte"
        return "HOLD (TIMEOUT_HOLD)"


def check_stop_byte(rig: Rig) -> str:
    t, q = ramp_trajectory(3.0, 0.2)  # 15 segments: all fit in the queue at once
    with rig.connect() as b:
        b.arm(q[0], 45.0)
        since = rig.cycle()
        b.stream(t, q, 45.0, wait=False)
        b.keep_alive(0.5)
        b.stop()
        if rig.uno:
            rig.uno.run_for(0.3)
        st = b.status()
        _require(st.state_name == "STOPPED", f"state {st.state_name} after STOP")
        _require(st.error_name == "STOP_BYTE", f"last error {st.error_name}")
        if rig.uno:
            stop = measure.stop_byte_cycles(rig.uno, since)[0]
            frames = measure.servo_frames(rig.uno, since=since)
            lat = measure.freeze_latency_s(frames, stop)
            _require(lat is not None and lat <= 0.005, f"pulses frozen {lat} s after STOP")
            nxt = measure.first_frame_after_s(frames, stop)
            return (
                f"STOPPED; the next servo frame, {nxt * 1000:.1f} ms after the byte, "
                "already repeats the last widths"
            )
        return "STOPPED (STOP_BYTE)"


def check_restart_detected(rig: Rig) -> str:
    t, q = ramp_trajectory(3.0, 0.2)
    with rig.connect() as b:
        b.arm(q[0], 45.0)
        b.stream(t, q, 45.0, wait=False)
        b.keep_alive(0.3)
        rig.reset(b)
        deadline = time.monotonic() + 5
        while True:
            try:
                b.status()
            except BoardRestarted:
                break
            _require(time.monotonic() < deadline, "no restart reported within 5 s")
            time.sleep(0.05)
        try:
            b.stream(t, q, 45.0)
        except BoardError:
            pass
        else:
            raise CheckFailed("streaming went on after the restart without re-arming")
        since = rig.cycle()
        st = b.status()
        _require(st.state_name == "DISARMED", f"state {st.state_name} after the restart")
        if rig.uno:
            rig.uno.run_for(0.2)
            n = measure.pulse_count(rig.uno, since=since)
            _require(n == 0, f"{n} pulses after the restart")
        b.arm(HOME, 45.0)
        _require(b.status().state_name == "IDLE", "re-arming did not work")
        return "restart reported, refused to stream, DISARMED with no pulse until re-armed"


CHECKS: list[tuple[str, Callable[[Rig], str]]] = [
    ("hello on open", check_hello),
    ("boots disarmed", check_boots_disarmed),
    ("streams a trajectory", check_stream),
    ("refuses an out-of-limit segment", check_out_of_limit),
    ("holds on host silence", check_silence_holds),
    ("STOP byte freezes the pulses", check_stop_byte),
    ("detects a restart in mid-run", check_restart_detected),
]


def run_selftest(port: str, echo: Callable[[str], None] = print) -> list[CheckResult]:
    results = []
    try:
        rig = Rig(port)
    except (SimError, LinkError, BoardError, OSError) as e:
        echo(f"FAIL  start {port}: {e}")
        return [CheckResult("start", False, str(e))]
    with rig:
        for name, fn in CHECKS:
            start = time.monotonic()
            try:
                detail, ok = fn(rig), True
            except (CheckFailed, LinkError, BoardError, SimError, ValueError) as e:
                detail, ok = str(e) or type(e).__name__, False
            took = time.monotonic() - start
            results.append(CheckResult(name, ok, detail))
            echo(f"{'PASS' if ok else 'FAIL'}  {name:<34} {detail}  ({took:.1f} s)")
            if not ok and fn is check_hello:
                break  # no board to talk to: the other checks cannot say more
    return results
