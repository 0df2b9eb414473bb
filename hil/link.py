"""The serial link to the board (firmware/PROTOCOL.md section 5): go-back-N over pyserial.

Every frame but SYNC gets a sequence number; at most `window` frames (HELLO `rx_window`) are
unacknowledged and at most `credit` of them are SEGMENTs (free queue slots from the latest ACK,
NAK or REJECT). On NAK(e), or when the oldest frame has waited `rto_s`, every unacknowledged
frame from e on is resent in order. A reader thread decodes what the board sends; any failure of
the port becomes one `LinkError` with a one-line message.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from dataclasses import dataclass, field

import serial

from hil import protocol as p

BAUD = 250000
NAK_QUEUE_FULL = p.ERROR["QUEUE_FULL"]


class LinkError(RuntimeError):
    """The link failed: port gone, board silent, protocol broken. One-line message."""


class BoardRestarted(LinkError):
    """A HELLO with reason 0 arrived mid-session: the board reset and is disarmed."""

    def __init__(self, hello: p.Hello):
        cause = describe_reset(hello.reset_cause)
        super().__init__(
            f"the board restarted (reset cause {cause}); it is disarmed until re-armed"
        )
        self.hello = hello


class NoCredit(LinkError):
    """The board's queue stayed full: no credit for a SEGMENT within the timeout."""


class Rejected(LinkError):
    """The board refused a frame with an error code (REJECT)."""

    def __init__(self, reject: p.Reject):
        code = p.CODES.name("error", reject.code)
        what = f"segment {reject.segment_id}" if reject.segment_id else f"frame seq {reject.seq}"
        detail = f" (joint index {reject.detail})" if reject.detail != 0xFF else ""
        super().__init__(f"the board refused {what}: {code}{detail}")
        self.reject = reject
        self.code = code


def describe_reset(cause: int) -> str:
    names = [n for n, bit in p.CODES.reset.items() if cause & bit]
    return "+".join(names) if names else "none reported"


@dataclass
class LinkStats:
    frames_sent: int = 0
    resends: int = 0
    naks_received: int = 0
    timeouts: int = 0
    bad_frames: int = 0
    frames_received: int = 0
    longest_ack_wait_s: float = 0.0  # longest time the oldest unacknowledged frame waited


@dataclass
class _Pending:
    seq: int
    message: p.Message
    wire: bytes
    first_sent: float
    sent_at: float
    is_segment: bool = field(default=False)


class Link:
    """One open link. `send` queues a frame (blocking while the window or credit is full)."""

    def __init__(
        self,
        port: str,
        *,
        baud: int = BAUD,
        rto_s: float = 0.08,
        window: int = 8,
    ) -> None:
        self.port = port
        self.rto_s = rto_s
        self.window = window
        self.stats = LinkStats()
        self._cv = threading.Condition()
        self._write_lock = threading.Lock()
        self._unacked: deque[_Pending] = deque()
        self._next_seq = 0
        self._credit = 1
        self._error: LinkError | None = None  # fatal: port gone
        self._pending_error: LinkError | None = None  # reported once: restart, reject
        self._hellos: list[tuple[float, p.Hello]] = []
        self._status: p.Status | None = None
        self._status_count = 0
        self._last_resend: dict[int, float] = {}
        self.session_open = False
        self.board_state: int | None = None  # the state the board last reported
        try:
            self._serial = serial.Serial(port, baud, timeout=0.005, write_timeout=2)
        except (serial.SerialException, OSError, ValueError) as e:
            raise LinkError(f"cannot open {port}: {_one_line(e)}") from None
        self._running = True
        self._reader = threading.Thread(target=self._read_loop, name=f"link-{port}", daemon=True)
        self._reader.start()

    # -- writing --------------------------------------------------------------------------------

    def _write(self, data: bytes) -> None:
        try:
            with self._write_lock:
                self._serial.write(data)
        except (serial.SerialException, OSError) as e:
            self._fail(LinkError(f"the board on {self.port} went away: {_one_line(e)}"))
            raise self._error from None

    def _check(self) -> None:
        if self._error:
            raise self._error
        if self._pending_error:
            err, self._pending_error = self._pending_error, None
            raise err

    def _available_credit(self) -> int:
        return self._credit - sum(1 for f in self._unacked if f.is_segment)

    def send(self, message: p.Message, timeout_s: float = 5.0) -> int:
        """Queue one frame; returns its sequence number."""
        is_segment = isinstance(message, p.Segment)
        deadline = time.monotonic() + timeout_s
        last_probe = time.monotonic()
        with self._cv:
            while True:
                self._check()
                room = len(self._unacked) < self.window
                if room and (not is_segment or self._available_credit() > 0):
                    break
                now = time.monotonic()
                if now > deadline:
                    state = p.CODES.name("state", self.board_state or 0)
                    why = (NoCredit, "queue credit") if room else (LinkError, "window")
                    raise why[0](
                        f"no {why[1]} from the board on {self.port} for {timeout_s:.1f} s "
                        f"(board last said {state}, credit {self._credit}, "
                        f"{len(self._unacked)} frames unacknowledged)"
                    )
                if room and not self._unacked and now - last_probe > 0.03:
                    # waiting for queue credit with nothing in flight: ask, which also keeps the
                    # board from its 250 ms silence hold
                    self._queue(p.StatusReq(), now)
                    last_probe = now
                self._cv.wait(0.01)
            return self._queue(message, time.monotonic())

    def _queue(self, message: p.Message, now: float) -> int:
        seq = self._next_seq
        self._next_seq = (seq + 1) % 256
        wire = p.encode(seq, message)
        self._unacked.append(_Pending(seq, message, wire, now, now, isinstance(message, p.Segment)))
        self.stats.frames_sent += 1
        self._write(wire)
        return seq

    def flush(self, timeout_s: float = 5.0) -> None:
        """Wait until every frame sent has been acknowledged."""
        deadline = time.monotonic() + timeout_s
        with self._cv:
            while self._unacked:
                self._check()
                if time.monotonic() > deadline:
                    raise LinkError(
                        f"the board on {self.port} acknowledged nothing for {timeout_s:.1f} s"
                    )
                self._cv.wait(0.01)
            self._check()

    def write_raw(self, data: bytes) -> None:
        """Bytes straight onto the wire, outside the window (diagnostics and fault tests)."""
        self._write(data)

    def pulse_dtr(self) -> None:
        """Drop and raise DTR: on a real Uno this resets the board."""
        try:
            self._serial.dtr = False
            time.sleep(0.05)
            self._serial.dtr = True
        except (serial.SerialException, OSError) as e:
            raise LinkError(f"cannot pulse DTR on {self.port}: {_one_line(e)}") from None

    def send_stop(self, times: int = 3) -> None:
        """The real-time STOP byte, outside any frame, three times (PROTOCOL.md section 3)."""
        self._write(bytes([p.STOP_BYTE]) * times)

    def sync(self, timeout_s: float = 2.0) -> p.Hello:
        """Resynchronise sequence numbers; returns the board's HELLO (reason 1)."""
        deadline = time.monotonic() + timeout_s
        with self._cv:
            self._unacked.clear()
            self._pending_error = None
            while True:
                sent = time.monotonic()
                seq = self._next_seq
                self._write(bytes([p.FLAG]) + p.encode(seq, p.Sync()))
                hello = self._wait_hello_locked(min(0.25, timeout_s), since=sent, reason=1)
                if hello is not None:
                    self._next_seq = (seq + 1) % 256
                    self.session_open = True
                    return hello
                if time.monotonic() > deadline:
                    raise LinkError(f"no answer to SYNC from {self.port} in {timeout_s:.1f} s")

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
                self._unacked.clear()
                self._pending_error = None
                self.session_open = True
            return hello

    def request_status(self, timeout_s: float = 2.0) -> p.Status:
        """Ask for STATUS and return the first one that arrives after asking."""
        deadline = time.monotonic() + timeout_s
        while True:
            with self._cv:
                count = self._status_count
            self.send(p.StatusReq(), timeout_s=max(0.1, deadline - time.monotonic()))
            ask_deadline = min(deadline, time.monotonic() + 0.2)
            with self._cv:
                while self._status_count == count:
                    self._check()
                    if time.monotonic() > ask_deadline:
                        break
                    self._cv.wait(0.01)
                if self._status_count != count:
                    return self._status
            if time.monotonic() > deadline:
                raise LinkError(f"no STATUS from the board on {self.port} in {timeout_s:.1f} s")

    def pending_error(self) -> LinkError | None:
        """A restart or refusal not yet reported, taken (the next send would raise it)."""
        with self._cv:
            err, self._pending_error = self._pending_error, None
            return err

    @property
    def next_seq(self) -> int:
        """The sequence number the next frame will carry."""
        return self._next_seq

    # -- reading --------------------------------------------------------------------------------

    def _fail(self, err: LinkError) -> None:
        with self._cv:
            if self._error is None:
                self._error = err
            self._cv.notify_all()

    def _read_loop(self) -> None:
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
                for item in decoder.feed(data):
                    if isinstance(item, p.BadFrame):
                        self.stats.bad_frames += 1
                    else:
                        self._on_frame(item, now)
            self._check_timeout(now)

    def _check_timeout(self, now: float) -> None:
        with self._cv:
            if not self._unacked:
                return
            oldest = self._unacked[0]
            self.stats.longest_ack_wait_s = max(
                self.stats.longest_ack_wait_s, now - oldest.first_sent
            )
            if now - oldest.sent_at > self.rto_s:
                self.stats.timeouts += 1
                self._resend_all(now)

    def _resend_all(self, now: float) -> None:
        """Go-back-N: every unacknowledged frame again, in order, after a flag."""
        frames = list(self._unacked)
        if not frames:
            return
        for f in frames:
            f.sent_at = now
        self.stats.resends += len(frames)
        try:
            self._write(bytes([p.FLAG]) + b"".join(f.wire for f in frames))
        except LinkError:
            pass

    def _ack_through(self, seq: int, now: float) -> None:
        """Cumulative: frames up to and including `seq` are done."""
        seqs = [f.seq for f in self._unacked]
        if seq not in seqs:
            return
        for _ in range(seqs.index(seq) + 1):
            done = self._unacked.popleft()
            self.stats.longest_ack_wait_s = max(
                self.stats.longest_ack_wait_s, now - done.first_sent
            )

    def _on_frame(self, frame: p.Frame, now: float) -> None:
        msg = frame.message
        self.stats.frames_received += 1
        with self._cv:
            state = getattr(msg, "state", None)
            if state is not None:
                self.board_state = state
            if isinstance(msg, p.Ack):
                self._ack_through(msg.seq, now)
                self._credit = msg.credit
            elif isinstance(msg, p.Reject):
                self._ack_through(msg.seq, now)
                self._credit = msg.credit
                self._pending_error = self._pending_error or Rejected(msg)
            elif isinstance(msg, p.Nak):
                self.stats.naks_received += 1
                self._credit = msg.credit
                seqs = [f.seq for f in self._unacked]
                if msg.expected in seqs:
                    idx = seqs.index(msg.expected)
                    if idx:
                        self._ack_through(seqs[idx - 1], now)
                    if msg.code == NAK_QUEUE_FULL:
                        # let the queue drain one servo frame or two, then the timeout resends
                        for f in self._unacked:
                            f.sent_at = now - self.rto_s + 0.04
                    elif now - self._last_resend.get(msg.expected, 0.0) > 0.015:
                        self._last_resend[msg.expected] = now
                        self._resend_all(now)
                elif msg.expected == self._next_seq:
                    self._unacked.clear()
            elif isinstance(msg, p.Hello):
                self._hellos.append((now, msg))
                del self._hellos[:-8]
                if msg.reason == 0 and self.session_open:
                    self._unacked.clear()
                    self._next_seq = 0
                    self._pending_error = BoardRestarted(msg)
            elif isinstance(msg, p.Status):
                self._status_count += 1
                self._status = msg
            self._cv.notify_all()

    def close(self) -> None:
        self._running = False
        self._reader.join(timeout=1)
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
