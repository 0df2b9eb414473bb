"""Nothing unverified reaches the board: `esaco hil stream --plan` streams only a `Motion` that
core.pipeline verified, and refuses a failed or point-only plan with one clear line (exit 1;
unreadable input exit 2) before it opens any port. A Motion cannot be built by hand."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core import pipeline
from core import scenario as sc
from core.interfaces import ArmTrajectory, Motion, UnverifiedMotion
from tests.unit.test_cli import PAPER, ROOT, esaco
from tests.unit.test_planners import WALLED

POINT_ONLY = PAPER.read_text() + '\n[arm]\npreset = "none"\n'


def _one_line_refusal(r, exit_code: int, *words: str) -> str:
    err = r.stderr.strip()
    assert r.returncode == exit_code, (r.returncode, err)
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert err.startswith("esaco")
    for w in words:
        assert w in err, err
    assert "streamed" not in r.stdout  # nothing was sent
    return err


def test_stream_plan_refuses_a_scenario_whose_plan_fails(tmp_path):
    f = tmp_path / "walled.toml"
    f.write_text(WALLED)
    r = esaco("hil", "stream", "--plan", f, "--port", "/nonexistent/port")
    _one_line_refusal(r, 1, str(f), "did not succeed", "nothing to send")


def test_stream_plan_refuses_a_point_only_scenario(tmp_path):
    f = tmp_path / "point.toml"
    f.write_text(POINT_ONLY)
    r = esaco("hil", "stream", "--plan", f, "--port", "/nonexistent/port")
    _one_line_refusal(r, 1, "gripper point only", "nothing to send")


def test_stream_plan_refuses_a_failed_run_line_and_a_point_only_run_line(tmp_path):
    failed = tmp_path / "failed.json"
    failed.write_text(json.dumps({"success": False, "message": "no path: walled in"}) + "\n")
    r = esaco("hil", "stream", "--plan", failed, "--port", "/nonexistent/port")
    _one_line_refusal(r, 1, "did not succeed (no path: walled in)")
    point = tmp_path / "point.json"
    point.write_text(json.dumps({"success": True, "message": "path found"}) + "\n")
    r = esaco("hil", "stream", "--plan", point, "--port", "/nonexistent/port")
    _one_line_refusal(r, 1, "gripper point only")


def test_stream_plan_says_bad_input_in_one_line_with_exit_2(tmp_path):
    junk = tmp_path / "junk.json"
    junk.write_text("not json\n")
    r = esaco("hil", "stream", "--plan", junk, "--port", "/nonexistent/port")
    _one_line_refusal(r, 2, str(junk), "not a line of esaco plan --json")
    r = esaco("hil", "stream", "--plan", tmp_path / "missing.toml", "--port", "/nonexistent/port")
    _one_line_refusal(r, 2, "missing.toml")


def test_the_pipeline_gives_no_motion_and_a_reason_for_failed_and_point_only_plans():
    walled = pipeline.run(sc.loads(WALLED), "esaco", 1)
    assert not walled.success and walled.motion is None
    assert pipeline.sendable(walled) == (None, walled.why_no_motion)
    assert "did not succeed" in walled.why_no_motion
    point = pipeline.run(sc.loads(POINT_ONLY, PAPER), "esaco", 1)
    assert point.success and point.motion is None and point.trajectory is None
    assert "gripper point only" in pipeline.sendable(point)[1]


def test_a_motion_cannot_be_built_except_by_the_pipelines_verification():
    traj = ArmTrajectory(np.array([0.0, 1.0]), np.zeros((2, 6)))
    with pytest.raises(UnverifiedMotion):
        Motion(traj, slice(0, 2), 0.1, 0.1, 1.0, "limits.csv", (0.0,) * 6)
    with pytest.raises(UnverifiedMotion):
        Motion(traj, slice(0, 2), 0.1, 0.1, 1.0, "limits.csv", (0.0,) * 6, _token=object())


def test_a_trajectory_that_collides_is_refused_as_a_motion():
    """The motion stage's own whole-arm check: a trajectory through an obstacle gets no Motion,
    whatever produced it (here a run line edited by hand)."""
    s = sc.load(PAPER)
    pr = pipeline.run(s, "esaco", 1)
    assert pr.motion is not None, pr.why_no_motion
    q = pr.trajectory.q.copy()
    q[len(q) // 2 :, 1] -= np.radians(40)  # the shoulder drops into the boxes mid-path
    bad = ArmTrajectory(pr.trajectory.t, q)
    m, why, _ = pipeline.motion_for(s, bad)
    assert m is None and "refused" in why, why


def test_a_verified_motion_starts_and_ends_at_home_and_keeps_the_plans_duration():
    s = sc.load(PAPER)
    pr = pipeline.run(s, "esaco", 1)
    m = pr.motion
    assert m is not None, pr.why_no_motion
    q = m.trajectory.q
    assert np.allclose(q[0], m.home, atol=np.radians(0.051)) and np.allclose(
        q[-1], m.home, atol=np.radians(0.051)
    )
    assert abs(m.path_duration - pr.result.extra["duration_s"]) <= 0.001  # ms rounding only
    assert m.stretch == 1.0  # timed at the board's limits: nothing to stretch
    assert np.all(np.diff(m.trajectory.t) <= 0.020 + 1e-9)  # one sample per servo frame
    assert (ROOT / "firmware" / "limits.csv").samefile(m.profile)


# -- the synthetic test motion of `esaco hil stream` is verified like a plan's ------------------


def _box_on_the_test_motion(name: str) -> str:
    """A scene (TOML) with one 3 cm box where the gripper passes, farthest from home, during
    `esaco hil stream --duration 1`'s test motion (seed 0), and nowhere near home."""
    from core.arm import kinematics
    from core.arm.collision import DEFAULT_ORIGIN_IN_BASE
    from core.arm.preset import load_preset
    from hil.board import synthetic_trajectory

    arm = load_preset()
    _, q = synthetic_trajectory(
        1.0, 0.04, amplitude_deg=30.0, seed=0, home_deg=np.degrees(arm.home)
    )
    tcp = np.array([kinematics.fk(arm, np.radians(v))[:3, 3] for v in q])
    far = tcp[np.argmax(np.linalg.norm(tcp - tcp[0], axis=1))]
    assert np.linalg.norm(far - tcp[0]) > 0.05  # the box is clear of home
    c = (far - np.asarray(DEFAULT_ORIGIN_IN_BASE)) * 100  # cm, in the workspace
    lo, hi = [round(float(v) - 1.5, 2) for v in c], [round(float(v) + 1.5, 2) for v in c]
    return f"""
format = "esaco-scenario/1"
name = "a box on the test motion"
units = "cm"

[workspace]
min = [0, -20, 0]
max = [70, 40, 60]
resolution = 1.0
clearance = 0.5

[start]
position = [1, 10, 1]

[goal]
position = [21, 8, 12]

[[obstacles]]
name = "{name}"
min = {lo}
max = {hi}
"""


def test_a_test_motion_for_a_real_port_needs_its_cell_and_nothing_is_opened_without_one():
    r = esaco("hil", "stream", "--port", "/nonexistent/port", "--duration", "1")
    err = _one_line_refusal(r, 1, "/nonexistent/port", "--scene")
    assert "cannot open" not in err and "No such file" not in err  # refused before the port


def test_a_test_motion_that_hits_the_scene_is_refused_before_any_port_is_opened(tmp_path):
    f = tmp_path / "on-the-way.toml"
    f.write_text(_box_on_the_test_motion("ON_THE_WAY"))
    r = esaco("hil", "stream", "--port", "/nonexistent/port", "--scene", f, "--duration", "1")
    _one_line_refusal(r, 1, str(f), "refused", "hits obstacle ON_THE_WAY")


def test_a_test_motion_through_a_clear_cell_is_verified_before_the_port_is_opened():
    r = esaco("hil", "stream", "--port", "/nonexistent/port", "--scene", PAPER, "--duration", "1")
    assert r.returncode == 1  # the port does not exist ...
    assert r.stdout.startswith(f"test motion verified against {PAPER}: 1.000 s")  # ... after
    assert "streamed" not in r.stdout


def test_stream_says_scene_and_plan_do_not_go_together_and_a_bad_scene_in_one_line(tmp_path):
    r = esaco("hil", "stream", "--plan", PAPER, "--scene", PAPER, "--port", "/nonexistent/port")
    _one_line_refusal(r, 2, "--scene", "--plan")
    bad = tmp_path / "bad.toml"
    bad.write_text("this is not toml [")
    r = esaco("hil", "stream", "--scene", bad, "--port", "sim")
    assert r.returncode == 2 and "Traceback" not in r.stderr and str(bad) in r.stderr
    assert "streamed" not in r.stdout


def test_the_arm_on_its_floor_refuses_a_motion_that_puts_the_gripper_through_the_floor():
    from core.arm.preset import load_preset
    from esaco_tui.cli_hil import arm_on_its_floor

    arm = load_preset()
    floor = arm_on_its_floor(arm)
    home = np.asarray(arm.home, float)
    down = np.radians([104.4, -69.3, 56.1, 44.0, 7.3, -106.5])  # the gripper 43 cm below z = 0
    t = np.linspace(0.0, 20.0, 201)
    s = (1 - np.cos(np.pi * np.minimum(t, 20 - t) / 10)) / 2  # home -> down -> home, at rest
    q = home + s[:, None] * (down - home)
    motion, why, _ = pipeline.motion_for(floor, ArmTrajectory(t, q))
    assert motion is None and "hits obstacle floor" in why, why
    # the same motion above a floor far below passes: it is the floor that refused it
    lowered = sc.Scenario(
        **{**floor.__dict__, "obstacles": tuple(
            sc.Box(b.name, (b.min[0], b.min[1], b.min[2] - 1.0), (b.max[0], b.max[1], -1.0))
            for b in floor.obstacles
        )}
    )  # fmt: skip
    motion, why, _ = pipeline.motion_for(lowered, ArmTrajectory(t, q))
    assert motion is not None, why


@settings(max_examples=60, deadline=None)
@given(
    home=st.lists(st.floats(-60, 60), min_size=6, max_size=6),
    amplitude=st.floats(0.0, 180.0),
    seed=st.integers(0, 2**16),
    duration=st.floats(0.5, 8.0),
)
def test_a_synthetic_test_motion_leaves_its_pose_and_comes_back_within_the_boards_limits(
    home, amplitude, seed, duration
):
    from hil.board import LIMITS, synthetic_trajectory

    home = [min(max(h, lim.min_deg), lim.max_deg) for h, lim in zip(home, LIMITS)]
    t, q = synthetic_trajectory(duration, 0.04, amplitude_deg=amplitude, seed=seed, home_deg=home)
    assert np.allclose(q[0], home) and np.allclose(q[-1], home, atol=1e-9)
    for j, lim in enumerate(LIMITS[:6]):
        assert q[:, j].min() >= lim.min_deg - 1e-9 and q[:, j].max() <= lim.max_deg + 1e-9
        speed = np.abs(np.diff(q[:, j])) / np.diff(t)
        assert speed.max(initial=0.0) <= lim.max_speed_deg_s  # (60 % of it, at the samples)
