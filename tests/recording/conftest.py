"""Fixtures for the recording tests: one real ESACO plan of the paper scene, and a recording of
it with a timed joint trajectory and board telemetry, written once and read back by the tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
PAPER = REPO / "scenarios" / "paper-3-obstacles.toml"


@pytest.fixture(scope="session")
def scene():
    from core import scenario

    return scenario.load(PAPER)


def plan_point_only(scene, algorithm="esaco", seed=1):
    """A plan of the gripper point alone (no arm stage: the recorder is tested on its own, fast);
    the arm's part of a recording is fed through `result.trajectory` below."""
    import inspect

    from core import planners

    kw = {"arm": False} if "arm" in inspect.signature(planners.plan).parameters else {}
    return planners.plan(scene, algorithm, seed=seed, **kw)


@pytest.fixture(scope="session")
def planned(scene):
    r = plan_point_only(scene)
    assert r.success, r.message
    return r


@pytest.fixture(scope="session")
def point_only_scenario(tmp_path_factory, scene) -> Path:
    """The paper scene with `[arm] preset = "none"`: `esaco plan` runs without the arm stage."""
    from dataclasses import replace

    from core import scenario

    path = tmp_path_factory.mktemp("scenes") / "paper-point-only.toml"
    path.write_text(scenario.dumps(replace(scene, arm=scenario.ArmConfig("none"))))
    return path


def trajectory(n: int = 37, duration_s: float = 2.4) -> tuple[np.ndarray, np.ndarray]:
    """A smooth six-joint motion (degrees) with an odd number of samples, unevenly spaced."""
    s = np.linspace(0.0, 1.0, n) ** 1.3
    t = duration_s * s
    q = np.column_stack([(10 + 5 * j) * np.sin(np.pi * s + j) for j in range(6)])
    return t, q


@pytest.fixture(scope="session")
def firmware_image():
    """The firmware ELF for the simulated Uno (built by make -C firmware if needed)."""
    from hil.sim import firmware_elf

    return firmware_elf()
