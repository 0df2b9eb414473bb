"""The board API: connect, arm, stream a joint trajectory, read telemetry, hold/resume, stop.

Angles here are degrees (the firmware's deci-degrees stay inside); a trajectory is plain numpy
arrays: `t_s` (N,) and `q_deg` (N, 6) for the six joints, with the gripper as a separate (N,)
array or a constant. A board that restarts in mid-run is reported (`BoardRestarted`), and every
motion command is refused on the host until `arm` succeeds again.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from hil import protocol as p
from hil.link import BoardRestarted, Link, LinkError, NoCredit, Rejected

LIMITS = p.load_limits()
JOINT_NAMES = tuple(j.name for j in LIMITS)

__all__ = [
    "Board",
    "BoardError",
    "BoardRestarted",
    "LinkError",
    "Rejected",
    "StreamReport",
    "LIMITS",
    "ramp_trajectory",
    "resample",
    "slow_to_limits",
    "synthetic_trajectory",
    "to_ddeg",
    "trajectory_from_plan",
]


class BoardError(RuntimeError):
    """A board command that cannot be carried out; one-line message."""


@dataclass(frozen=True)
class StreamReport:
    segments: int
    first_id: int
    last_id: int
    duration_s: float  # sum of the segment durations
    wall_s: float  # host time from first send to the last acknowledgement
    resends: int
    naks: int
    longest_ack_wait_s: float
    silence_holds: int  # times the board held for host silence (a stalled link) and was resumed


def to_ddeg(q_deg) -> tuple[int, ...]:
    return tuple(int(round(float(v) * 10)) for v in q_deg)


def _joints7(q_deg: np.ndarray, gripper_deg) -> np.ndarray:
    q = np.asarray(q_deg, dtype=float)
    if q.ndim == 1:
        q = q[None, :]
    if q.shape[1] == 7:
        return q
    if q.shape[1] != 6:
        raise BoardError(
            f"joint angles must have 6 (or 7 with the gripper) columns, got {q.shape[1]}"
        )
    g = np.broadcast_to(np.asarray(45.0 if gripper_deg is None else gripper_deg, float), (len(q),))
    return np.column_stack([q, g])


def check_limits(q_ddeg: np.ndarray, dur_ms: np.ndarray, start_ddeg: np.ndarray) -> None:
    """The board's own checks (PROTOCOL.md section 6), on the host, before anything is sent."""
    lo = np.array([round(j.min_deg * 10) for j in LIMITS])
    hi = np.array([round(j.max_deg * 10) for j in LIMITS])
    vmax = np.array([round(j.max_speed_deg_s * 10) for j in LIMITS])
    bad = np.argwhere((q_ddeg < lo) | (q_ddeg > hi))
    if len(bad):
        i, j = bad[0]
        raise BoardError(
            f"sample {i + 1}: {JOINT_NAMES[j]} = {q_ddeg[i, j] / 10:.1f} deg is outside "
            f"[{LIMITS[j].min_deg:g}, {LIMITS[j].max_deg:g}]"
        )
    prev = np.vstack([start_ddeg[None, :], q_ddeg[:-1]])
    # |delta ddeg| / (ms / 1000) <= vmax ddeg/s, in integers as on the board
    fast = np.argwhere(np.abs(q_ddeg - prev) * 1000 > vmax[None, :] * dur_ms[:, None])
    if len(fast):
        i, j = fast[0]
        speed = abs(q_ddeg[i, j] - prev[i, j]) / 10 / (dur_ms[i] / 1000)
        raise BoardError(
            f"segment {i + 1}: {JOINT_NAMES[j]} needs {speed:.0f} deg/s, over its "
            f"{LIMITS[j].max_speed_deg_s:g} deg/s"
        )


def synthetic_trajectory(
    duration_s: float = 4.0, dt_s: float = 0.04, *, amplitude_deg: float = 30.0, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """A smooth trajectory from the home pose (all zero) and back, within every joint and speed
    limit: t_s (N,) and q_deg (N, 6). Until the arm model gives real ones."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration_s + 1e-9, dt_s)
    s = t / duration_s
    envelope = np.sin(np.pi * s) ** 2  # zero position and speed at both ends
    q = np.zeros((len(t), 6))
    for j in range(6):
        lim = LIMITS[j]
        amp = min(amplitude_deg, 0.8 * min(abs(lim.min_deg), lim.max_deg))
        # cap the speed at 60% of the joint's limit
        freq = rng.uniform(0.5, 1.5)
        peak_speed = amp * (2 * np.pi * freq / duration_s + 2 * np.pi / duration_s)
        if peak_speed > 0.6 * lim.max_speed_deg_s:
            amp *= 0.6 * lim.max_speed_deg_s / peak_speed
        q[:, j] = amp * envelope * np.sin(2 * np.pi * freq * s + rng.uniform(0, np.pi))
    return t, q


def resample(t_s, q_deg, dt_s: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
    """The trajectory at a fixed step (the last sample kept), linear in between: what the board
    does between segment ends anyway. 20 ms (one servo frame) by default."""
    t = np.asarray(t_s, dtype=float)
    q = np.asarray(q_deg, dtype=float)
    grid = np.arange(t[0], t[-1], dt_s)
    grid = np.append(grid, t[-1]) if t[-1] - grid[-1] > 1e-9 else grid
    return grid, np.column_stack([np.interp(grid, t, q[:, j]) for j in range(q.shape[1])])


def slow_to_limits(t_s, q_deg, margin: float = 0.95) -> tuple[np.ndarray, float]:
    """Stretch time (never compress it) so that no joint exceeds `margin` x the board's speed
    limit between samples. Returns the new t_s and the factor (1.0: unchanged)."""
    t = np.asarray(t_s, dtype=float)
    q = np.asarray(q_deg, dtype=float)
    vmax = np.array([j.max_speed_deg_s for j in LIMITS[: q.shape[1]]]) * margin
    speed = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
    factor = max(1.0, float((speed / vmax).max()))
    return t[0] + (t - t[0]) * factor, factor


def trajectory_from_plan(line: str) -> tuple[np.ndarray, np.ndarray]:
    """`joint_trajectory` (t_s, q_deg) from one line of `esaco plan --json` (DESIGN section 5)."""
    import json

    try:
        run = json.loads(line)
        jt = run["joint_trajectory"]
        t = np.asarray(jt["t_s"], dtype=float)
        q = np.asarray(jt["q_deg"], dtype=float)
    except KeyError as e:
        raise BoardError(f"not an esaco plan --json run with a joint_trajectory (no {e})") from None
    except (ValueError, TypeError) as e:
        raise BoardError(f"not an esaco plan --json run with a joint_trajectory ({e})") from None
    if t.ndim != 1 or q.shape != (len(t), 6) or len(t) < 2:
        raise BoardError(f"joint_trajectory must be t_s (N,) and q_deg (N, 6), got {q.shape}")
    return t, q


def ramp_trajectory(duration_s: float = 3.0, dt_s: float = 0.04) -> tuple[np.ndarray, np.ndarray]:
    """Constant-speed motion of q1 (100 deg/s from -150), q2 (60 deg/s from -65) and q3 (45 deg/s
    from -70): every servo frame changes their pulse widths by 9 to 11 us, so a freeze or a stall
    shows plainly above the interrupt jitter. At most 3 s (the joint limits)."""
    t = np.arange(0.0, duration_s + 1e-9, dt_s)
    q = np.zeros((len(t), 6))
    for j, (start, speed) in {0: (-150.0, 100.0), 1: (-65.0, 60.0), 2: (-70.0, 45.0)}.items():
        q[:, j] = start + speed * t
        if q[-1, j] > LIMITS[j].max_deg:
            raise BoardError(f"a {duration_s} s ramp leaves the joint limits (at most 3 s)")
    return t, q


class Board:
    """One board on one port. Use `Board.connect(port)`."""

    def __init__(self, link: Link, hello: p.Hello) -> None:
        self.link = link
        self.hello = hello
        self.armed = False
        self.restarted = False
        self._next_id = 1
        self._last_target: np.ndarray | None = None
        self._held = False  # the user asked for HOLD
        self.silence_holds = 0
        self.link.window = max(1, min(self.link.window, hello.rx_window))

    @classmethod
    def connect(cls, port: str, *, hello_timeout_s: float = 3.0, **link_kw) -> Board:
        """Open the port (a real Uno resets on open), wait for its boot HELLO; if none comes (a
        board that did not reset), SYNC instead. No fixed sleeps."""
        opened = time.monotonic()
        link = Link(port, **link_kw)
        try:
            hello = link.wait_hello(hello_timeout_s, since=opened - 1.0, reason=0)
            if hello is None:
                hello = link.sync()
            if hello.version != 1:
                raise BoardError(f"board speaks protocol version {hello.version}, the host 1")
            if hello.limits_crc != p.limits_crc(LIMITS):
                raise BoardError(
                    f"the board's joint limits (crc {hello.limits_crc:04x}) differ from "
                    f"firmware/limits.csv (crc {p.limits_crc(LIMITS):04x}): rebuild or update"
                )
        except BaseException:
            link.close()
            raise
        return cls(link, hello)

    # -- commands -------------------------------------------------------------------------------

    def _command(self, message: p.Message, timeout_s: float = 3.0) -> None:
        try:
            self.link.send(message, timeout_s)
            self.link.flush(timeout_s)
        except BoardRestarted:
            self._on_restart()
            raise

    def _on_restart(self) -> None:
        self.armed = False
        self.restarted = True

    def _require_armed(self) -> None:
        err = self.link.pending_error()
        if isinstance(err, BoardRestarted):
            self._on_restart()
        if self.restarted:
            raise BoardError("the board restarted since it was armed: re-arm before moving")
        if self.link.board_state in (p.STATE["STOPPED"], p.STATE["DISARMED"]):
            self.armed = False  # a STOP (byte or button) or a DISARM since we armed
        if not self.armed:
            raise BoardError("the board is not armed: arm it with initial positions first")
        if err is not None:
            raise err

    def arm(self, q_deg, gripper_deg: float | None = None) -> None:
        """Arm with initial positions (6 joints + gripper, degrees); pulses start at them."""
        q = _joints7(q_deg, gripper_deg)[0]
        ddeg = np.array(to_ddeg(q))
        pending = self.link.pending_error()
        if isinstance(pending, BoardRestarted):
            self._on_restart()
        self._command(p.Arm(tuple(ddeg)))
        self.armed = True
        self.restarted = False
        self._held = False
        self._last_target = ddeg
        self._next_id = 1

    def stream(
        self,
        t_s,
        q_deg,
        gripper_deg=None,
        *,
        check: bool = True,
        wait: bool = True,
        timeout_s: float | None = None,
    ) -> StreamReport:
        """Send a trajectory as segments: sample i is reached at t_s[i] - t_s[0]. The first sample
        is where the arm starts (normally the armed position). With `wait`, return once the
        board has run every segment (keeping the link alive meanwhile)."""
        self._require_armed()
        t = np.asarray(t_s, dtype=float)
        q = _joints7(q_deg, gripper_deg)
        if t.ndim != 1 or len(t) != len(q) or len(t) < 2:
            raise BoardError("t_s must be (N,) with N >= 2 and match q_deg (N, 6)")
        ms = np.round((t - t[0]) * 1000).astype(np.int64)
        dur = np.diff(ms)
        if np.any(dur < 1) or np.any(dur > 65535):
            raise BoardError("every step of t_s must be 1 ms .. 65.535 s")
        targets = np.array([to_ddeg(row) for row in q[1:]], dtype=np.int64)
        if check:
            check_limits(targets, dur, self._last_target)
        first_id = self._next_id
        start = time.monotonic()
        stats0 = (self.link.stats.resends, self.link.stats.naks_received, self.silence_holds)
        self.link.stats.longest_ack_wait_s = 0.0
        try:
            for k in range(len(dur)):
                seg_id = (self._next_id - 1) % 65535 + 1
                self._send_segment(
                    p.Segment(seg_id, int(dur[k]), tuple(int(v) for v in targets[k]))
                )
                self._next_id = seg_id + 1
                self._last_target = targets[k]
            self.link.flush(timeout_s=5.0)
        except BoardRestarted:
            self._on_restart()
            raise
        wall = time.monotonic() - start
        if wait:
            self.wait_idle(timeout_s or float(ms[-1]) / 1000 + 10)
        return StreamReport(
            segments=len(dur),
            first_id=first_id,
            last_id=self._next_id - 1,
            duration_s=float(ms[-1]) / 1000,
            wall_s=wall,
            resends=self.link.stats.resends - stats0[0],
            naks=self.link.stats.naks_received - stats0[1],
            longest_ack_wait_s=self.link.stats.longest_ack_wait_s,
            silence_holds=self.silence_holds - stats0[2],
        )

    def _send_segment(self, segment: p.Segment, timeout_s: float = 5.0) -> None:
        """Send one SEGMENT when the queue has room. A board that held for host silence (the
        link stalled for 250 ms) while we stream is resumed, and counted in `silence_holds`."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                self.link.send(segment, timeout_s=0.3)
                return
            except NoCredit:
                if not self._resume_after_silence_hold() and time.monotonic() > deadline:
                    raise

    def _resume_after_silence_hold(self) -> bool:
        if self._held or self.link.board_state != p.STATE["HOLD"]:
            return False
        self._command(p.Resume())
        self.silence_holds += 1
        return True

    def wait_idle(self, timeout_s: float = 30.0, poll_s: float = 0.05) -> p.Status:
        """Poll STATUS (a keep-alive too) until the queue has run dry; raise if motion stops
        for another reason (HOLD, STOP, restart)."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                st = self.link.request_status()
            except BoardRestarted:
                self._on_restart()
                raise
            if st.state == p.STATE["IDLE"] and st.queue_fill == 0:
                return st
            if st.error_name == "TIMEOUT_HOLD" and self._resume_after_silence_hold():
                continue
            if st.state not in (p.STATE["MOVING"], p.STATE["IDLE"]):
                raise BoardError(f"motion ended in state {st.state_name} ({st.error_name})")
            if time.monotonic() > deadline:
                raise BoardError(f"the board was still {st.state_name} after {timeout_s:.0f} s")
            time.sleep(poll_s)

    def keep_alive(self, seconds: float, poll_s: float = 0.05) -> p.Status:
        """Poll STATUS for `seconds` (host time): the board sees a frame well inside its 250 ms
        silence limit while it runs its queue. Returns the last STATUS."""
        end = time.monotonic() + seconds
        st = self.status()
        while time.monotonic() < end:
            time.sleep(poll_s)
            st = self.status()
        return st

    def status(self) -> p.Status:
        try:
            return self.link.request_status()
        except BoardRestarted:
            self._on_restart()
            raise

    def hold(self) -> None:
        self._require_armed()
        self._command(p.Hold())
        self._held = True

    def resume(self) -> None:
        self._require_armed()
        self._command(p.Resume())
        self._held = False

    def disarm(self) -> None:
        self._command(p.Disarm())
        self.armed = False

    def stop(self) -> None:
        """The real-time STOP byte (three times); the board latches until re-armed."""
        self.link.send_stop()
        self.armed = False

    def close(self) -> None:
        self.link.close()

    def __enter__(self) -> Board:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
