"""The serial link to the board (firmware/PROTOCOL.md section 5): go-back-N over pyserial.

Every frame but SYNC gets a sequence number; at most `window` frames (HELLO `rx_window`) are
unacknowledged and at most `credit` of them are SEGMENTs (free queue slots from the latest ACK,
NAK or REJECT). On NAK(e), on a duplicate ACK that says the board still expects e, or when the
oldest frame has waited the retransmit timeout, every unacknowledged frame from e on is resent
in order. The timeout adapts to the measured round trip and backs off on repeated losses.

Three threads touch the port, and none of them while holding the condition lock:

- the caller's thread queues frames (`send`) and waits for their answers (`wait`, `flush`);
- a writer thread writes queued frames, paced to the wire: it keeps at most `backlog_bytes`
  (64, 2.6 ms at 250000 baud) written but not yet on the wire, so the real-time STOP byte,
  which `send_stop` writes directly from any thread without queueing, reaches the chip within
  a few milliseconds whatever is waiting to be sent;
- a reader thread decodes what the board sends and runs the retransmit timer.

A refusal (REJECT) belongs to the frame it answers and is raised once, by the call that waits
for that frame. A stall longer than the caller's deadline is one `LinkStalled` line naming its
cause: the board silent, the board refusing (its queue stays full, or it answers only NAKs),
the board restarted, or the port gone. A restart is recognised whichever frames were lost: a
HELLO with reason 0, the uptime in STATUS going backwards, an answer that says DISARMED while
the host holds the board armed, or sequence numbers that no longer agree (then the link SYNCs
and asks for STATUS to tell).
"""

from __future__ import annotations

import gc
import os
import threading
import time
from collections import deque
from dataclasses import dataclass, field

import serial

from hil import protocol as p

BAUD = 250000
NAK_QUEUE_FULL = p.ERROR["QUEUE_FULL"]
NAK_SEQ_GAP = p.ERROR["SEQ_GAP"]
ACK_DUP_SEQ = 0x01
DISARMED = p.STATE["DISARMED"]

RTO_MIN_S = 0.03  # never resend sooner: the board answers within ~1 ms, a loaded host later
RTO_MAX_S = 0.05  # never wait longer, however many timeouts in a row: while the host waits for
# an answer (its credit used up) the resends are all the board hears, and it holds after 250 ms
# without a good frame. A serial line loses frames independently (no congestion to back off
# from), so the back-off stops at 50 ms: five resends inside the 250 ms, each lost with the
# frame's own odds (~25 % for a SEGMENT at 1 % byte loss). At 80 ms there were three, and four
# damaged writes in a row (0.4 % of the chains) made the board hold: measured gaps of 140-195 ms
# between good frames at the chip at 1 % byte loss, one short resend from a hold.
THREAD_NICE = -5  # the link's threads, where the OS allows it (root or CAP_SYS_NICE)


class LinkError(RuntimeError):
    """The link failed: port gone, board silent, protocol broken. One-line message."""


class LinkStalled(LinkError):
    """Nothing got through within the caller's deadline. `cause` is one of "board silent",
    "board refusing", "board restarted", "port gone"."""

    def __init__(self, message: str, cause: str):
        super().__init__(message)
        self.cause = cause


NoCredit = LinkStalled  # the old name: the board's queue stayed full


class BoardRestarted(LinkError):
    """The board reset in mid-session and is disarmed."""

    def __init__(self, hello: p.Hello | None, how: str = "HELLO reason 0"):
        cause = describe_reset(hello.reset_cause) if hello is not None else "unknown"
        super().__init__(
            f"the board restarted (seen by {how}; reset cause {cause}); it is disarmed "
            "until re-armed"
        )
        self.hello = hello
        self.cause = "board restarted"


class Rejected(LinkError):
    """The board refused a frame with an error code (REJECT)."""

    def __init__(self, reject: p.Reject):
        code = p.CODES.name("error", reject.code)
        what = f"segment {reject.segment_id}" if reject.segment_id else f"frame seq {reject.seq}"
        detail = f" (joint index {reject.detail})" if reject.detail != 0xFF else ""
        super().__init__(f"the board refused {what}: {code}{detail}")
        self.reject = reject
        self.code = code


class Cancelled(Exception):
    """The caller's cancel event was set while the link waited."""


def describe_reset(cause: int) -> str:
    names = [n for n, bit in p.CODES.reset.items() if cause & bit]
    return "+".join(names) if names else "none reported"


def raise_thread_priority(nice: int = THREAD_NICE, *, realtime: bool = True) -> str:
    """Give the calling thread the scheduling a real-time link needs on a busy machine (a USB
    host stack runs in the kernel, ahead of user programs): the lowest real-time round-robin
    priority (SCHED_RR 1, reset for any child process), else a lower nice value. Only for
    threads that mostly wait on I/O (a real-time thread that spins would take a core). Quietly
    does what the OS allows (root or CAP_SYS_NICE); returns what it got."""
    if realtime and hasattr(os, "SCHED_RR"):
        try:
            policy = os.SCHED_RR | getattr(os, "SCHED_RESET_ON_FORK", 0)
            os.sched_setscheduler(0, policy, os.sched_param(1))  # 0: this thread (Linux)
            return "SCHED_RR"
        except (OSError, AttributeError):
            pass
    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), nice)
        return f"nice {nice}"
    except (OSError, AttributeError):
        return "normal"


_gc_lock = threading.Lock()
_gc_sections = 0  # realtime sections open in this process (any thread)


class realtime_thread:
    """Run a block with the calling thread at the link's priority (`raise_thread_priority`),
    then put its scheduling back: for the thread that feeds a stream, which mostly waits on
    the link and must not sit descheduled holding the GIL the link's threads need.

    While any such block runs, the objects that existed when the first one began are frozen out
    of the garbage collector (`gc.freeze`): a full collection walks every object of the process
    while holding the GIL, and with the planner's heap loaded that took 170-760 ms (measured in
    the test process on a busy machine), which stalls the link's threads as long and the board
    holds for host silence after 250 ms. Collections of what the block itself allocates go on
    as usual (refcounting frees the rest); the frozen objects go back on the last exit."""

    def __enter__(self) -> realtime_thread:
        global _gc_sections
        with _gc_lock:
            if _gc_sections == 0:
                gc.freeze()
            _gc_sections += 1
        self.saved = None
        if hasattr(os, "sched_getscheduler"):
            try:
                self.saved = (
                    os.sched_getscheduler(0),
                    os.sched_getparam(0),
                    os.getpriority(os.PRIO_PROCESS, threading.get_native_id()),
                )
            except OSError:
                self.saved = None
        self.got = raise_thread_priority()
        return self

    def __exit__(self, *exc) -> None:
        global _gc_sections
        with _gc_lock:
            _gc_sections -= 1
            if _gc_sections == 0:
                gc.unfreeze()
        if self.saved is None:
            return
        policy, param, nice = self.saved
        try:
            os.sched_setscheduler(0, policy, param)
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), nice)
        except OSError:
            pass


@dataclass
class LinkStats:
    frames_sent: int = 0  # frames queued (each counted once, however often it was written)
    resends: int = 0  # frames written again
    naks_received: int = 0
    timeouts: int = 0
    bad_frames: int = 0
    frames_received: int = 0
    resyncs: int = 0
    longest_ack_wait_s: float = 0.0  # longest time the oldest unacknowledged frame waited
    rtt_s: float = 0.0  # smoothed round trip (frames acknowledged at their first writing)

    @property
    def quality(self) -> float:
        """Share of frame writes that were not resends (1.0: a clean link)."""
        total = self.frames_sent + self.resends
        return self.frames_sent / total if total else 1.0


@dataclass
class _Pending:
    n: int  # the link's own frame number: never wraps, survives SYNC
    seq: int
    message: p.Message
    wire: bytes
    first_sent: float = 0.0
    sent_at: float = 0.0
    writes: int = 0
    is_segment: bool = field(default=False)


class Link:
    """One open link. `send` queues a frame (blocking while the window or credit is full) and
    returns its frame number; `wait(n)` returns once that frame is answered."""

    def __init__(
        self,
        port: str,
        *,
        baud: int = BAUD,
        rto_s: float = 0.05,
        window: int = 8,
        backlog_bytes: int = 64,
    ) -> None:
        self.port = port
        self.window = window
        self.backlog_bytes = backlog_bytes
        self.stats = LinkStats()
        self._bytes_per_s = baud / 10  # 8N1
        self._rto = rto_s
        self._srtt: float | None = None
        self._rttvar = 0.0
        self._backoff = 1.0
        self._cv = threading.Condition()
        self._write_lock = threading.Lock()
        self._unacked: deque[_Pending] = deque()
        self._send_from = 0  # index into _unacked of the first frame to (re)write
        self._flag_next = True  # start the next write with a flag (after garbage or a go-back)
        self._raw: deque[bytes] = deque()  # control bytes for the writer (SYNC), ahead of frames
        self._next_seq = 0
        self._next_n = 1
        self._refused: dict[int, LinkError] = {}  # frame number -> its refusal (or restart)
        self._credit = 1
        self._error: LinkError | None = None  # fatal: port gone
        self._restart: BoardRestarted | None = None  # reported once
        self._hellos: list[tuple[float, p.Hello]] = []
        self._status: p.Status | None = None
        self._status_count = 0
        self._seq_of: dict[int, int] = {}  # STATUS_REQ frame number -> its seq
        self._statuses: dict[int, tuple[int, p.Status]] = {}  # expected_seq -> (frame n, STATUS)
        self._uptime_ms: int | None = None
        self._board_seq: int | None = None  # the board's own number on its last frame
        self._bytes_since_rx = 0  # bytes written since the board's last good frame
        self._wire_clear_at = 0.0  # when the last byte written will have left the wire
        self._last_rx = time.monotonic()  # last good frame from the board
        self._last_bytes = time.monotonic()  # last byte of any kind
        self._last_progress = time.monotonic()  # last frame acknowledged
        self._last_seg_progress = self._last_progress  # last SEGMENT acknowledged
        self._last_nak: tuple[float, int] | None = None
        self._last_refusal: tuple[float, Rejected] | None = None
        self._last_resync = 0.0
        self._resync_pending = False
        self.trace: deque[tuple[float, str]] = deque(maxlen=64)  # the last frames in and out
        self.session_open = False
        self.expect_armed = False  # the host holds the board armed: DISARMED means a restart
        self.board_state: int | None = None  # the state the board last reported
        try:
            self._serial = serial.Serial(port, baud, timeout=0.005, write_timeout=2)
        except (serial.SerialException, OSError, ValueError) as e:
            raise LinkError(f"cannot open {port}: {_one_line(e)}") from None
        self._running = True
        self._reader = threading.Thread(target=self._read_loop, name=f"link-rx-{port}", daemon=True)
        self._writer = threading.Thread(
            target=self._write_loop, name=f"link-tx-{port}", daemon=True
        )
        self._reader.start()
        self._writer.start()

    # -- the port (never called with the condition lock held) -----------------------------------

    def _wire(self, data: bytes, *, paced: bool = True) -> None:
        """Write `data`; paced: first wait until at most `backlog_bytes` are still ahead of it,
        counting the bytes written at the wire's own rate (the OS and the USB-serial chip keep
        whatever the wire has not sent yet, and no port reports that reliably: a pty never)."""
        if paced:
            ahead = (self._wire_clear_at - time.monotonic()) * self._bytes_per_s
            excess = ahead + len(data) - self.backlog_bytes
            if ahead > 0 and excess > 0:
                time.sleep(excess / self._bytes_per_s)
        try:
            self._serial.write(data)
        except (serial.SerialException, OSError, TypeError) as e:
            self._fail(LinkError(f"the board on {self.port} went away: {_one_line(e)}"))
            raise self._error from None
        now = time.monotonic()
        self._wire_clear_at = max(now, self._wire_clear_at) + len(data) / self._bytes_per_s
        self._bytes_since_rx += len(data)

    def _write_loop(self) -> None:
        raise_thread_priority()
        while self._running:
            with self._cv:
                while (
                    self._running
                    and not self._error
                    and not self._raw
                    and (self._send_from >= len(self._unacked))
                ):
                    self._cv.wait(0.05)
                if not self._running or self._error:
                    return
                if self._raw:
                    data, frame = self._raw.popleft(), None
                    self._flag_next = False
                else:
                    frame = self._unacked[self._send_from]
                    self._send_from += 1
                    data = (bytes([p.FLAG]) if self._flag_next else b"") + frame.wire
                    self._flag_next = False
                    now = time.monotonic()
                    if frame.writes:
                        self.stats.resends += 1
                    else:
                        frame.first_sent = now
                    frame.sent_at = now
                    frame.writes += 1
            self.trace.append(
                (
                    time.monotonic(),
                    f"out {frame.seq} {frame.message}" if frame else f"out raw {data.hex()}",
                )
            )
            try:
                with self._write_lock:
                    self._wire(data)
            except LinkError:
                return
            if frame is not None:
                with self._cv:
                    frame.sent_at = time.monotonic()  # the timeout counts from the writing

    def write_raw(self, data: bytes) -> None:
        """Bytes straight onto the wire, outside the window and unpaced (diagnostics, fault
        tests). The next frame starts with a flag."""
        with self._write_lock:
            for i in range(0, len(data), 4096):
                self._wire(data[i : i + 4096], paced=False)
        with self._cv:
            self._flag_next = True

    def send_stop(self, times: int = 3) -> None:
        """The real-time STOP byte, outside any frame, three times (PROTOCOL.md section 3).
        Written at once from the calling thread: it never waits for the writer or its queue
        (the board takes STOP out of the byte stream before framing, so it may land anywhere,
        even inside a frame being written)."""
        self._wire(bytes([p.STOP_BYTE]) * times, paced=False)

    def pulse_dtr(self) -> None:
        """Drop and raise DTR: on a real Uno this resets the board."""
        try:
            self._serial.dtr = False
            time.sleep(0.05)
            self._serial.dtr = True
        except (serial.SerialException, OSError) as e:
            raise LinkError(f"cannot pulse DTR on {self.port}: {_one_line(e)}") from None

    # -- sending --------------------------------------------------------------------------------

    def _check(self) -> None:
        if self._error:
            raise self._error
        if self._restart is not None:
            err, self._restart = self._restart, None
            raise err

    def _available_credit(self) -> int:
        return self._credit - sum(1 for f in self._unacked if f.is_segment)

    def _stall(self, what: str, waited_s: float) -> LinkStalled:
        """Why nothing got through for `waited_s` (called with the lock held): one line."""
        now = time.monotonic()
        state = p.CODES.name("state", self.board_state) if self.board_state is not None else "?"
        silent = now - self._last_rx
        head = f"{what} on {self.port}: nothing got through for {waited_s:.1f} s"
        if self._error:
            return LinkStalled(f"{head}: the port is gone ({self._error})", "port gone")
        if silent >= min(waited_s, 1.0):
            if now - self._last_bytes < silent:
                why = f"only damaged frames from it for {silent:.1f} s"
            else:
                why = f"not a byte from it for {silent:.1f} s"
            return LinkStalled(f"{head}: the board is silent ({why})", "board silent")
        if self._last_refusal and now - self._last_refusal[0] < waited_s:
            return LinkStalled(
                f"{head}: the board is refusing ({self._last_refusal[1]})", "board refusing"
            )
        if self._available_credit() <= 0:
            why = f"its queue stays full in state {state}"
        else:
            why = f"it answers but acknowledges nothing (state {state})"
            if self._last_nak and now - self._last_nak[0] < waited_s:
                why += f", last NAK {p.CODES.name('error', self._last_nak[1])}"
        return LinkStalled(f"{head}: the board is refusing ({why})", "board refusing")

    def send(
        self,
        message: p.Message,
        timeout_s: float = 5.0,
        cancel: threading.Event | None = None,
    ) -> int:
        """Queue one frame for the writer; returns its frame number (for `wait`). Blocks while
        the window or the credit is full, for at most `timeout_s` without any frame getting
        through (a slow but moving link never times out)."""
        is_segment = isinstance(message, p.Segment)
        start = time.monotonic()
        last_probe = start
        with self._cv:
            while True:
                self._check()
                room = len(self._unacked) < self.window
                if room and (not is_segment or self._available_credit() > 0):
                    return self._queue(message)
                if cancel is not None and cancel.is_set():
                    raise Cancelled()
                now = time.monotonic()
                # a SEGMENT waiting for credit waits for segments to be taken, not for the
                # probes that keep the board company meanwhile to be answered
                ref = self._last_seg_progress if is_segment and room else self._last_progress
                waited = now - max(start, ref)
                if waited > timeout_s:
                    raise self._stall("no room to send", waited)
                if room and not self._unacked and now - last_probe > 0.03:
                    # waiting for queue credit with nothing in flight: ask, which also keeps the
                    # board from its 250 ms silence hold
                    self._queue(p.StatusReq())
                    last_probe = now
                self._cv.wait(0.01)

    def _queue(self, message: p.Message) -> int:
        seq = self._next_seq
        self._next_seq = (seq + 1) % 256
        n = self._next_n
        self._next_n += 1
        wire = p.encode(seq, message)
        if isinstance(message, p.StatusReq):
            self._seq_of[n] = seq
            if len(self._seq_of) > 64:
                del self._seq_of[min(self._seq_of)]
        seg = isinstance(message, p.Segment)
        self._unacked.append(_Pending(n, seq, message, wire, is_segment=seg))
        self.stats.frames_sent += 1
        self._cv.notify_all()
        return n

    def send_first(self, message: p.Message, timeout_s: float = 3.0) -> int:
        """Queue `message` ahead of every frame not yet acknowledged: it takes the oldest one's
        seq and the others move up by one (re-encoded, then resent go-back-N). For a RESUME that
        must reach a board holding for host silence while a SEGMENT that found its queue full
        (NAK QUEUE_FULL, seq not consumed) blocks everything behind it. Safe because the board
        has processed none of those frames, or, if an ACK was lost, it sees the renumbered ones
        as duplicates (seq, and segment id for SEGMENTs) and answers without acting again."""
        with self._cv:
            self._check()
            if not self._unacked:
                return self._queue(message)
            frames = list(self._unacked)
            seq = frames[0].seq
            n = self._next_n
            self._next_n += 1
            first = _Pending(n, seq, message, p.encode(seq, message))
            for f in frames:
                f.seq = (f.seq + 1) % 256
                f.wire = p.encode(f.seq, f.message)
                f.writes = 0  # as new frames: no round-trip sample from them
                if f.n in self._seq_of:
                    self._seq_of[f.n] = f.seq
            self._next_seq = (self._next_seq + 1) % 256
            self._unacked.appendleft(first)
            self._send_from = 0
            self._flag_next = True
            self.stats.frames_sent += 1
            self._cv.notify_all()
            return n

    def _take_refusal(self, n: int) -> None:
        err = self._refused.pop(n, None)
        if err is not None:
            raise err

    def wait(self, n: int, timeout_s: float = 5.0, cancel: threading.Event | None = None) -> None:
        """Wait until frame `n` is answered; raises its refusal (once), a restart, or a stall."""
        start = time.monotonic()
        with self._cv:
            while self._pending_through(n):
                self._check()
                if cancel is not None and cancel.is_set():
                    raise Cancelled()
                waited = time.monotonic() - max(start, self._last_progress)
                if waited > timeout_s:
                    raise self._stall("no answer", waited)
                self._cv.wait(0.01)
            self._take_refusal(n)
            if self._error:
                raise self._error

    def flush(self, timeout_s: float = 5.0, cancel: threading.Event | None = None) -> None:
        """Wait until every frame sent so far has been answered (refusals stay with their
        frames: see `refusal`)."""
        with self._cv:
            last = self._next_n - 1
        self.wait_answered(last, timeout_s, cancel)

    def wait_answered(
        self, n: int, timeout_s: float = 5.0, cancel: threading.Event | None = None
    ) -> None:
        """Like `wait`, but leaves a refusal of frame `n` in place."""
        start = time.monotonic()
        with self._cv:
            while self._pending_through(n):
                self._check()
                if cancel is not None and cancel.is_set():
                    raise Cancelled()
                waited = time.monotonic() - max(start, self._last_progress)
                if waited > timeout_s:
                    raise self._stall("no answer", waited)
                self._cv.wait(0.01)

    def refusal(self, lo: int, hi: int) -> LinkError | None:
        """The first refusal of a frame numbered lo..hi, taken (reported once)."""
        with self._cv:
            for n in sorted(k for k in self._refused if lo <= k <= hi):
                return self._refused.pop(n)
        return None

    def mark_progress(self) -> None:
        """Count stall deadlines from now (a new stream starts)."""
        with self._cv:
            self._last_progress = self._last_seg_progress = time.monotonic()

    def since_progress(self, segments: bool = False) -> float:
        """Seconds since a frame (with `segments`: a SEGMENT) was last acknowledged."""
        ref = self._last_seg_progress if segments else self._last_progress
        return time.monotonic() - ref

    def stall_error(self, what: str, segments: bool = False) -> LinkStalled:
        """The stall, with its cause, as `send` would raise it now."""
        with self._cv:
            return self._stall(what, self.since_progress(segments))

    def unanswered_segments(self) -> int:
        with self._cv:
            return sum(1 for f in self._unacked if f.is_segment)

    def _pending_through(self, n: int) -> bool:
        """Is any frame numbered <= n still unanswered? (Frame numbers are not in queue order
        after `send_first`, so this looks at the queue itself.)"""
        return any(f.n <= n for f in self._unacked)

    def sync(self, timeout_s: float = 2.0) -> p.Hello:
        """Resynchronise sequence numbers; returns the board's HELLO (reason 1). Frames not yet
        acknowledged are dropped (answered as nothing)."""
        deadline = time.monotonic() + timeout_s
        with self._cv:
            self._drop_unacked()
            self._restart = None
        while True:
            sent = time.monotonic()
            with self._cv:
                seq = self._next_seq
                self._raw.append(bytes([p.FLAG]) + p.encode(seq, p.Sync()))
                self._cv.notify_all()
                hello = self._wait_hello_locked(min(0.25, timeout_s), since=sent, reason=1)
                if hello is not None:
                    self._next_seq = (seq + 1) % 256
                    self.session_open = True
                    self._last_progress = self._last_seg_progress = time.monotonic()
                    return hello
            if time.monotonic() > deadline:
                raise LinkError(f"no answer to SYNC from {self.port} in {timeout_s:.1f} s")

    def _drop_unacked(self) -> None:
        self._unacked.clear()
        self._send_from = 0
        self._flag_next = True

    # -- waiting for things the board sends ----------------------------------------------------

    def _wait_hello_locked(self, timeout_s: float, since: float, reason: int | None):
        deadline = time.monotonic() + timeout_s
        while True:
            if self._error:
                raise self._error
            for t, h in self._hellos:
                if t >= since and (reason is None or h.reason == reason):
                    return h
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            self._cv.wait(min(left, 0.02))

    def wait_hello(self, timeout_s: float, since: float = 0.0, reason: int | None = 0):
        """The first HELLO received at or after `since` (monotonic), or None after timeout."""
        with self._cv:
            hello = self._wait_hello_locked(timeout_s, since, reason)
            if hello is not None and hello.reason == 0:
                self._next_seq = 0  # a board fresh from reset expects SEQ 0
                self._drop_unacked()
                self._restart = None
                self._uptime_ms = None
                self.session_open = True
            return hello

    def request_status(
        self, timeout_s: float = 2.0, cancel: threading.Event | None = None
    ) -> p.Status:
        """Ask for STATUS and return the answer to this very request (its `expected_seq` is the
        request's seq + 1: an answer to an earlier probe still in flight is not taken for it),
        asking again when an answer is lost. Raises a stall with its cause after `timeout_s`
        without one."""
        start = time.monotonic()
        while True:
            n = self.send(p.StatusReq(), timeout_s=timeout_s, cancel=cancel)
            ask_until = time.monotonic() + max(0.1, 3 * self._rto)
            with self._cv:
                want = (self._seq_of.get(n, -2) + 1) % 256
                while True:
                    self._check()
                    st = self._statuses.get(want)
                    if st is not None and st[0] >= n:
                        return st[1]
                    now = time.monotonic()
                    if now > ask_until:
                        break
                    if now - start > timeout_s:
                        raise self._stall("no STATUS", now - start)
                    self._cv.wait(0.01)
                if time.monotonic() - start > timeout_s:
                    raise self._stall("no STATUS", time.monotonic() - start)

    def restart_pending(self) -> BoardRestarted | None:
        """A restart not yet reported, taken."""
        with self._cv:
            err, self._restart = self._restart, None
            return err

    pending_error = restart_pending  # the old name

    @property
    def next_seq(self) -> int:
        """The sequence number the next frame will carry."""
        return self._next_seq

    @property
    def last_status(self) -> p.Status | None:
        return self._status

    # -- reading --------------------------------------------------------------------------------

    def _fail(self, err: LinkError) -> None:
        with self._cv:
            if self._error is None:
                self._error = err
            self._cv.notify_all()

    def _read_loop(self) -> None:
        raise_thread_priority()
        decoder = p.FrameDecoder()
        while self._running:
            try:
                data = self._serial.read(max(1, self._serial.in_waiting))
            except (serial.SerialException, OSError, TypeError, ValueError) as e:
                if self._running:
                    self._fail(LinkError(f"the board on {self.port} went away: {_one_line(e)}"))
                return
            now = time.monotonic()
            if data:
                self._last_bytes = now
                for item in decoder.feed(data):
                    if isinstance(item, p.BadFrame):
                        self.stats.bad_frames += 1
                        self.trace.append((now, f"in  bad {item.reason} {item.raw[:12].hex()}"))
                    else:
                        self.trace.append((now, f"in  {item.seq} {item.message}"))
                        self._on_frame(item, now)
            self._check_timeout(now)

    def _rto_s(self) -> float:
        return min(RTO_MAX_S, self._rto * self._backoff)

    def _check_timeout(self, now: float) -> None:
        with self._cv:
            if self._resync_pending and now - self._last_resync > 0.1:
                self._resync(now)
            if not self._unacked or self._send_from == 0:
                return
            oldest = self._unacked[0]
            if oldest.writes == 0:
                return
            self.stats.longest_ack_wait_s = max(
                self.stats.longest_ack_wait_s, now - oldest.first_sent
            )
            if now - oldest.sent_at > self._rto_s():
                self.stats.timeouts += 1
                self._backoff = min(self._backoff * 2, 8.0)
                self._go_back(0, now)

    def _go_back(self, index: int, now: float) -> None:
        """Go-back-N: the writer writes every unacknowledged frame from `index` on again, in
        order, after a flag."""
        if index < self._send_from:
            self._send_from = index
            self._flag_next = True
            for f in list(self._unacked)[index:]:
                f.sent_at = now  # not again before this round is out
            self._cv.notify_all()

    def _index_of(self, seq: int) -> int | None:
        for i, f in enumerate(self._unacked):
            if f.seq == seq:
                return i
        return None

    def _ack_through(self, seq: int, now: float) -> bool:
        """Cumulative: frames up to and including `seq` are done."""
        idx = self._index_of(seq)
        if idx is None:
            return False
        for _ in range(idx + 1):
            done = self._unacked.popleft()
            self.stats.longest_ack_wait_s = max(
                self.stats.longest_ack_wait_s, now - done.first_sent
            )
            if done.writes == 1 and done.first_sent:
                self._sample_rtt(now - done.first_sent)
            if done.is_segment:
                self._last_seg_progress = now
        self._send_from = max(0, self._send_from - (idx + 1))
        self._last_progress = now
        self._backoff = 1.0
        return True

    def _sample_rtt(self, rtt: float) -> None:
        # RFC 6298 smoothing; the timeout is srtt + 4 rttvar, kept in [RTO_MIN_S, RTO_MAX_S]
        if self._srtt is None:
            self._srtt, self._rttvar = rtt, rtt / 2
        else:
            self._rttvar = 0.75 * self._rttvar + 0.25 * abs(self._srtt - rtt)
            self._srtt = 0.875 * self._srtt + 0.125 * rtt
        self._rto = min(RTO_MAX_S, max(RTO_MIN_S, self._srtt + 4 * self._rttvar))
        self.stats.rtt_s = self._srtt

    def _expects(self, e: int, now: float) -> None:
        """The board says it expects seq `e` next (every frame before it is done): resend from
        there, unless that frame went out too recently for the board to have seen it yet."""
        idx = self._index_of(e)
        if idx is None:
            if e == self._next_seq:
                if self._unacked:
                    self._ack_through(self._unacked[-1].seq, now)
            else:
                self._desync(now)
            return
        if idx:
            self._ack_through(self._unacked[idx - 1].seq, now)
            idx = 0
        if idx >= self._send_from:
            return  # not written yet (or being rewritten now)
        f = self._unacked[idx]
        if now - f.sent_at > max(0.01, (self._srtt or 0.01) * 1.5):
            self._go_back(idx, now)

    def _desync(self, now: float) -> None:
        """The board expects a seq the host never sent or long since had acknowledged: it
        restarted (its HELLO lost) or the counters slipped. SYNC back to the host's count."""
        self._resync_pending = True
        if now - self._last_resync > 0.1:
            self._resync(now)

    def _resync(self, now: float) -> None:
        # SYNC(s) makes the board expect s + 1: the oldest frame not yet acknowledged (or the
        # next one), so go-back-N carries on from there
        first = self._unacked[0].seq if self._unacked else self._next_seq
        self._raw.append(bytes([p.FLAG]) + p.encode((first - 1) % 256, p.Sync()))
        self._go_back(0, now)
        self._resync_pending = False
        self._last_resync = now
        self.stats.resyncs += 1
        if len(self._unacked) < self.window:
            self._queue(p.StatusReq())  # its uptime tells a restart from a slip
        self._cv.notify_all()

    def _restarted(self, hello: p.Hello | None, how: str) -> None:
        if self._restart is None:
            self._restart = BoardRestarted(hello, how)
        self.expect_armed = False
        self._uptime_ms = None
        for f in self._unacked:
            self._refused[f.n] = self._restart  # the calls waiting for these hear of it
        self._drop_unacked()
        self._credit = 1

    def _on_frame(self, frame: p.Frame, now: float) -> None:
        msg = frame.message
        self.stats.frames_received += 1
        with self._cv:
            self._last_rx = now
            # the board numbers its own frames from 0 at boot and never resends one, and the
            # wire keeps their order: a number that goes back means it started again
            last, self._board_seq = self._board_seq, frame.seq
            # ...unless 128 or more of its frames may have been lost since the last one heard
            # (the numbers wrap at 256): the board answers at most one frame per frame it
            # receives, and a frame is at least 6 bytes, so the bytes written since tell. Past
            # that, a SYNC and a STATUS (its uptime) tell a restart from a long loss
            may_have_missed = self._bytes_since_rx // 6
            self._bytes_since_rx = 0
            if (
                last is not None
                and 1 <= (last - frame.seq) % 256 <= 127
                and self.session_open
                and not (isinstance(msg, p.Hello) and msg.reason == 0)
            ):
                if may_have_missed < 128:
                    self._restarted(None, "its frame numbers starting again")
                self._desync(now)
            state = getattr(msg, "state", None)
            if state is not None:
                self.board_state = state
                if state == DISARMED and self.expect_armed:
                    self._restarted(None, f"a {type(msg).__name__.upper()} saying DISARMED")
                    self._desync(now)
                    self._cv.notify_all()
                    return
            if isinstance(msg, p.Ack):
                self._credit = msg.credit
                self._ack_through(msg.seq, now)
                if msg.flags & ACK_DUP_SEQ:
                    self._expects((msg.seq + 1) % 256, now)
            elif isinstance(msg, p.Reject):
                idx = self._index_of(msg.seq)
                if idx is not None:
                    err = Rejected(msg)
                    self._refused[self._unacked[idx].n] = err
                    self._last_refusal = (now, err)
                    for k in sorted(self._refused)[:-64]:
                        del self._refused[k]
                    self._ack_through(msg.seq, now)
                self._credit = msg.credit
            elif isinstance(msg, p.Nak):
                self.stats.naks_received += 1
                self._last_nak = (now, msg.code)
                self._credit = msg.credit
                idx = self._index_of(msg.expected)
                if idx:
                    self._ack_through(self._unacked[idx - 1].seq, now)
                if msg.code == NAK_QUEUE_FULL and idx is not None:
                    # let the queue drain a servo frame or two, then the timeout resends
                    for f in self._unacked:
                        f.sent_at = now - self._rto_s() + 0.04
                elif msg.expected == self._next_seq and not self._unacked:
                    pass  # a stale NAK: everything it asks for is already answered
                else:
                    self._expects(msg.expected, now)
            elif isinstance(msg, p.Hello):
                self._hellos.append((now, msg))
                del self._hellos[:-8]
                if msg.reason == 0 and self.session_open:
                    self._restarted(msg, "its boot HELLO")
                    self._next_seq = 0
            elif isinstance(msg, p.Status):
                if self._uptime_ms is not None and msg.uptime_ms < self._uptime_ms:
                    self._restarted(None, "its uptime going back in STATUS")
                self._uptime_ms = msg.uptime_ms
                self._status_count += 1
                self._status = msg
                # the STATUS_REQ it answers is the newest one with seq expected_seq - 1
                asked = [k for k, v in self._seq_of.items() if (v + 1) % 256 == msg.expected_seq]
                self._statuses[msg.expected_seq] = (max(asked) if asked else 0, msg)
            self._cv.notify_all()

    def close(self) -> None:
        self._running = False
        with self._cv:
            self._cv.notify_all()
        self._reader.join(timeout=1)
        self._writer.join(timeout=1)
        try:
            self._serial.close()
        except (serial.SerialException, OSError):
            pass

    def __enter__(self) -> Link:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _one_line(e: BaseException) -> str:
    text = str(e).strip().splitlines()
    return text[0] if text else type(e).__name__
