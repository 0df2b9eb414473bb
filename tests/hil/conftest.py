"""HIL fixtures: every conformance test runs on `sim` (the real firmware image in simavr) and, with
`pytest --hil-port /dev/ttyACM0`, on a real board too (skipped without it)."""

from __future__ import annotations

from pathlib import Path

import pytest

from hil.link import raise_thread_priority
from hil.rig import Rig
from hil.sim import firmware_elf


@pytest.fixture(scope="session", autouse=True)
def real_time_priority():
    """The test process drives a real-time link (and, through the fault proxy, stands for the
    wire): the link's and the proxy's threads raise their own priority (real-time where the OS
    allows it); the main thread is raised as far as nice allows, so that it is not descheduled
    for long while holding the GIL the others need."""
    raise_thread_priority(realtime=False)  # the main thread computes too: nice only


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
    """The planned path of the paper's 3-obstacle scene as the board runs it: the path part of
    its verified Motion (core.pipeline.run; the board's limits applied, one sample per servo
    frame), t_s (N,) from 0 and q_deg (N, 6)."""
    import numpy as np

    from core import pipeline
    from core import scenario as sc

    repo = Path(__file__).resolve().parents[2]
    pr = pipeline.run(sc.load(repo / "scenarios" / "paper-3-obstacles.toml"), "esaco", 1)
    if pr.motion is None:
        pytest.fail(f"no verified motion for the paper scene: {pr.why_no_motion}")
    sl = pr.motion.path
    t = np.asarray(pr.motion.trajectory.t[sl])
    return t - t[0], np.degrees(pr.motion.trajectory.q[sl])
