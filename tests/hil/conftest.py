"""HIL fixtures: every conformance test runs on `sim` (the real firmware image in simavr) and, with
`pytest --hil-port /dev/ttyACM0`, on a real board too (skipped without it)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from hil.board import trajectory_from_plan
from hil.rig import Rig
from hil.sim import firmware_elf


@pytest.fixture(scope="session")
def firmware_image():
    """Build the firmware once per session (make -C firmware)."""
    return firmware_elf()


@pytest.fixture(params=["sim", "board"])
def rig(request, firmware_image):
    if request.param == "board":
        port = request.config.getoption("--hil-port")
        if not port:
            pytest.skip("no real board: pass --hil-port PORT")
        r = Rig(port)
    else:
        r = Rig("sim")
    try:
        yield r
    finally:
        r.close()


@pytest.fixture
def sim_rig(rig):
    """For checks that need the emulator's view of the pins."""
    if not rig.is_sim:
        pytest.skip("needs the emulator's pin trace")
    return rig


@pytest.fixture
def board(rig):
    b = rig.connect()
    try:
        yield b
    finally:
        b.close()


@pytest.fixture(scope="session")
def paper_plan():
    """The planned joint trajectory of the paper's 3-obstacle scene (esaco plan --json)."""
    repo = Path(__file__).resolve().parents[2]
    cmd = [sys.executable, "-m", "esaco_tui.cli", "plan", "scenarios/paper-3-obstacles.toml"]
    r = subprocess.run(
        [*cmd, "--json", "--seed", "1"], cwd=repo, capture_output=True, text=True, timeout=600
    )
    if r.returncode != 0:
        pytest.fail(f"esaco plan failed ({r.returncode}): {r.stderr.strip()[-300:]}")
    return trajectory_from_plan(r.stdout.splitlines()[0])
