"""Exports of a plan's joint motion: RAPID (.mod) parsed back, CSV, ROS JointTrajectory JSON."""

from __future__ import annotations

import csv
import io
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core import export
from core.arm import kinematics
from core.arm.preset import load_preset

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenarios" / "paper-3-obstacles.toml"


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory) -> dict:
    """One real ESACO plan of the paper scene, as `esaco plan --json` prints it."""
    from core.planners import plan
    from core.scenario import load

    mp = pytest.MonkeyPatch()
    mp.setenv("ESACO_CACHE", str(tmp_path_factory.mktemp("esaco-cache")))
    try:
        r = plan(load(PAPER))
    finally:
        mp.undo()
    assert r.success, r.message
    d = json.loads(json.dumps(r.to_json()))
    d["scenario"] = "paper-3-obstacles"
    return d


def parse_rapid(text: str) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """(axes (K, 6) deg, times (K,) s, zones) of a module written by `to_rapid`, read from the
    RAPID text alone: the jointtarget constants in the order main() moves to them, and the time
    of each move summed."""
    targets = {
        m[1]: [float(v) for v in m[2].split(",")]
        for m in re.finditer(r"CONST jointtarget (jt\d+) := \[\[([^\]]*)\]", text)
    }
    body = text[text.index("PROC main()") : text.index("ENDPROC")]
    moves = re.findall(
        r"MoveAbsJ (jt\d+), (\w+)(?:\\T:=([0-9.eE+-]+))?, (\w+), esacoGripper;", body
    )
    assert moves, "no MoveAbsJ in main()"
    axes = np.array([targets[m[0]] for m in moves])
    times = np.cumsum([0.0] + [float(m[2]) for m in moves[1:]])
    assert moves[0][2] == "", "the move to the first target is not timed"
    return axes, times, [m[3] for m in moves]


def test_rapid_module_parsed_back_gives_the_plans_targets_and_times(paper_run, tmp_path):
    out = tmp_path / "paper.mod"
    traj = export.from_run(paper_run)
    export.write(traj, out, module="paper")
    axes, times, zones = parse_rapid(out.read_text())
    t = np.asarray(paper_run["joint_trajectory"]["t_s"])
    q_deg = np.asarray(paper_run["joint_trajectory"]["q_deg"])
    # Every target is a sample of the plan at the time the module reaches it.
    k = np.argmin(np.abs(t[:, None] - times[None, :]), axis=0)
    assert np.allclose(t[k], times, atol=1e-6)
    back = np.asarray(export.IRB120_ZERO_DEG) + axes / np.asarray(export.IRB120_SIGN)
    assert np.max(np.abs(back - q_deg[k])) < 1e-4 + 1e-6  # written with 4 decimals
    assert k[0] == 0 and k[-1] == len(t) - 1 and times[-1] == pytest.approx(t[-1], abs=1e-5)
    # Between targets the controller moves on straight joint-space lines: no sample of the plan
    # is farther than the tolerance from them.
    for j in range(6):
        line = np.interp(t, times, back[:, j])
        assert np.max(np.abs(line - q_deg[:, j])) <= export.RAPID_TOL_DEG + 2e-4
    assert zones[0] == "fine" and zones[-1] == "fine" and set(zones[1:-1]) <= {"z1"}
    assert len(axes) < len(t)  # the trajectory's 5 ms samples are thinned


def test_rapid_speeddata_is_the_tcp_speed_of_each_move(paper_run):
    traj = export.from_run(paper_run)
    text = export.to_rapid(traj)
    speeds = [float(v) for v in re.findall(r"CONST speeddata sp\d+ := \[([0-9.]+),", text)]
    axes, times, _ = parse_rapid(text)
    arm = load_preset("paper-6dof")
    q = np.radians(np.asarray(export.IRB120_ZERO_DEG) + axes / np.asarray(export.IRB120_SIGN))
    tcp = kinematics.fk(arm, q)[:, :3, 3] * 1000
    chord = np.linalg.norm(np.diff(tcp, axis=0), axis=1) / np.diff(times)
    # The TCP speed along the samples of a move is at least its chord speed (the path between
    # two targets is at least as long as the straight line) and within the arm's 6.2 m/s.
    assert len(speeds) == len(chord)
    assert np.all(np.asarray(speeds) >= np.maximum(chord, 1.0) * (1 - 1e-3) - 1e-3)
    assert max(speeds) <= arm.max_tcp_speed * 1000 + 1e-6


def test_irb120_axis_convention_follows_from_the_paper_arms_fk():
    """ABB's calibration pose (upper arm vertical, forearm and tool pointing along base x) is the
    paper arm at IRB120_ZERO_DEG, and each sign says whether the D-H axis z_{i-1} there points
    along ABB's positive axis direction (+z; +y, +y; +x; +y; +x)."""
    arm = load_preset("paper-6dof")
    F = kinematics.frames(arm, np.radians(export.IRB120_ZERO_DEG))
    o, z = F[:, :3, 3], F[:, :3, 2]
    up = o[2] - o[1]
    assert np.allclose(up / np.linalg.norm(up), [0, 0, 1], atol=1e-12)
    fore = o[4] - o[3]
    assert np.allclose(fore / np.linalg.norm(fore), [1, 0, 0], atol=1e-12)
    assert np.allclose(z[7], [1, 0, 0], atol=1e-12)  # the tool
    abb = np.array([[0, 0, 1], [0, 1, 0], [0, 1, 0], [1, 0, 0], [0, 1, 0], [1, 0, 0]])
    signs = [int(round(float(np.dot(z[i], abb[i])))) for i in range(6)]
    assert signs == list(export.IRB120_SIGN)


def test_csv_has_a_header_with_units_and_the_plans_samples_in_si(paper_run):
    traj = export.from_run(paper_run)
    rows = list(csv.reader(io.StringIO(export.to_csv(traj))))
    assert rows[0] == ["t_s"] + [f"joint{i}_rad" for i in range(1, 7)]
    data = np.array(rows[1:], dtype=float)
    jt = paper_run["joint_trajectory"]
    assert np.array_equal(data[:, 0], np.asarray(jt["t_s"]))
    assert np.allclose(data[:, 1:], np.radians(jt["q_deg"]), atol=1e-15)


def test_ros_json_is_a_joint_trajectory_whose_times_and_speeds_match_the_plan(paper_run):
    traj = export.from_run(paper_run)
    msg = json.loads(export.render(traj, ".json"))
    assert msg["joint_names"] == [f"joint{i}" for i in range(1, 7)]
    pts = msg["points"]
    jt = paper_run["joint_trajectory"]
    assert len(pts) == len(jt["t_s"])
    tfs = np.array(
        [p["time_from_start"]["sec"] + p["time_from_start"]["nanosec"] * 1e-9 for p in pts]
    )
    assert all(0 <= p["time_from_start"]["nanosec"] < 1_000_000_000 for p in pts)
    assert np.allclose(tfs, jt["t_s"], atol=1e-9)
    pos = np.array([p["positions"] for p in pts])
    vel = np.array([p["velocities"] for p in pts])
    assert np.allclose(pos, np.radians(jt["q_deg"]), atol=1e-15)
    # The speed at an inner sample lies between the speeds of the intervals on either side
    # (within the curvature of one 5 ms step), and is zero at rest at both ends.
    v = np.diff(pos, axis=0) / np.diff(tfs)[:, None]
    lo, hi = np.minimum(v[:-1], v[1:]), np.maximum(v[:-1], v[1:])
    slack = 0.05 * np.max(np.abs(v))
    assert np.all((vel[1:-1] >= lo - slack) & (vel[1:-1] <= hi + slack))
    assert np.all(vel[0] == 0) and np.all(vel[-1] == 0)


@settings(max_examples=50, deadline=None)
@given(
    st.lists(st.floats(-3, 3), min_size=3, max_size=40),
    st.floats(0.01, 1.0),
)
def test_kept_samples_keep_every_sample_within_the_tolerance(values, tol):
    t = np.arange(len(values), dtype=float) * 0.005
    q = np.column_stack([np.cumsum(values), -np.cumsum(values[::-1])])
    keep = export.keep_samples(t, q, tol)
    assert keep[0] == 0 and keep[-1] == len(t) - 1 and np.all(np.diff(keep) > 0)
    for j in range(2):
        assert np.max(np.abs(np.interp(t, t[keep], q[keep, j]) - q[:, j])) <= tol + 1e-9


def esaco(*args):
    return subprocess.run(
        [sys.executable, "-m", "esaco_tui.cli", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )


def _one_line_error(p, *words):
    assert p.returncode == 2, (p.returncode, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in p.stderr, p.stderr
    for w in words:
        assert w in lines[0], lines[0]


def test_cli_writes_each_format_and_refuses_bad_input_in_one_line(paper_run, tmp_path):
    run = tmp_path / "run.json"
    run.write_text(json.dumps(paper_run) + "\n")
    for ext in (".mod", ".csv", ".json"):
        p = esaco("export", run, "--to", tmp_path / f"out{ext}")
        assert p.returncode == 0, p.stderr
        assert (tmp_path / f"out{ext}").stat().st_size > 0
    _one_line_error(esaco("export", run, "--to", tmp_path / "out.txt"), "unknown export format")
    failed = dict(paper_run, success=False, message="no path: boxed in", joint_trajectory=None)
    (tmp_path / "failed.json").write_text(json.dumps(failed))
    _one_line_error(
        esaco("export", tmp_path / "failed.json", "--to", tmp_path / "f.mod"), "failed", "boxed in"
    )
    point = dict(paper_run, joint_trajectory=None)
    (tmp_path / "point.json").write_text(json.dumps(point))
    _one_line_error(esaco("export", tmp_path / "point.json", "--to", tmp_path / "p.csv"), "no arm")
    _one_line_error(
        esaco("export", tmp_path / "none.json", "--to", tmp_path / "p.csv"), "no such file"
    )
    _one_line_error(
        esaco("export", run, "--seed", 99, "--to", tmp_path / "p.csv"), "no run with seed 99"
    )
    (tmp_path / "junk.json").write_text("{not json\n")
    _one_line_error(esaco("export", tmp_path / "junk.json", "--to", tmp_path / "p.csv"), "line 1")


def test_rapid_refuses_an_arm_whose_axes_are_not_the_irb120s():
    t = np.linspace(0, 1, 5)
    q = np.zeros((5, 6))
    with pytest.raises(export.ExportError, match="IRB 120"):
        export.to_rapid(export.Joints(t, q, tuple(f"j{i}" for i in range(6)), arm="ur5"))
    with pytest.raises(export.ExportError, match="6-axis"):
        export.to_rapid(export.Joints(t, np.zeros((5, 7)), tuple(f"j{i}" for i in range(7))))
    # the paper arm's q2 = -30 deg is axis 2 = 120 deg, beyond the IRB 120's 110
    q[:, 1] = math.radians(-30)
    with pytest.raises(export.ExportError, match="axis 2"):
        export.to_rapid(export.Joints(t, q, tuple(f"j{i}" for i in range(6))))


def test_a_typed_trajectory_of_a_seven_joint_arm_exports_with_its_joint_names(tmp_path):
    from core.interfaces import ArmTrajectory

    names = tuple(f"panda_joint{i}" for i in range(1, 8))
    t = np.linspace(0.0, 1.0, 11)
    q = np.outer(np.sin(np.pi * t), np.linspace(0.1, 0.7, 7))
    traj = ArmTrajectory(t, q, names)
    msg = json.loads(export.render(traj, ".json"))
    assert msg["joint_names"] == list(names)
    assert np.allclose([p["positions"] for p in msg["points"]], q)
    header = export.to_csv(traj).splitlines()[0]
    assert header == "t_s," + ",".join(f"{n}_rad" for n in names)
    with pytest.raises(export.ExportError, match="6-axis"):
        export.to_rapid(traj)
    # and from a plan's JSON, where a URDF arm's plan gives the names beside the trajectory
    run = {"success": True, "seed": 1, "arm": "panda", "joint_names": list(names)}
    run["joint_trajectory"] = {"t_s": t.tolist(), "q_deg": np.degrees(q).tolist()}
    assert export.from_run(run).joint_names == names
