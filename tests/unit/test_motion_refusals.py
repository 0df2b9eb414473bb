"""Nothing unverified reaches the board: `esaco hil stream --plan` streams only a `Motion` that
core.pipeline verified, and refuses a failed or point-only plan with one clear line (exit 1;
unreadable input exit 2) before it opens any port. A Motion cannot be built by hand."""

from __future__ import annotations

import json

import numpy as np
import pytest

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
