"""The board API: connect, arm, stream a joint trajectory, read telemetry, hold/resume, stop.

Angles here are degrees (the firmware's deci-degrees stay inside); a trajectory is plain numpy
arrays: `t_s` (N,) and `q_deg` (N, 6) for the six joints, with the gripper as a separate (N,)
array or a constant. A board that restarts in mid-run is reported (`BoardRestarted`), and every
motion command is refused on the host until `arm` succeeds again.
"""

from __future__ import annotations

import functools
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hil import protocol as p
from hil.link import (
    BoardRestarted,
    Cancelled,
    Link,
    LinkError,
    LinkStalled,
    Rejected,
    realtime_thread,
)

LIMITS = p.load_limits()
JOINT_NAMES = tuple(j.name for j in LIMITS)

__all__ = [
    "Board",
    "BoardError",
    "BoardRestarted",
    "LinkError",
    "Rejected",
    "StreamProgress",
    "StreamReport",
    "LIMITS",
    "motion_samples",
    "stream_motion",
    "ramp_trajectory",
    "resample",
    "synthetic_trajectory",
    "to_ddeg",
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
    timeouts: int = 0  # retransmit timeouts
    link_quality: float = 1.0  # share of frame writes that were not resends
    cancelled: bool = False  # the cancel event ended it: STOP was sent


@dataclass(frozen=True)
class StreamProgress:
    """What `Board.stream` passes to its progress callback, a few times a second."""

    total: int  # segments in this stream
    sent: int  # queued for the board
    acknowledged: int  # accepted by the board
    executed: int  # run to their end (from the latest STATUS)
    resends: int
    naks: int
    link_quality: float  # share of frame writes that were not resends
    state: str  # the board's state, as last reported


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
    duration_s: float = 4.0,
    dt_s: float = 0.04,
    *,
    amplitude_deg: float = 30.0,
    seed: int = 0,
    home_deg=None,
) -> tuple[np.ndarray, np.ndarray]:
    """A smooth test trajectory from a pose (`home_deg`, default all zero) and back to it, within
    every joint and speed limit of the board: t_s (N,) and q_deg (N, 6). What the board may run
    of it is decided elsewhere: `esaco hil stream` verifies it like a plan's motion first."""
    rng = np.random.default_rng(seed)
    # samples about dt_s apart, the last one at duration_s exactly (where the motion is home)
    t = np.linspace(0.0, duration_s, max(1, round(duration_s / dt_s)) + 1)
    s = t / duration_s
    envelope = np.sin(np.pi * s) ** 2  # zero position and speed at both ends
    home = np.zeros(6) if home_deg is None else np.asarray(home_deg, float)[:6]
    q = np.tile(home, (len(t), 1))
    for j in range(6):
        lim = LIMITS[j]
        room = min(home[j] - lim.min_deg, lim.max_deg - home[j])
        amp = max(0.0, min(amplitude_deg, 0.8 * room))
        # cap the speed at 60% of the joint's limit
        freq = rng.uniform(0.5, 1.5)
        peak_speed = amp * (2 * np.pi * freq / duration_s + 2 * np.pi / duration_s)
        if peak_speed > 0.6 * lim.max_speed_deg_s:
            amp *= 0.6 * lim.max_speed_deg_s / peak_speed
        q[:, j] += amp * envelope * np.sin(2 * np.pi * freq * s + rng.uniform(0, np.pi))
    return t, q


def resample(t_s, q_deg, dt_s: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
    """The trajectory at a fixed step (the last sample kept), linear in between: what the board
    does between segment ends anyway. 20 ms (one servo frame) by default."""
    t = np.asarray(t_s, dtype=float)
    q = np.asarray(q_deg, dtype=float)
    grid = np.arange(t[0], t[-1], dt_s)
    grid = np.append(grid, t[-1]) if t[-1] - grid[-1] > 1e-9 else grid
    return grid, np.column_stack([np.interp(grid, t, q[:, j]) for j in range(q.shape[1])])


def motion_samples(motion) -> tuple[np.ndarray, np.ndarray]:
    """The segments of a verified `core.interfaces.Motion`: t_s (N,) and q_deg (N, 6), one
    sample per servo frame, already on the board's deci-degree and millisecond grid. The first
    sample is where the arm must be armed (`Motion.home`). Nothing but a Motion is streamed from a
    plan (core.pipeline.run builds it; the board's limits were applied and checked there)."""
    from core.interfaces import Motion

    if not isinstance(motion, Motion):
        raise BoardError(f"only a verified Motion is sent from a plan, not {type(motion).__name__}")
    return np.asarray(motion.trajectory.t, float), np.degrees(motion.board_q())


STATUS_POSE_KNOWN = 0x04  # STATUS flags bit 2 (PROTOCOL.md section 4): the board knows its pose


def known_pose(board) -> np.ndarray | None:
    """The board's commanded pose (6 joints, degrees) when it knows it (armed since boot and not
    DISARMed: STATUS flags bit 2), else None. An ARM ramps from this pose in a straight line
    (PROTOCOL.md section 6), so a motion armed elsewhere would move the arm along a line no
    check has passed: a verified motion must start here (`core.pipeline.motion_for(...,
    current=...)` plans and verifies the approach from it)."""
    st = board.status()
    if not st.flags & STATUS_POSE_KNOWN:
        return None
    return np.asarray(st.q_ddeg[:6], float) / 10.0


def ramps_to(pose_deg, q_deg) -> bool:
    """Whether arming at `q_deg` moves the board from `pose_deg` (a known pose; None: unknown,
    the pulses then start at `q_deg`): they differ in the board's deci-degrees."""
    if pose_deg is None:
        return False
    return to_ddeg(np.asarray(q_deg, float)[:6]) != to_ddeg(np.asarray(pose_deg, float)[:6])


REST_S = 0.2  # the board rests this long between the parts of a motion (approach, path, return)


def stream_motion(board, motion, gripper_deg: float = 45.0, *, rest_s: float = REST_S,
                  telemetry: list | None = None, progress=None,
                  on_part=None) -> StreamReport:  # fmt: skip
    """Stream a verified Motion part by part (approach, path, return), resting `rest_s` between
    them: every part starts and ends at rest anyway, and the rests let the executed check time
    each part (the path's against the plan's duration_s). The board must be armed at the
    motion's first sample. With `telemetry` (a list), STATUS is polled while the board moves and
    (host seconds, six angles in degrees) appended: a real board's view of what it executed.
    `on_part(name)` is called just before each part is sent."""
    with realtime_thread():  # the rests and the polling between parts too: the arm may move
        return _stream_motion(board, motion, gripper_deg, rest_s, telemetry, progress, on_part)


def _stream_motion(board, motion, gripper_deg, rest_s, telemetry, progress, on_part):
    import dataclasses

    t, q = motion_samples(motion)
    reports = []

    def poll(until_idle: bool, seconds: float = 0.0) -> None:
        end = time.monotonic() + seconds
        deadline = time.monotonic() + 30.0
        while True:
            st = board.status()
            telemetry.append((time.monotonic(), st.q_deg[:6]))
            if until_idle:
                if st.state == p.STATE["IDLE"] and st.queue_fill == 0:
                    return
                if st.state not in (p.STATE["MOVING"], p.STATE["IDLE"]):
                    raise BoardError(f"motion ended in state {st.state_name} ({st.error_name})")
                if time.monotonic() > deadline:
                    raise BoardError("the board was still moving after 30 s")
            elif time.monotonic() >= end:
                return

    if telemetry is not None:
        poll(False, rest_s)
    for name, sl in motion.parts():
        if on_part is not None:
            on_part(name)
        if telemetry is None:
            reports.append(board.stream(t[sl], q[sl], gripper_deg, progress=progress))
            board.keep_alive(rest_s)
        else:
            reports.append(board.stream(t[sl], q[sl], gripper_deg, wait=False, progress=progress))
            poll(True)
            poll(False, rest_s)
    return dataclasses.replace(
        reports[-1],
        segments=sum(r.segments for r in reports),
        first_id=reports[0].first_id,
        duration_s=sum(r.duration_s for r in reports),
        wall_s=sum(r.wall_s for r in reports),
        resends=sum(r.resends for r in reports),
        naks=sum(r.naks for r in reports),
    )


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


def _realtime(method):
    """Run a Board call that waits on the link in a realtime section (`realtime_thread`): a
    caller at the normal priority holding the GIL while the busy machine keeps it off the CPU
    would hold the link's real-time threads with it (priority inversion through the GIL)."""

    @functools.wraps(method)
    def wrapped(*args, **kwargs):
        with realtime_thread():
            return method(*args, **kwargs)

    return wrapped


ProgressFn = Callable[[StreamProgress], None]
IDLE, MOVING, HOLD = p.STATE["IDLE"], p.STATE["MOVING"], p.STATE["HOLD"]


class Board:
    """One board on one port. Use `Board.connect(port)`.

    Stop means stop: an exception of any kind (Ctrl-C included) escaping `stream`, `arm` or
    `wait_idle` while the arm may be moving sends the real-time STOP byte before it propagates,
    and so does `close()` (a closed app) when the board was last seen moving."""

    def __init__(self, link: Link, hello: p.Hello) -> None:
        self.link = link
        self.hello = hello
        self.armed = False
        self.restarted = False
        self._next_id = 1
        self._last_target: np.ndarray | None = None
        self._held = False  # the user asked for HOLD
        self._may_move = False  # segments (or an ARM ramp) accepted and not seen to end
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

    def _command(
        self, message: p.Message, timeout_s: float = 3.0, cancel: threading.Event | None = None
    ) -> None:
        """Send one frame and wait for its answer; its refusal (and only its) is raised."""
        try:
            n = self.link.send(message, timeout_s, cancel=cancel)
            self.link.wait(n, timeout_s, cancel=cancel)
        except BoardRestarted:
            self._on_restart()
            raise

    def _on_restart(self) -> None:
        self.armed = False
        self.restarted = True
        self._may_move = False

    def _check_restart(self) -> None:
        err = self.link.restart_pending()
        if err is not None:
            self._on_restart()
            raise err

    def _require_armed(self) -> None:
        self._check_restart()
        if self.restarted:
            raise BoardError("the board restarted since it was armed: re-arm before moving")
        if self.link.board_state in (p.STATE["STOPPED"], p.STATE["DISARMED"]):
            self.armed = False  # a STOP (byte or button) or a DISARM since we armed
        if not self.armed:
            raise BoardError("the board is not armed: arm it with initial positions first")

    def _stop_if_moving(self) -> None:
        """STOP first, whatever went wrong: the arm may be moving on queued segments."""
        if self._may_move:
            try:
                self.stop()
            except LinkError:
                pass  # the port is gone: nothing more can be sent

    @_realtime
    def arm(
        self,
        q_deg,
        gripper_deg: float | None = None,
        *,
        wait: bool = True,
        cancel: threading.Event | None = None,
        timeout_s: float = 30.0,
    ) -> None:
        """Arm with initial positions (6 joints + gripper, degrees). Where the board knows its
        pose (armed before, or stopped) it ramps there within every joint's speed limit
        (PROTOCOL.md section 6); with `wait`, return once it stands at the pose."""
        q = _joints7(q_deg, gripper_deg)[0]
        ddeg = np.array(to_ddeg(q))
        if self.link.restart_pending() is not None or self.restarted:
            self._on_restart()
            self.link.sync()  # the sequence numbers agree again, whatever was lost
        self.link.expect_armed = False
        self._command(p.Arm(tuple(ddeg)), cancel=cancel)
        self.link.expect_armed = True
        self.armed = True
        self.restarted = False
        self._held = False
        self._last_target = ddeg
        self._next_id = 1
        if self.link.board_state == MOVING:
            self._may_move = True  # the ramp to the pose
            if wait:
                try:
                    self.wait_idle(timeout_s, cancel=cancel)
                except BaseException:
                    self._stop_if_moving()
                    raise

    def stream(
        self,
        t_s,
        q_deg,
        gripper_deg=None,
        *,
        check: bool = True,
        wait: bool = True,
        timeout_s: float | None = None,
        stall_s: float = 5.0,
        cancel: threading.Event | None = None,
        progress: ProgressFn | None = None,
    ) -> StreamReport:
        """Send a trajectory as segments: sample i is reached at t_s[i] - t_s[0]. The first sample
        is where the arm starts (normally the armed position). With `wait`, return once the
        board has run every segment (keeping the link alive meanwhile).

        The link may be slow (losses, resends): the stream fails only when nothing at all gets
        through for `stall_s`, with the cause in one line. `cancel` (a threading.Event) set
        while streaming sends STOP and returns a report with `cancelled`; `progress` is called
        with a `StreamProgress` a few times a second. Any exception while the arm may move
        sends STOP before it propagates."""
        with realtime_thread():  # the feeding thread must not sit descheduled holding the GIL
            return self._stream(
                t_s, q_deg, gripper_deg, check, wait, timeout_s, stall_s, cancel, progress
            )

    def _stream(
        self, t_s, q_deg, gripper_deg, check, wait, timeout_s, stall_s, cancel, progress
    ) -> StreamReport:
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
        s = self.link.stats
        stats0 = (s.resends, s.naks_received, self.silence_holds, s.timeouts, s.frames_sent)
        s.longest_ack_wait_s = 0.0
        try:
            executed0 = self.link.request_status(timeout_s=stall_s).segments_executed
        except BoardRestarted:
            self._on_restart()
            raise
        start = time.monotonic()
        self.link.mark_progress()  # the stall deadline counts from the stream's start
        track = _Progress(self, len(dur), executed0, progress)
        first_n = last_n = 0
        cancelled = False
        try:
            for k in range(len(dur)):
                seg_id = (self._next_id - 1) % 65535 + 1
                n = self._send_segment(
                    p.Segment(seg_id, int(dur[k]), tuple(int(v) for v in targets[k])),
                    stall_s,
                    cancel,
                )
                first_n = first_n or n
                last_n = n
                self._may_move = True
                self._next_id = seg_id + 1
                self._last_target = targets[k]
                self._raise_refusal(first_n, last_n)
                track.update(k + 1)
            self.link.wait_answered(last_n, stall_s, cancel=cancel)
            self._raise_refusal(first_n, last_n)
            track.update(len(dur), force=True)
            wall = time.monotonic() - start
            if wait:
                self.wait_idle(timeout_s or float(ms[-1]) / 1000 + 10, cancel=cancel, track=track)
        except Cancelled:
            self.stop()
            cancelled = True
            wall = time.monotonic() - start
        except BoardRestarted:
            self._on_restart()
            raise
        except Rejected:
            # refused: STOP if the segments accepted before it are running
            if self.link.board_state not in (MOVING, HOLD):
                self._may_move = False
            self._stop_if_moving()
            raise
        except BaseException:
            self._stop_if_moving()
            raise
        return StreamReport(
            segments=len(dur),
            first_id=first_id,
            last_id=self._next_id - 1,
            duration_s=float(ms[-1]) / 1000,
            wall_s=wall,
            resends=s.resends - stats0[0],
            naks=s.naks_received - stats0[1],
            longest_ack_wait_s=s.longest_ack_wait_s,
            silence_holds=self.silence_holds - stats0[2],
            timeouts=s.timeouts - stats0[3],
            link_quality=_quality(s.frames_sent - stats0[4], s.resends - stats0[0]),
            cancelled=cancelled,
        )

    def _raise_refusal(self, lo: int, hi: int) -> None:
        err = self.link.refusal(lo, hi)
        if err is not None:
            raise err

    def _send_segment(
        self, segment: p.Segment, stall_s: float, cancel: threading.Event | None
    ) -> int:
        """Queue one SEGMENT when the queue has room, waiting as long as the link makes progress
        (and `stall_s` without any). A board that held for host silence (the link stalled for
        250 ms) while we stream is resumed, and counted in `silence_holds`."""
        while True:
            try:
                return self.link.send(segment, timeout_s=min(0.25, stall_s), cancel=cancel)
            except LinkStalled as e:
                if e.cause == "port gone":
                    raise
                if self._resume_after_silence_hold():
                    continue
                if self.link.since_progress(segments=True) > stall_s:
                    raise self.link.stall_error("the stream is stuck", segments=True) from None

    @_realtime
    def resume_after_silence_hold(self) -> bool:
        """RESUME a board that held for host silence (TIMEOUT_HOLD: the host fell silent for
        250 ms while it ran a queue of verified segments), as a stream of ours does; never an
        operator's HOLD. True when a RESUME was sent (counted in `silence_holds`)."""
        return self._resume_after_silence_hold()

    def _resume_after_silence_hold(self) -> bool:
        if self._held or self.link.board_state != HOLD:
            return False
        st = self.link.last_status
        if st is not None and st.state == HOLD and st.error_name != "TIMEOUT_HOLD":
            return False
        # ahead of any SEGMENT the held board's full queue refuses (NAK QUEUE_FULL). If the seq
        # it took had been used by a frame the board processed (its ACK lost), the board takes
        # the RESUME for a duplicate: the state in its answer tells, and it goes again
        for _ in range(5):
            n = self.link.send_first(p.Resume())
            self.link.wait(n, 3.0)
            if self.link.board_state != HOLD:
                break
        self.silence_holds += 1
        return True

    @_realtime
    def wait_idle(
        self,
        timeout_s: float = 30.0,
        poll_s: float = 0.05,
        *,
        cancel: threading.Event | None = None,
        track: _Progress | None = None,
    ) -> p.Status:
        """Poll STATUS (a keep-alive too) until the queue has run dry; raise if motion stops
        for another reason (HOLD, STOP, restart). A set `cancel` raises `Cancelled`."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                st = self.link.request_status(cancel=cancel)
            except BoardRestarted:
                self._on_restart()
                raise
            if track is not None:
                track.update(None, st)
            if st.state == IDLE and st.queue_fill == 0:
                self._may_move = False
                return st
            if st.error_name == "TIMEOUT_HOLD" and self._resume_after_silence_hold():
                continue
            if st.state not in (MOVING, IDLE):
                raise BoardError(f"motion ended in state {st.state_name} ({st.error_name})")
            if time.monotonic() > deadline:
                raise BoardError(f"the board was still {st.state_name} after {timeout_s:.0f} s")
            if cancel is not None and cancel.wait(poll_s):
                raise Cancelled()
            elif cancel is None:
                time.sleep(poll_s)

    def keep_alive(self, seconds: float, poll_s: float = 0.05) -> p.Status:
        """Poll STATUS for `seconds` (host time): the board sees a frame well inside its 250 ms
        silence limit while it runs its queue. Returns the last STATUS."""
        with realtime_thread():
            end = time.monotonic() + seconds
            st = self.status()
            while time.monotonic() < end:
                time.sleep(poll_s)
                st = self.status()
            return st

    @_realtime
    def status(self) -> p.Status:
        try:
            st = self.link.request_status()
        except BoardRestarted:
            self._on_restart()
            raise
        if st.state == IDLE and st.queue_fill == 0:
            self._may_move = False
        return st

    @_realtime
    def hold(self) -> None:
        self._require_armed()
        self._command(p.Hold())
        self._held = True

    @_realtime
    def resume(self) -> None:
        self._require_armed()
        self._command(p.Resume())
        self._held = False

    def disarm(self) -> None:
        self.link.expect_armed = False
        self._command(p.Disarm())
        self.armed = False

    @_realtime
    def stop(self) -> None:
        """The real-time STOP byte (three times), written at once past anything queued; the
        board latches until re-armed."""
        self.link.expect_armed = False
        self.armed = False
        self._may_move = False
        self.link.send_stop()

    def close(self) -> None:
        """Close the port; STOP first if the arm was last seen moving (a closed app)."""
        if self._may_move or self.link.board_state == MOVING:
            try:
                self.link.send_stop()
            except LinkError:
                pass
        self.link.close()

    def __enter__(self) -> Board:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _quality(frames: int, resends: int) -> float:
    return frames / (frames + resends) if frames + resends else 1.0


class _Progress:
    """Calls the stream's progress callback at most every 0.1 s (and at the end)."""

    def __init__(self, board: Board, total: int, executed0: int, fn: ProgressFn | None):
        self.board, self.total, self.executed0, self.fn = board, total, executed0, fn
        s = board.link.stats
        self.stats0 = (s.frames_sent, s.resends, s.naks_received)
        self.sent = 0
        self.last = 0.0

    def update(self, sent: int | None, st: p.Status | None = None, force: bool = False) -> None:
        if self.fn is None:
            return
        if sent is not None:
            self.sent = sent
        now = time.monotonic()
        if not force and now - self.last < 0.1:
            return
        self.last = now
        link = self.board.link
        st = st or link.last_status
        s = link.stats
        executed = (st.segments_executed - self.executed0) % 65536 if st else 0
        state = p.CODES.name("state", link.board_state) if link.board_state is not None else "?"
        frames, resends = s.frames_sent - self.stats0[0], s.resends - self.stats0[1]
        self.fn(
            StreamProgress(
                total=self.total,
                sent=self.sent,
                acknowledged=self.sent - link.unanswered_segments(),
                executed=min(executed, self.total),
                resends=resends,
                naks=s.naks_received - self.stats0[2],
                link_quality=_quality(frames, resends),
                state=state,
            )
        )
