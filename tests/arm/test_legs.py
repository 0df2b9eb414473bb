"""The board motion's approach and return legs are kept per process (core.arm.motion.leg): a kept
leg is the leg computed afresh, its key changes with every input, and the approach found ahead of
a plan (`prepare_approach`, what the cold `esaco plan` does while it waits) is the one the run
then uses."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from core import pipeline
from core import scenario as sc
from core.arm import kinematics, motion
from core.arm import pipeline as arm_pipeline
from core.arm.collision import ArmCollision
from core.arm.scene import Scene, scene_of

ROOT = Path(__file__).resolve().parents[2]
SCENES = ["paper-3-obstacles", "paper-scenario-1", "paper-scenario-2"]


def start_ik(scene):
    pb = scene.to_base(scene.start.position)
    T = kinematics.pose_rpy(pb, scene.start.orientation_rpy)
    return scene.arm.ik_nearest(T, np.asarray(scene.arm.home, float))


def same(a, b) -> bool:
    return len(a) == len(b) and all(x.tobytes() == y.tobytes() for x, y in zip(a, b, strict=True))


@pytest.fixture(autouse=True)
def empty_memo():
    motion._LEGS = None
    yield
    motion._LEGS = None


@pytest.mark.parametrize("name", SCENES)
def test_a_kept_leg_is_the_leg_computed_afresh(name):
    scene = scene_of(sc.load(ROOT / "scenarios" / f"{name}.toml"))
    arm = scene.arm
    home, q = np.asarray(arm.home, float), start_ik(scene)
    first = motion.leg(scene, home, q)
    kept = motion.leg(scene, home, q)
    fresh = motion.joint_path(arm, ArmCollision(arm, scene.boxes), home, q)
    assert first is not None and same(first, fresh) and same(kept, fresh)
    kept[0][0] += 1.0  # what a caller does with its copy does not reach the kept leg
    assert same(motion.leg(scene, home, q), fresh)


def test_the_key_changes_with_every_input():
    s = sc.load(ROOT / "scenarios" / "paper-3-obstacles.toml")
    scene = scene_of(s)
    arm, obstacles = scene.arm, scene.boxes
    home, q = np.asarray(arm.home, float), start_ik(scene)
    motion.leg(scene, home, q)
    moved = tuple((n, lo + [0.0, 0.0, 0.001], hi + [0.0, 0.0, 0.001]) for n, lo, hi in obstacles)
    other_end = q + np.r_[0.0, 0.0, 0.0, 0.0, 0.0, 1e-12]
    lighter = dataclasses.replace(arm, home=tuple(np.asarray(arm.home) + 1e-9))
    variants = [
        (arm, moved, home, q),
        (arm, obstacles, home, other_end),
        (lighter, obstacles, home, q),
    ]
    for i, (a, obs, q0, q1) in enumerate(variants, start=2):
        got = motion.leg(Scene(s, a, scene.origin, obs), q0, q1)
        assert len(motion._LEGS) == i  # not taken from the memo
        assert same(got, motion.joint_path(a, ArmCollision(a, obs), q0, q1))


@pytest.mark.parametrize("name", SCENES)
def test_the_approach_found_ahead_is_the_one_the_run_uses(name):
    s = sc.load(ROOT / "scenarios" / f"{name}.toml")
    arm = arm_pipeline.arm_of(s)
    cold = pipeline.run(s, seed=2)
    motion._LEGS = None
    motion.prepare_approach(scene_of(s, arm))
    assert len(motion._LEGS) == 1
    warm = pipeline.run(s, seed=2)
    assert len(motion._LEGS) == 2  # the return leg was added; the approach was found, not made
    assert cold.motion is not None and warm.motion is not None
    a, b = cold.motion.trajectory, warm.motion.trajectory
    assert a.t.tobytes() == b.t.tobytes() and a.q.tobytes() == b.q.tobytes()
