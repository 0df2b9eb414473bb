"""A seeded fault-injecting proxy between the host and a board: drops, bit flips, duplicates and
delays, in both directions; per byte, or per frame (whole frames lost, as a USB link loses
packets; frames of chosen types dropped, e.g. the board's boot HELLO).

The proxy makes a pty of its own for the host (`proxy.port`) and opens the board's port only when
the host opens that pty, so the board's DTR reset on open (real or emulated) happens just as it
would without the proxy, and closes it when the host closes. Same seed, same faults.

The proxy stands for the wire, so it runs in a process of its own (`python -m hil.proxy`, at the
lowest real-time priority where the OS allows it): in the host's process it would share that
process's GIL, and every garbage collection, numpy call or descheduled thread of the host would
hold the wire still, a latency no USB cable adds. `FaultProxy` starts and drives that process
through one line of control on its stdin (`faults JSON`, `stats`, `priority`, `quit`).
"""

from __future__ import annotations

import json
import os
import queue
import random
import select
import subprocess
import sys
import threading
import time
import tty
from collections import deque
from dataclasses import asdict, dataclass, field
from pathlib import Path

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


def _faults_to_json(f: Faults) -> dict:
    d = asdict(f)
    d["drop_types"] = sorted(f.drop_types)
    return d


def _faults_from_json(d: dict) -> Faults:
    return Faults(**{**d, "drop_types": frozenset(d.get("drop_types", ()))})


def _stats_from_json(d: dict) -> ProxyStats:
    return ProxyStats(DirectionStats(**d["to_board"]), DirectionStats(**d["to_host"]))


class _Wire:
    """The proxy itself: runs in the proxy's own process (`serve`)."""

    def __init__(self, config: dict) -> None:
        self.board_port = config["board_port"]
        self.baud = config["baud"]
        self.stats = ProxyStats()
        rng = random.Random(config["seed"])
        to_board = _faults_from_json(config["to_board"])
        to_host = _faults_from_json(config["to_host"])
        self._down = _Direction(to_board, random.Random(rng.random()), self.stats.to_board)
        self._up = _Direction(to_host, random.Random(rng.random()), self.stats.to_host)
        self._master, slave = os.openpty()
        self.port = os.ttyname(slave)
        tty.setraw(slave)
        os.close(slave)
        os.set_blocking(self._master, False)
        self._board: serial.Serial | None = None
        self.error: str | None = None
        self._control = b""

    def _open_board(self) -> None:
        self._board = serial.Serial(self.board_port, self.baud, timeout=0)
        self._down.queue.clear()
        self._up.queue.clear()

    def _close_board(self) -> None:
        if self._board is not None:
            self._board.close()
            self._board = None

    def _answer(self, line: str) -> None:
        sys.stdout.write(line + "\n")
        sys.stdout.flush()

    def _on_control(self) -> bool:
        """Handle the control lines waiting on stdin; False once told to quit (or stdin closed:
        the process that started the proxy is gone)."""
        chunk = os.read(0, 65536)
        if not chunk:
            return False
        self._control += chunk
        while b"\n" in self._control:
            raw, self._control = self._control.split(b"\n", 1)
            word, _, arg = raw.decode().strip().partition(" ")
            if word == "faults":
                d = json.loads(arg)
                if d.get("to_board") is not None:
                    self._down.faults = _faults_from_json(d["to_board"])
                if d.get("to_host") is not None:
                    self._up.faults = _faults_from_json(d["to_host"])
                self._answer("OK")
            elif word == "stats":
                self._answer("STATS " + json.dumps(asdict(self.stats)))
            elif word == "priority":
                policy = os.sched_getscheduler(0) & ~getattr(os, "SCHED_RESET_ON_FORK", 0)
                self._answer(f"PRIORITY {policy} {os.sched_getparam(0)[0]}")
            elif word == "quit":
                self._answer("STATS " + json.dumps(asdict(self.stats)))
                return False
            else:
                self._answer(f"ERR unknown command {word!r}")
        return True

    def run(self) -> None:
        poller = select.poll()
        poller.register(self._master, select.POLLIN)
        host_open = False
        while True:
            now = time.monotonic()
            waits = [r for r in (self._down.next_release(), self._up.next_release()) if r]
            timeout_ms = 2 if not waits else max(0, min(2, int((min(waits) - now) * 1000)))
            fds = [0, self._master]
            if self._board is not None and self.error is None:
                fds.append(self._board.fileno())
            ready, _, _ = select.select(fds, [], [], timeout_ms / 1000)
            if 0 in ready and not self._on_control():
                break
            if self.error is not None:
                continue  # the board port failed: only the control channel is served
            try:
                host_open = self._forward(poller, ready, host_open)
            except (OSError, ValueError, serial.SerialException) as e:
                self.error = f"proxy: the board port {self.board_port} failed: {e}"
                self._answer("ERROR " + self.error)
                self._close_board()
        self._close_board()
        os.close(self._master)

    def _forward(self, poller, ready, host_open: bool) -> bool:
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
        return host_open


def serve(config: dict) -> None:
    """The proxy process: raise its own priority, make the pty, say `PTY path`, forward."""
    from hil.link import raise_thread_priority

    # the wire must not lag on a busy host: real time where allowed (one thread: the process)
    raise_thread_priority()
    wire = _Wire(config)
    wire._answer(f"PTY {wire.port}")
    wire.run()


class FaultProxy:
    """Use as a context manager; open `proxy.port` where the board's port would be opened. The
    proxy runs in its own process; `stats` asks it for its counters (after `close`, the last)."""

    def __init__(
        self,
        board_port: str,
        *,
        seed: int = 0,
        to_board: Faults = Faults(),
        to_host: Faults = Faults(),
        baud: int = BAUD,
        start_timeout_s: float = 10.0,
    ) -> None:
        self.board_port = board_port
        self.baud = baud
        self.error: str | None = None
        self._final: ProxyStats | None = None
        config = {
            "board_port": board_port,
            "seed": seed,
            "baud": baud,
            "to_board": _faults_to_json(to_board),
            "to_host": _faults_to_json(to_host),
        }
        env = dict(os.environ)
        repo = str(Path(__file__).resolve().parents[1])
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [repo, env.get("PYTHONPATH")]))
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "hil.proxy", json.dumps(config)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            bufsize=1,
            env=env,
        )
        self._lines: queue.Queue[str] = queue.Queue()
        self._lock = threading.Lock()
        threading.Thread(target=self._read_stdout, name="fault-proxy-ctl", daemon=True).start()
        line = self._next_line(start_timeout_s)
        if not line.startswith("PTY "):
            self.close()
            raise RuntimeError(f"the fault proxy did not start: {line or 'it exited'}")
        self.port = line.split(" ", 1)[1]

    def _read_stdout(self) -> None:
        for line in self._proc.stdout:
            line = line.strip()
            if line.startswith("ERROR "):
                self.error = line[6:]
            else:
                self._lines.put(line)
        self._lines.put("")

    def _next_line(self, timeout_s: float) -> str:
        try:
            line = self._lines.get(timeout=timeout_s)
        except queue.Empty:
            return ""
        if not line:
            self._lines.put("")  # stay at end of file
        return line

    def _command(self, line: str, timeout_s: float = 5.0) -> str:
        with self._lock:
            if self._proc.poll() is not None:
                raise RuntimeError("the fault proxy is not running")
            self._proc.stdin.write(line + "\n")
            self._proc.stdin.flush()
            answer = self._next_line(timeout_s)
        if not answer or answer.startswith("ERR"):
            raise RuntimeError(f"fault proxy: {line.split()[0]!r} -> {answer or 'no answer'}")
        return answer

    @property
    def stats(self) -> ProxyStats:
        if self._final is not None:
            return self._final
        return _stats_from_json(json.loads(self._command("stats").split(" ", 1)[1]))

    def priority(self) -> tuple[int, int]:
        """The proxy process's scheduling policy and priority (os.SCHED_*, sched_priority)."""
        _, policy, prio = self._command("priority").split()
        return int(policy), int(prio)

    @property
    def pid(self) -> int:
        return self._proc.pid

    def set_faults(self, *, to_board: Faults | None = None, to_host: Faults | None = None) -> None:
        """Change the faults in mid-session (e.g. start dropping the boot HELLO now); in force
        when this returns."""
        d = {
            "to_board": _faults_to_json(to_board) if to_board is not None else None,
            "to_host": _faults_to_json(to_host) if to_host is not None else None,
        }
        self._command("faults " + json.dumps(d))

    def close(self) -> None:
        if self._proc.poll() is None:
            try:
                answer = self._command("quit")
                self._final = _stats_from_json(json.loads(answer.split(" ", 1)[1]))
                self._proc.wait(timeout=3)
            except (OSError, RuntimeError, ValueError, subprocess.TimeoutExpired):
                self._proc.kill()
                self._proc.wait()
        for f in (self._proc.stdin, self._proc.stdout):
            try:
                f.close()
            except OSError:
                pass

    def __enter__(self) -> FaultProxy:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


if __name__ == "__main__":
    serve(json.loads(sys.argv[1]))
