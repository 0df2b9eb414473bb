"""One board connection for the app: the simulated Uno (`sim`) or a serial port.

Plain code the app's thread workers call: `connect`, `arm`, `send` (blocks while segments go out),
`poll` (one STATUS: the telemetry), `stop` (the real-time STOP byte; safe from any thread while
`send` runs, the link serialises writes), `close`, and `shutdown`: every way out of the app ends
there (quit, Ctrl-C, SIGTERM, SIGHUP, a worker that raised): STOP reaches the board whatever it
was doing, the session's recording is closed complete, then the port. Every failure is raised
as `BoardSessionError` with a one-line message.

The session also holds the `cell` it drives (esaco_tui.data.runs.Cell): the scenario shown when
the operator connected or armed; a motion is sent only when it was verified in that cell.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import numpy as np

SIM = "sim"


class BoardSessionError(RuntimeError):
    """A board action failed; the message is one line for the user."""


@dataclass(frozen=True)
class Telemetry:
    state: str
    last_error: str
    queue_fill: int
    queue_depth: int
    q_deg: tuple[float, ...]  # six joints and the gripper
    segments_executed: int
    segments_queued: int
    frames_ok: int
    bad_crc: int
    naks: int
    frames_sent: int
    resends: int
    timeouts: int
    uptime_ms: int
    at: float  # monotonic time of the reading
    pose_known: bool = False  # the board knows its pose: an ARM ramps from `q_deg` (unchecked)


def list_targets() -> list[tuple[str, str]]:
    """(label, target) pairs: the simulated Uno first, then pyserial's list_ports."""
    out = [("simulated Uno (sim)", SIM)]
    try:
        from serial.tools import list_ports

        for p in sorted(list_ports.comports(), key=lambda p: p.device):
            out.append((f"{p.device} {p.description}", p.device))
    except (ImportError, OSError):  # no pyserial, or a broken enumeration: sim still listed
        pass
    return out


def _errors():
    from hil.board import BoardError
    from hil.link import LinkError
    from hil.protocol import ProtocolError
    from hil.sim import SimError

    return (BoardError, LinkError, SimError, ProtocolError, OSError, ValueError)


class BoardSession:
    def __init__(self) -> None:
        self.rig = None
        self.board = None
        self.target: str | None = None
        self.cell = None  # esaco_tui.data.runs.Cell the board stands in (bound at connect/arm)
        self.recording = None  # esaco_tui.data.recording.BoardRecording, while recording
        self._lock = threading.Lock()  # connect/close against poll

    @property
    def connected(self) -> bool:
        return self.board is not None

    def _call(self, what: str, fn, *args, **kw):
        try:
            return fn(*args, **kw)
        except _errors() as e:
            raise BoardSessionError(f"{what}: {e}") from None

    def connect(self, target: str = SIM):
        """Open the target (starting the simulated Uno for `sim`); returns the board's HELLO."""
        from hil.board import Board
        from hil.rig import Rig

        self.close()
        with self._lock:
            if target == SIM:
                rig = self._call("cannot start the simulated Uno", Rig, SIM)
                try:
                    board = self._call(f"cannot connect to {rig.port}", rig.connect)
                except BoardSessionError:
                    rig.close()
                    raise
                self.rig = rig
            else:
                board = self._call(f"cannot connect to {target}", Board.connect, target)
            self.board = board
            self.target = target
            return board.hello

    def _need(self):
        if self.board is None:
            raise BoardSessionError("no board connected: connect first")
        return self.board

    def arm(self, q_deg=None, gripper_deg: float = 45.0) -> None:
        b = self._need()
        q = np.zeros(6) if q_deg is None else np.asarray(q_deg, float)
        self._call("arm failed", b.arm, q, gripper_deg)

    def send(self, t_s, q_deg, gripper_deg: float = 45.0, *, cancel=None, progress=None):
        """Stream a trajectory; returns once every segment is acknowledged (the board then runs
        its queue). `cancel` (a threading.Event) set meanwhile sends STOP and ends the stream;
        `progress` gets hil's StreamProgress a few times a second. Returns hil's StreamReport."""
        b = self._need()
        return self._call(
            "send failed",
            b.stream,
            t_s,
            q_deg,
            gripper_deg,
            wait=False,
            cancel=cancel,
            progress=progress,
        )

    def poll(self) -> Telemetry:
        from hil.board import STATUS_POSE_KNOWN

        with self._lock:
            b = self._need()
            st = self._call("telemetry failed", b.status)
            # A board that held for host silence while it ran its queue (a send streams with
            # wait=False: nothing else watches it then) goes on once the host is back, as a
            # stream of `esaco hil stream` does; an operator's HOLD stays held.
            held = st.state_name == "HOLD" and st.error_name == "TIMEOUT_HOLD"
            if held and self._call("resume failed", b.resume_after_silence_hold):
                st = self._call("telemetry failed", b.status)
            s = b.link.stats
            return Telemetry(
                state=st.state_name,
                last_error=st.error_name,
                queue_fill=st.queue_fill,
                queue_depth=b.hello.queue_depth,
                q_deg=tuple(v / 10 for v in st.q_ddeg),
                segments_executed=st.segments_executed,
                segments_queued=st.segments_queued,
                frames_ok=st.frames_ok,
                bad_crc=st.bad_crc,
                naks=st.naks,
                frames_sent=s.frames_sent,
                resends=s.resends,
                timeouts=s.timeouts,
                uptime_ms=st.uptime_ms,
                at=time.monotonic(),
                pose_known=bool(st.flags & STATUS_POSE_KNOWN),
            )

    def known_pose(self) -> np.ndarray | None:
        """The board's commanded pose (6 joints, degrees) when it knows it, else None
        (hil.board.known_pose: an ARM elsewhere would ramp from it along an unchecked line)."""
        from hil.board import known_pose

        with self._lock:
            b = self._need()
            return self._call("STATUS failed", known_pose, b)

    def stop(self) -> None:
        b = self._need()
        self._call("STOP failed", b.stop)

    def shutdown(self, why: str) -> str | None:
        """STOP the board (whatever it was doing), close the recording complete, close the port.
        Safe from any thread and idempotent; returns the recording's path, if one was closed.
        Only SIGKILL skips this: then the firmware's host-silence HOLD (250 ms) ends the motion."""
        board = self.board
        if board is not None:
            try:
                board.stop()  # three bytes written at once, past anything queued
            except _errors():
                pass  # the port is gone: nothing more can reach the board
        rec, self.recording = self.recording, None
        path = None
        if rec is not None:
            try:
                if board is not None:
                    rec.event(f"STOP sent: {why}", "WARN")
                path = rec.close()
            except Exception:  # noqa: BLE001 - closing on the way out: the STOP above is what counts
                pass
        self.close()
        return None if path is None else str(path)

    def close(self) -> None:
        with self._lock:
            board, rig = self.board, self.rig
            self.board = self.rig = None
            self.target = None
            self.cell = None
        for thing in (board, rig):
            if thing is not None:
                try:
                    thing.close()
                except _errors():  # closing what already failed: the first error was shown
                    pass
