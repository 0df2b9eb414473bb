"""Board telemetry from the simulated Uno (the real firmware in simavr) into a recording: the
angles commanded, the angles recovered from the servo pulses the firmware really produced, the
queue fill, the link counters and the events, on one `time` axis (emulated seconds since ARM)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from core.recording import BOARD_CHANNELS, BoardTelemetry, Recorder
from tests.recording import readback

hil = pytest.importorskip("hil.measure")

GRIP = 45.0


def _sim_run(rig, board, t, q) -> BoardTelemetry:
    """Arm, stream, poll STATUS until the queue has run dry, then STOP; gather it all."""
    from hil import measure
    from hil import protocol as p
    from hil.sim import F_CPU_HZ

    def at(cycle: int) -> float:
        return (cycle - c0) / F_CPU_HZ

    board.arm(q[0], GRIP)
    c0 = rig.cycle()
    events = [(0.0, "INFO", "ARMED")]
    board.stream(t, q, GRIP, wait=False)
    status_t, fill, resends, bad = [], [], [], []
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        st = board.status()
        status_t.append(at(rig.cycle()))
        fill.append(st.queue_fill)
        resends.append(board.link.stats.resends)
        bad.append(st.bad_crc)
        if st.state_name == "IDLE" and st.queue_fill == 0:
            break
        time.sleep(0.05)
    board.stop()
    events.append((at(rig.cycle()), "WARN", "STOP (byte)"))
    rig.uno.run_for(0.1)
    first = next(c for c, f in measure.rx_frames(rig.uno, c0) if isinstance(f.message, p.Segment))
    frames = measure.servo_frames(rig.uno, since=c0)
    return BoardTelemetry(
        commanded_t_s=at(first) + (t - t[0]),
        commanded_deg=np.column_stack([q, np.full(len(t), GRIP)]),
        measured_t_s=np.array([at(c) for c in frames.start]),
        measured_deg=frames.angles_deg(),
        status_t_s=np.array(status_t),
        queue_fill=np.array(fill),
        counters={"resends": resends, "bad_frames": bad},
        events=events,
    )


@pytest.mark.hil
def test_telemetry_from_the_simulated_uno_reads_back_and_the_pulses_follow_the_commands(
    tmp_path, firmware_image
):
    from hil.board import synthetic_trajectory
    from hil.rig import Rig

    t, q = synthetic_trajectory(1.2, 0.04, amplitude_deg=20.0, seed=3)
    with Rig("sim") as rig, rig.connect() as board:
        tm = _sim_run(rig, board, t, q)
    path = tmp_path / "board.rrd"
    with Recorder(path) as rec:
        run = rec.new_run("sim", 3)
        rec.telemetry(run, tm)
    root = f"/runs/{run}/board"
    got = readback.entities(path)
    assert {f"{root}/queue_fill", f"{root}/link/resends", f"{root}/events"} <= got
    # every channel's measured series: one row per complete 20 ms servo frame
    n_frames = len(tm.measured_t_s)
    assert n_frames >= 50  # 1.2 s of motion and the STOP tail
    for j, ch in enumerate(BOARD_CHANNELS):
        mt, mv = readback.scalars(path, f"{root}/measured/{ch}", "time")
        assert len(mv) == n_frames
        np.testing.assert_allclose(mv, tm.measured_deg[:, j], equal_nan=True)
        ct, cv = readback.scalars(path, f"{root}/commanded/{ch}", "time")
        assert len(cv) == len(t)
        # what the pulses say follows what was commanded (both read back from the file): RMS
        # within half a degree at the best lag in 0..60 ms (the firmware interpolates a segment
        # towards its target), once the motion has started and until its last sample
        during = (mt > ct[0] + 0.06) & (mt < ct[-1])
        rms = min(
            np.sqrt(np.nanmean((mv[during] - np.interp(mt[during] - lag, ct, cv)) ** 2))
            for lag in np.arange(0.0, 0.0605, 0.005)
        )
        assert during.sum() >= 40 and rms < 0.5, (ch, rms)
    _, fill = readback.scalars(path, f"{root}/queue_fill", "time")
    assert fill.max() > 0 and fill[-1] == 0
    times, text = readback.rows(path, f"{root}/events", "TextLog:text", "time")
    assert [x[0] for x in text] == ["ARMED", "STOP (byte)"]
    assert times[1] > ct[-1]  # STOP came after the last segment was due


@pytest.mark.hil
def test_esaco_hil_stream_record_writes_the_sims_telemetry(tmp_path, firmware_image, capsys):
    """`esaco hil stream --port sim --record FILE.rrd`: the file passes `rerun rrd verify` and
    holds STATUS series, the commanded and the measured angles, and the events."""
    import subprocess
    import sys
    from pathlib import Path

    from esaco_tui.cli import main

    out = tmp_path / "hil.rrd"
    rc = main(["hil", "stream", "--port", "sim", "--duration", "1.2", "--record", str(out)])
    assert rc == 0, capsys.readouterr().err
    verify = subprocess.run(
        [str(Path(sys.executable).parent / "rerun"), "rrd", "verify", str(out)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert verify.returncode == 0, verify.stderr
    root = "/runs/board-0/board"
    _, fill = readback.scalars(out, f"{root}/queue_fill", "time")
    assert len(fill) >= 1 and fill[-1] == 0
    ct, cv = readback.scalars(out, f"{root}/commanded/q1", "time")
    mt, mv = readback.scalars(out, f"{root}/measured/q1", "time")
    assert len(cv) == 61  # the verified test motion: 1.2 s on the 20 ms servo frame
    assert len(mv) >= 50  # one per 20 ms servo frame
    during = (mt > ct[0] + 0.06) & (mt < ct[-1])
    rms = min(
        np.sqrt(np.nanmean((mv[during] - np.interp(mt[during] - lag, ct, cv)) ** 2))
        for lag in np.arange(0.0, 0.0605, 0.005)
    )
    assert rms < 0.5
    _, text = readback.rows(out, f"{root}/events", "TextLog:text", "time")
    assert text[0][0] == "ARMED on sim" and text[-1][0].startswith("done:")
