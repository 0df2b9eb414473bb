"""Every plan runs the arm stage: the paper scene over 15 seeds, limits checked by arithmetic on
the JSON trajectory, and a tall post between the base and the path."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from core import planners
from core import scenario as sc
from core.arm import pipeline
from core.arm.preset import load_preset
from core.arm.scene import scene_of

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenarios" / "paper-3-obstacles.toml"
ARM = load_preset()
# Finite differences of samples rounded to 1e-6 deg and 1e-9 s: a 1% allowance covers rounding.
TOLERANCE = 0.01


@pytest.fixture(scope="module")
def paper_runs():
    s = sc.load(PAPER)
    return [
        json.loads(json.dumps(planners.plan(s, "esaco", seed=k).to_json())) for k in range(1, 16)
    ]


def test_paper_scene_fifteen_seeds_all_succeed_with_the_arm_clear(paper_runs):
    for d in paper_runs:
        assert d["success"], d["message"]
        assert d["arm_collision_free"] is True
        assert d["min_clearance_cm"] >= 0
        assert d["duration_s"] > 0 and d["energy_j"] > 0
        assert d["runtime_s"] < d["runtime_s"] + d["arm_s"]  # reported apart
        assert len(d["joint_trajectory"]["t_s"]) == len(d["joint_trajectory"]["q_deg"])


def test_joint_speeds_and_accelerations_from_the_json_stay_within_the_limits(paper_runs):
    vmax = np.degrees(ARM.max_speed) * (1 + TOLERANCE)
    amax = np.degrees(ARM.max_accel) * (1 + TOLERANCE)
    for d in paper_runs:
        t = np.array(d["joint_trajectory"]["t_s"])
        q = np.array(d["joint_trajectory"]["q_deg"])
        assert q.shape[1] == 6 and np.all(np.diff(t) > 0)
        assert np.isclose(t[-1], d["duration_s"], atol=1e-6)
        v = np.diff(q, axis=0) / np.diff(t)[:, None]  # deg/s over each interval
        a = 2 * (v[1:] - v[:-1]) / (t[2:] - t[:-2])[:, None]  # deg/s^2
        assert np.all(np.abs(v) <= vmax), np.max(np.abs(v) / vmax)
        assert np.all(np.abs(a) <= amax), np.max(np.abs(a) / amax)
        assert np.all(q >= np.degrees(ARM.lower) - 1e-6) and np.all(
            q <= np.degrees(ARM.upper) + 1e-6
        )


def test_the_trajectory_ends_where_the_path_ends(paper_runs):
    from core.arm import kinematics
    from core.arm.collision import DEFAULT_ORIGIN_IN_BASE

    d = paper_runs[0]
    q = np.radians(np.array(d["joint_trajectory"]["q_deg"]))
    tcp = kinematics.fk(ARM, q[[0, -1]])[:, :3, 3] - np.array(DEFAULT_ORIGIN_IN_BASE)
    assert np.allclose(tcp[0] * 100, [1, 10, 1], atol=1e-3)
    assert np.allclose(tcp[1] * 100, [21, 8, 12], atol=1e-3)


POST = """
format = "esaco-scenario/1"
name = "post"
units = "cm"
[workspace]
min = [0, 0, 0]
max = [25, 25, 25]
resolution = 1.0
clearance = 0.5
[start]
position = [14, 8, 3]
[goal]
position = [14, 22, 3]
[[obstacles]]
name = "post"          # a tall post between the arm's base (at x = -20 cm) and the path, as high
min = [-2, 13, 0]      # as the upper arm (shoulder at 33.5 cm, elbow near 52 cm)
max = [2, 17, 60]
[planner]
iterations = 20
"""


def test_a_post_between_the_base_and_the_path_is_avoided_or_named():
    s = sc.loads(POST)
    straight = np.linspace(s.start.position, s.goal.position, 50)
    # The gripper's straight path is clear of the post, but the arm's links are not:
    assert planners.make_problem(s, arm=False).checker.path_free(straight)
    direct = pipeline.follow(scene_of(s), straight)
    assert direct.collision_free is False and "post" in direct.message
    body = direct.message.split("the arm's ")[1].split(" hits")[0]
    assert body in ("shoulder", "upper arm", "elbow", "forearm")  # a link, not the gripper
    outcomes = set()
    for algorithm in ("esaco", "astar"):
        r = planners.plan(s, algorithm, seed=1)
        if r.success:
            assert r.extra["arm_collision_free"] is True
            assert r.extra["min_clearance_cm"] >= 0
        else:
            assert r.message and "\n" not in r.message  # a reason, one line
        outcomes.add(r.message)
    # Here the post's shadow (where the upper arm would hit it) cuts the start from the goal.
    assert any(m.startswith("no path") for m in outcomes)


def test_arm_preset_none_plans_the_gripper_point_only():
    s = sc.loads(POST + '\n[arm]\npreset = "none"\n')
    r = planners.plan(s, "astar")
    assert r.success and "arm_collision_free" not in r.extra


def test_a_part_adds_grasp_ok_and_a_heavy_part_fails_with_its_reason():
    text = PAPER.read_text()
    light = sc.loads(text + "\n[part]\nsize = 2.0\nmass_kg = 0.5\n", PAPER)
    r = planners.plan(light, "esaco", seed=1)
    assert r.success and r.extra["grasp_ok"] is True
    heavy = sc.loads(text + "\n[part]\nsize = 2.0\nmass_kg = 3.5\n", PAPER)
    r = planners.plan(heavy, "esaco", seed=1)
    assert not r.success and r.extra["grasp_ok"] is False
    assert r.message.startswith("part too heavy")


def test_an_unreachable_goal_is_no_path_with_the_reason():
    far = POST.replace("position = [14, 22, 3]", "position = [24, 24, 24]").replace(
        "max = [25, 25, 25]", "max = [25, 25, 25]\norigin_in_base = [40, 30, 10]"
    )
    r = planners.plan(sc.loads(far), "esaco", seed=1)
    assert not r.success
    assert r.message.startswith("no path: the arm cannot take the")
    assert "working radius" in r.message or "joint solution" in r.message


def test_json_keys_are_the_contract(paper_runs):
    keys = {"arm_collision_free", "min_clearance_cm", "duration_s", "energy_j", "joint_trajectory"}
    assert keys <= set(paper_runs[0])
    assert set(paper_runs[0]["joint_trajectory"]) == {"t_s", "q_deg"}
    assert math.isfinite(paper_runs[0]["arm_s"])


def test_the_gripper_turns_from_the_start_orientation_to_the_goal_orientation():
    from scipy.spatial.transform import Rotation

    from core.arm import kinematics

    text = PAPER.read_text().replace(
        "position = [21, 8, 12]", "position = [21, 8, 12]\norientation_rpy_deg = [150, 20, 45]"
    )
    s = sc.loads(text, PAPER)
    r = planners.plan(s, "esaco", seed=1)
    assert r.success, r.message
    q = r.trajectory.q[[0, -1]]
    R = kinematics.fk(ARM, q)[:, :3, :3]
    want_start = kinematics.rotation_of(None)
    want_goal = Rotation.from_euler("xyz", np.radians([150, 20, 45]))
    assert (Rotation.from_matrix(R[0]) * want_start.inv()).magnitude() < 1e-6
    assert (Rotation.from_matrix(R[1]) * want_goal.inv()).magnitude() < 1e-6


def test_a_failed_plan_keeps_the_arm_keys_as_null():
    walled = POST.replace(
        "[planner]", '[[obstacles]]\nname = "lid"\nmin = [12, 20, 5]\nmax = [16, 24, 8]\n[planner]'
    )
    d = planners.plan(sc.loads(walled), "esaco", seed=1).to_json()
    assert d["success"] is False and d["message"].startswith("no path: the arm cannot take the")
    assert d["arm_collision_free"] is None and d["joint_trajectory"] is None


def test_every_cell_of_a_colony_path_is_one_the_whole_arm_can_take(paper_runs):
    from core.arm import kinematics
    from core.arm.collision import ArmCollision, obstacles_in_base, origin_in_base

    s = sc.load(PAPER)
    col = ArmCollision(ARM, obstacles_in_base(s))
    o = np.asarray(origin_in_base(s))
    for d in paper_runs[:5]:
        for p in np.array(d["waypoints_cm"]) / 100:
            q = kinematics.ik_nearest(
                ARM, kinematics.pose(p + o, kinematics.rotation_of(None)), ARM.home
            )
            assert q is not None
            assert col.check(q) is None, (p * 100, col.check(q))
