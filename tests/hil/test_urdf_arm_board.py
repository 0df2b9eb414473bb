"""A URDF arm on the board: the SO-100 scene (its arm file names the Uno's channels and jaws)
plans, verifies its Motion, and `esaco hil stream --plan` runs it on the simulated Uno (the real
firmware in simavr); the pulses the firmware produced, read back as the arm's five joint angles,
pass the whole-arm check against the scene (core.arm.executed), the sixth channel held still."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from core import pipeline
from core import scenario as sc
from core.arm import actuators
from core.arm.executed import angles_from_pulses, check_executed
from hil import measure
from hil.board import motion_samples, stream_motion
from hil.sim import F_CPU_HZ

pytestmark = pytest.mark.hil

REPO = Path(__file__).resolve().parents[2]
SO100 = REPO / "scenarios" / "so100-desk.toml"
FRAME_S = measure.FRAME_CYCLES / F_CPU_HZ


def test_esaco_hil_stream_plan_runs_the_so100s_verified_motion_on_the_simulated_uno(
    firmware_image, capsys
):
    from esaco_tui.cli import main

    rc = main(["hil", "stream", "--port", "sim", "--plan", str(SO100)])
    out = capsys.readouterr().out
    assert rc == 0, out
    lines = out.splitlines()
    assert lines[0].startswith("motion verified: "), lines[0]
    assert any(x.startswith("executed: ") and x.endswith("collision-free") for x in lines), out
    assert re.search(r"^path \d+\.\d+ s executed, \d+\.\d+ s verified", out, re.M), out


def test_the_so100_motion_the_sim_executed_is_the_verified_one(sim_rig, board):
    scenario = sc.load(SO100)
    pr = pipeline.run(scenario)
    motion = pr.motion
    assert motion is not None, pr.why_no_motion
    _, q_deg = motion_samples(motion)
    assert q_deg.shape[1] == 6 and np.all(q_deg[:, 5] == 0.0)  # the sixth channel at rest
    board.arm(q_deg[0], 45.0)
    since = sim_rig.cycle()
    starts: list[int] = []
    stream_motion(board, motion, 45.0, on_part=lambda _: starts.append(sim_rig.cycle()))
    frames = measure.servo_frames(sim_rig.uno, since=since)
    q = angles_from_pulses(actuators.load_profile(motion.profile), frames.width_us)
    assert np.ptp(q[:, 5]) < np.radians(0.5)  # the unused channel did not move
    t = (frames.start - frames.start[0]) / F_CPU_HZ
    at = [(c - frames.start[0]) / F_CPU_HZ for c in starts]
    ex = check_executed(scenario, motion, t, q, FRAME_S, starts=at)
    assert ex.ok, ex.lines()
