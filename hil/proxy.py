"""A seeded fault-injecting proxy between the host and a board: drops, bit flips, duplicates and
delays, in both directions; per byte, or per frame (whole frames lost, as a USB link loses
packets; frames of chosen types dropped, e.g. the board's boot HELLO).

The proxy makes a pty of its own for the host (`proxy.port`) and opens the board's port only when
the host opens that pty, so the board's DTR reset on open (real or emulated) happens just as it
would without the proxy, and closes it when the host closes. Same seed, same faults.
"""

from __future__ import annotations

import os
import random
import select
import threading
import time
import tty
from collections import deque
from dataclasses import dataclass, field

import serial

BAUD = 250000


@dataclass(frozen=True)
class Faults:
    """Per-byte probabilities for one direction; a delay holds the stream for up to delay_max_s."""

    drop: float = 0.0
    flip: float = 0.0
    duplicate: float = 0.0
    delay: float = 0.0
    delay_max_s: float = 0.0
    frame_drop: float = 0.0  # probability that a whole frame (flag to flag) is lost
    drop_types: frozenset[int] = frozenset()  # frame TYPE bytes always dropped

    @property
    def per_frame(self) -> bool:
        return bool(self.frame_drop or self.drop_types)


@dataclass
class DirectionStats:
    frames_in: int = 0
    frames_dropped: int = 0
    bytes_in: int = 0
    bytes_out: int = 0
    dropped: int = 0
    flipped: int = 0
    duplicated: int = 0
    delayed: int = 0


@dataclass
class ProxyStats:
    to_board: DirectionStats = field(default_factory=DirectionStats)
    to_host: DirectionStats = field(default_factory=DirectionStats)


class _Direction:
    def __init__(self, faults: Faults, rng: random.Random, stats: DirectionStats):
        self.faults = faults
        self.rng = rng
        self.stats = stats
        self.queue: deque[tuple[float, bytes]] = deque()
        self.release_at = 0.0
        self.pending = bytearray()  # per-frame mode: the frame being received

    def _frames(self, data: bytes) -> bytes:
        """Per-frame faults: the bytes of each frame are held until its closing flag, then
        passed or dropped whole (the flag stays, so the next frame is not merged into it).
        STOP bytes, which are never inside a frame, pass at once."""
        f, rng, st = self.faults, self.rng, self.stats
        out = bytearray()
        for b in data:
            if b == STOP:
                out.append(b)
            elif b == FLAG:
                body, self.pending = self.pending, bytearray()
                if body:
                    st.frames_in += 1
                    typ = _frame_type(body)
                    if typ in f.drop_types or (f.frame_drop and rng.random() < f.frame_drop):
                        st.frames_dropped += 1
                        body = bytearray()
                out += body
                out.append(b)
            else:
                self.pending.append(b)
        return bytes(out)

    def push(self, data: bytes, now: float) -> None:
        f, rng, st = self.faults, self.rng, self.stats
        if f.per_frame:
            data = self._frames(data)
        out = bytearray()
        for b in data:
            st.bytes_in += 1
            if f.drop and rng.random() < f.drop:
                st.dropped += 1
                continue
            if f.flip and rng.random() < f.flip:
                b ^= 1 << rng.randrange(8)
                st.flipped += 1
            out.append(b)
            if f.duplicate and rng.random() < f.duplicate:
                out.append(b)
                st.duplicated += 1
        if f.delay and rng.random() < f.delay * max(1, len(data)):
            st.delayed += 1
            self.release_at = max(self.release_at, now + rng.uniform(0, f.delay_max_s))
        self.release_at = max(self.release_at, now)
        if out:
            self.queue.append((self.release_at, bytes(out)))

    def due(self, now: float) -> bytes:
        chunks = []
        while self.queue and self.queue[0][0] <= now:
            chunks.append(self.queue.popleft()[1])
        data = b"".join(chunks)
        self.stats.bytes_out += len(data)
        return data

    def next_release(self) -> float | None:
        return self.queue[0][0] if self.queue else None


FLAG, ESC, ESC_MASK, STOP = 0x7E, 0x7D, 0x23, 0x18  # firmware/PROTOCOL.md section 2


def _frame_type(body: bytes) -> int | None:
    """The TYPE byte (the third unstuffed byte) of a frame's stuffed body, if it has one."""
    out = bytearray()
    it = iter(body)
    for b in it:
        out.append((next(it, 0) ^ ESC_MASK) if b == ESC else b)
        if len(out) == 3:
            return out[2]
    return None


class FaultProxy:
    """Use as a context manager; open `proxy.port` where the board's port would be opened."""

    def __init__(
        self,
        board_port: str,
        *,
        seed: int = 0,
        to_board: Faults = Faults(),
        to_host: Faults = Faults(),
        baud: int = BAUD,
    ) -> None:
        self.board_port = board_port
        self.baud = baud
        self.stats = ProxyStats()
        rng = random.Random(seed)
        self._down = _Direction(to_board, random.Random(rng.random()), self.stats.to_board)
        self._up = _Direction(to_host, random.Random(rng.random()), self.stats.to_host)
        self._master, slave = os.openpty()
        self.port = os.ttyname(slave)
        tty.setraw(slave)
        os.close(slave)
        os.set_blocking(self._master, False)
        self._board: serial.Serial | None = None
        self.error: str | None = None
        self._running = True
        self._thread = threading.Thread(target=self._run, name="fault-proxy", daemon=True)
        self._thread.start()

    def set_faults(self, *, to_board: Faults | None = None, to_host: Faults | None = None) -> None:
        """Change the faults in mid-session (e.g. start dropping the boot HELLO now)."""
        if to_board is not None:
            self._down.faults = to_board
        if to_host is not None:
            self._up.faults = to_host

    def _open_board(self) -> None:
        self._board = serial.Serial(self.board_port, self.baud, timeout=0)
        self._down.queue.clear()
        self._up.queue.clear()

    def _close_board(self) -> None:
        if self._board is not None:
            self._board.close()
            self._board = None

    def _run(self) -> None:
        from hil.link import raise_thread_priority

        raise_thread_priority()  # the proxy stands for the wire: it must not lag on a busy host
        poller = select.poll()
        poller.register(self._master, select.POLLIN)
        host_open = False
        try:
            while self._running:
                now = time.monotonic()
                waits = [r for r in (self._down.next_release(), self._up.next_release()) if r]
                timeout_ms = 2 if not waits else max(0, min(2, int((min(waits) - now) * 1000)))
                fds = [self._master] + ([self._board.fileno()] if self._board else [])
                ready, _, _ = select.select(fds, [], [], timeout_ms / 1000)
                events = dict(poller.poll(0))
                now_open = not (events.get(self._master, 0) & select.POLLHUP)
                if now_open and not host_open:
                    self._open_board()
                elif host_open and not now_open:
                    self._close_board()
                host_open = now_open
                now = time.monotonic()
                if host_open and self._master in ready:
                    try:
                        self._down.push(os.read(self._master, 4096), now)
                    except BlockingIOError:
                        pass
                if self._board is not None and self._board.fileno() in ready:
                    self._up.push(self._board.read(4096), now)
                if self._board is not None:
                    data = self._down.due(now)
                    if data:
                        self._board.write(data)
                else:
                    self._down.queue.clear()  # nowhere to go (and no busy wait on it)
                data = self._up.due(now)
                if data and host_open:
                    try:
                        os.write(self._master, data)
                    except (BlockingIOError, OSError):
                        pass
        except (OSError, ValueError, serial.SerialException) as e:
            self.error = f"proxy: the board port {self.board_port} failed: {e}"
        finally:
            self._close_board()

    def close(self) -> None:
        self._running = False
        self._thread.join(timeout=2)
        os.close(self._master)

    def __enter__(self) -> FaultProxy:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
