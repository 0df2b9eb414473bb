"""Measurements on the simulated Uno's event log: servo frames, recovered angles, tracking error,
freeze latency. Everything is timed in emulator cycles, never in host wall time."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hil import protocol as p
from hil.sim import F_CPU_HZ, SimulatedUno

LIMITS = p.load_limits()
FRAME_CYCLES = 20 * F_CPU_HZ // 1000  # one 20 ms servo frame


@dataclass(frozen=True)
class ServoFrames:
    """One row per 20 ms servo frame: its start (channel 0 rising edge) and every channel's width."""

    start: np.ndarray  # (F,) cycles
    width_us: np.ndarray  # (F, 7), NaN where a channel had no pulse in that frame

    def angles_deg(self) -> np.ndarray:
        out = np.empty_like(self.width_us)
        for j, lim in enumerate(LIMITS):
            out[:, j] = lim.angle_from_us(self.width_us[:, j])
        return out


def servo_frames(uno: SimulatedUno, since: int = 0, until: int | None = None) -> ServoFrames:
    uno.sync_events()
    first = uno.pulses(0, since=since)
    if until is not None:
        first = first[first[:, 0] < until]
    starts = first[:, 0]
    widths = np.full((len(starts), len(LIMITS)), np.nan)
    for ch in range(len(LIMITS)):
        pulses = uno.pulses(ch, since=since)
        if not len(pulses):
            continue
        idx = np.searchsorted(starts, pulses[:, 0], side="right") - 1
        ok = (idx >= 0) & (pulses[:, 0] - starts[np.maximum(idx, 0)] < FRAME_CYCLES)
        widths[idx[ok], ch] = pulses[ok, 1] * 1e6 / F_CPU_HZ
    # a frame still in progress when the log was read has channels missing: leave it out
    complete = ~np.isnan(widths).any(axis=1)
    if len(complete) and not complete[-1]:
        starts, widths = starts[:-1], widths[:-1]
    return ServoFrames(starts, widths)


def pulse_count(uno: SimulatedUno, since: int = 0) -> int:
    uno.sync_events()
    return sum(len(uno.pulses(ch, since=since)) for ch in range(len(LIMITS)))


def rx_frames(uno: SimulatedUno, since: int = 0) -> list[tuple[int, p.Frame]]:
    """Good frames as they reached the chip: (cycle of the closing flag, frame)."""
    out = []
    dec = p.FrameDecoder(strip_stop=True)
    for cycle, byte in uno.sync_events().rx:
        if cycle < since:
            continue
        for item in dec.feed(bytes([byte])):
            if isinstance(item, p.Frame):
                out.append((cycle, item))
    return out


def stop_byte_cycles(uno: SimulatedUno, since: int = 0) -> list[int]:
    return [c for c, b in uno.sync_events().rx if b == p.STOP_BYTE and c >= since]


@dataclass(frozen=True)
class Tracking:
    rms_deg: float
    max_abs_deg: float
    lag_s: float  # delay of the measured motion behind the trajectory
    frames: int


def tracking_error(
    frames: ServoFrames, t0_cycle: int, t_s: np.ndarray, q7_deg: np.ndarray, tail_s: float = 0.3
) -> Tracking:
    """Compare the angles recovered from the pulses with the trajectory (sample i due at
    t_s[i] - t_s[0] after `t0_cycle`); the best lag in 0..60 ms is reported with its error."""
    t_rel = np.asarray(t_s, float) - float(t_s[0])
    tau = (frames.start - t0_cycle) / F_CPU_HZ
    sel = (tau >= 0) & (tau <= t_rel[-1] + tail_s)
    measured = frames.angles_deg()[sel]
    tau = tau[sel]
    if len(tau) < 5:
        raise ValueError(f"only {len(tau)} servo frames in the trajectory's time span")
    best = None
    for lag in np.arange(0.0, 0.0605, 0.001):
        ref = np.column_stack(
            [np.interp(tau - lag, t_rel, q7_deg[:, j]) for j in range(q7_deg.shape[1])]
        )
        err = measured - ref
        rms = float(np.sqrt(np.nanmean(err**2)))
        if best is None or rms < best[0] - 1e-9:
            best = (rms, float(np.nanmax(np.abs(err))), float(lag))
    return Tracking(best[0], best[1], best[2], int(len(tau)))


# Pulse edges are set in an interrupt, so a width can carry interrupt latency. Since firmware
# e72ca37 the edges are aligned to 7 us after their compare match and a width deviates by at
# most ~0.5 us (before: up to 5 us when the INT0 handler delayed the servo interrupt). Widths
# closer than this are "the same"; the test motions change a width by 9 us or more a frame.
JITTER_US = 7.0


def jitter_us(frames: ServoFrames) -> float:
    """Largest deviation of any width from its channel's median (for a record at rest)."""
    if not len(frames.start):
        return 0.0
    return float(np.max(np.abs(frames.width_us - np.median(frames.width_us, axis=0))))


def widths_constant(frames: ServoFrames, tol_us: float = JITTER_US) -> bool:
    """No pulse width moved (beyond the interrupt jitter) over the record."""
    return bool(len(frames.start)) and jitter_us(frames) <= tol_us


def frozen_from(frames: ServoFrames, tol_us: float = JITTER_US, tail: int = 5) -> int | None:
    """Index of the first frame from which every frame has the record's final widths (the
    median of its last `tail` frames, within `tol_us`); None if the record does not end frozen."""
    w = frames.width_us
    if len(w) < tail + 1:
        return None
    final = np.median(w[-tail:], axis=0)
    same = np.all(np.abs(w - final) <= tol_us, axis=1)
    if not same[-tail:].all():
        return None
    k = len(w) - 1
    while k > 0 and same[k - 1]:
        k -= 1
    return k


def freeze_latency_s(frames: ServoFrames, event_cycle: int, tol_us: float = JITTER_US):
    """From `event_cycle` to the start of the first servo frame of the final frozen run; <= 0 when
    the frames after the event already repeat the widths of the last frame before it (the widths
    were frozen at once). None if the record does not end frozen."""
    k = frozen_from(frames, tol_us)
    if k is None:
        return None
    return float((frames.start[k] - event_cycle) / F_CPU_HZ)


def first_frame_after_s(frames: ServoFrames, event_cycle: int) -> float | None:
    """From `event_cycle` to the start of the next servo frame (when new widths could first show)."""
    later = frames.start[frames.start > event_cycle]
    return float((later[0] - event_cycle) / F_CPU_HZ) if len(later) else None


def longest_constant_run_s(frames: ServoFrames, channel: int, tol_us: float = JITTER_US) -> float:
    """The longest time a channel's width stayed the same, frame to frame (a motion stall)."""
    w = frames.width_us[:, channel]
    if not len(w):
        return 0.0
    longest, run_start = 0, 0
    for i in range(1, len(w)):
        if abs(w[i] - w[run_start]) > tol_us:
            longest = max(longest, frames.start[i - 1] - frames.start[run_start])
            run_start = i
    longest = max(longest, frames.start[len(w) - 1] - frames.start[run_start])
    return float(longest / F_CPU_HZ)


def longest_host_silence_s(uno: SimulatedUno, since: int = 0, until: int | None = None):
    """The longest time the chip went without a good frame (what its 250 ms silence hold counts),
    in emulated seconds, and the cycle it began at: from the byte log, so it is the board's view,
    whatever the host, the proxy or the emulator's pacing did."""
    cycles = [c for c, _ in rx_frames(uno, since) if until is None or c <= until]
    if len(cycles) < 2:
        return 0.0, since
    gaps = np.diff(cycles)
    i = int(np.argmax(gaps))
    return float(gaps[i] / F_CPU_HZ), int(cycles[i])
