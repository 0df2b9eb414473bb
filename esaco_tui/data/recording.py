"""Recording runs and board sessions to Rerun `.rrd` files through `core.recording.Recorder`.

Plain code (no Textual): `recorder_status()` says whether recording is possible and, if not, why
(the recorder or rerun-sdk missing); `record_run` writes one planning run to a new file;
`BoardRecording` is one board session (connect .. disconnect): events, every STATUS as it
arrives, the trajectory sent, and the board's angles at the end. Every call may come from a
worker thread; a lock keeps them in order.
"""

from __future__ import annotations

import importlib
import threading
import time
from datetime import datetime
from pathlib import Path

import numpy as np

NOT_AVAILABLE = "recording not available: core.recording (rerun-sdk) cannot be imported"


class RecordingUnavailable(RuntimeError):
    """Recording was asked for but cannot work here; one-line message."""


def _module():
    try:
        mod = importlib.import_module("core.recording")
    except Exception as e:  # not there yet, or rerun-sdk missing: say which
        raise RecordingUnavailable(f"{NOT_AVAILABLE} ({type(e).__name__}: {e})") from None
    if not hasattr(mod, "Recorder"):
        raise RecordingUnavailable("recording not available: core.recording has no Recorder")
    return mod


def recorder_status() -> str | None:
    """None when recording works, else a one-line reason."""
    try:
        _module()
    except RecordingUnavailable as e:
        return str(e)
    return None


def next_file(folder: str | Path, kind: str, label: str) -> Path:
    """A new file name in `folder` (created if needed): KIND-LABEL-TIMESTAMP.rrd."""
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S-%f")
    safe = "".join(ch if ch.isalnum() or ch in "-_" else "-" for ch in label)
    d = Path(folder).expanduser()
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise RecordingUnavailable(f"cannot create the folder {d}: {e.strerror or e}") from None
    return d / f"{kind}-{safe}-{stamp}.rrd"


def record_run(folder: str | Path, scenario, result) -> Path:
    """Write one planning run (cell, paths, convergence, joints if any) to a new .rrd file."""
    mod = _module()
    path = next_file(folder, "run", f"{result.algorithm}-seed{result.seed}")
    try:
        with mod.Recorder(path, name=f"esaco-tui {scenario.name} {result.algorithm}") as rec:
            rec.cell(scenario)
            rec.plan(result, scenario)
    except mod.RecordingError as e:
        raise RecordingUnavailable(str(e)) from None
    return path


class BoardRecording:
    """One board session in one .rrd file, named after the scenario and the target.

    On one timeline (`time`, seconds since the recording started): the board's HELLO (firmware
    build, limits) first; every STATUS as it arrives (the angles the board reports under
    `board/measured/*`, the queue fill and link counters), each flushed at once; the samples of a
    send under `board/commanded/*` as they are sent, at the time each is due to be reached; every
    event, STOP and alarms (a STOPPED, HOLD or FAULT state) at warning level. So an abrupt exit
    loses at most what was not yet flushed; `close` writes the footer."""

    WARN_STATES = frozenset({"STOPPED", "HOLD", "FAULT", "ALARM"})

    def __init__(self, folder: str | Path, target: str, scenario: str = "", hello=None) -> None:
        self._mod = _module()
        where = target.strip("/").replace("/", "-")
        label = f"{scenario}-{where}" if scenario else where
        self.path = next_file(folder, "board", label)
        try:
            self.rec = self._mod.Recorder(
                self.path, name=f"esaco-tui board {scenario or '-'} {target}"
            )
        except self._mod.RecordingError as e:
            raise RecordingUnavailable(str(e)) from None
        self.run = self.rec.new_run("board", 0)
        self.t0 = time.monotonic()
        self._lock = threading.Lock()
        self._closed = False
        self._state: str | None = None
        self._send_t0: float | None = None
        self._send: tuple[np.ndarray, np.ndarray] | None = None
        self._written = 0  # samples of the current send written so far
        if hello is not None:
            self.event(describe_hello(hello))

    def _now(self, at: float | None = None) -> float:
        return (time.monotonic() if at is None else at) - self.t0

    def _write(self, fn, *args) -> None:
        """One write to the file; its failure is a RecordingUnavailable (one line)."""
        try:
            fn(*args)
        except self._mod.RecordingError as e:
            raise RecordingUnavailable(str(e)) from None

    def event(self, text: str, level: str = "INFO") -> None:
        with self._lock:
            if not self._closed:
                self._write(self.rec.event, self.run, self._now(), text, level)

    def status(self, tm) -> None:
        """One telemetry reading (esaco_tui.data.board_session.Telemetry)."""
        with self._lock:
            if self._closed:
                return
            t = self._now(tm.at)
            if tm.state != self._state:
                level = "WARN" if tm.state in self.WARN_STATES else "INFO"
                text = f"state {tm.state} (last error {tm.last_error})"
                self._write(self.rec.event, self.run, t, text, level)
                self._state = tm.state
            self._write(
                self.rec.telemetry,
                self.run,
                self._mod.BoardTelemetry(
                    measured_t_s=np.array([t]), measured_deg=np.array([tm.q_deg], float)
                ),
            )
            self._write(
                self.rec.status,
                self.run,
                t,
                tm.queue_fill,
                {
                    "frames_sent": tm.frames_sent,
                    "resends": tm.resends,
                    "naks": tm.naks,
                    "bad_crc": tm.bad_crc,
                    "timeouts": tm.timeouts,
                },
            )

    def sent(self, scenario, result, label: str, t_s=None, q_deg=None) -> None:
        """A send starts: the result's paths and trajectory (the plan's own), and, with `t_s`
        and `q_deg` (the samples streamed), the timeline its commanded samples go on."""
        with self._lock:
            if self._closed:
                return
            try:
                self.rec.cell(scenario)
                run = self.rec.plan(result, scenario)
                self.rec.event(self.run, self._now(), f"sent {label} ({run})", "INFO")
            except self._mod.RecordingError as e:
                raise RecordingUnavailable(str(e)) from None
            if t_s is not None:
                self._send_t0 = self._now()
                self._send = (np.asarray(t_s, float), np.asarray(q_deg, float))
                self._written = 0

    def commanded(self, sent: int) -> None:
        """The first `sent` segments of the current send are on their way: write their samples
        (each at the time it is due) that are not written yet."""
        with self._lock:
            if self._closed or self._send is None:
                return
            t, q = self._send
            upto = min(len(t), sent + 1)  # segment k ends at sample k + 1; sample 0 is the start
            if upto <= self._written:
                return
            sl = slice(self._written, upto)
            self._write(
                self.rec.telemetry,
                self.run,
                self._mod.BoardTelemetry(commanded_t_s=self._send_t0 + t[sl], commanded_deg=q[sl]),
            )
            self._written = upto

    def close(self) -> Path:
        with self._lock:
            if not self._closed:
                self._closed = True
                self._write(self.rec.close)
        return self.path


def describe_hello(h) -> str:
    """The board's HELLO in one line: what firmware, what limits."""
    return (
        f"HELLO: protocol {h.version}, firmware build {h.build_id:08x}, limits crc "
        f"{h.limits_crc:04x}, queue {h.queue_depth} segments, window {h.rx_window}, "
        f"{h.n_joints} channels, reset cause {h.reset_cause}"
    )
