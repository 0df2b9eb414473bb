"""Every arm gets every feature: the SO-100 (a five-joint URDF arm whose arm file names an
actuator profile and jaws) gets the allowed-cell mask and the tool boxes, the grasp check and a
verified board Motion, as the paper's D-H arm does (core.interfaces.Arm)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from core import pipeline, planners
from core import scenario as sc
from core.arm import actuators, mask
from core.arm.scene import arm_of, scene_of

ROOT = Path(__file__).resolve().parents[2]
SO100 = ROOT / "scenarios" / "so100-desk.toml"


@pytest.fixture(scope="module")
def run():
    return pipeline.run(sc.load(SO100))


def test_the_so100_board_profile_is_the_uno_narrowed_to_the_arm():
    """Its channels are the board's (firmware/limits.csv): the same pins, calibration and speed
    limits, each range within the board's (the firmware never refuses what the host verified)
    and within the URDF's (the board is never looser than the arm)."""
    board = actuators.load_profile(actuators.DEFAULT_PROFILE)
    arm = arm_of(sc.load(SO100))
    prof = actuators.profile_of(arm)
    assert Path(prof.source).name == "so100-board.csv"
    assert actuators.mismatches(_urdf_arm(), prof) == []
    for b, c in zip(board.channels, prof.channels, strict=True):
        same = ("joint", "index", "max_speed", "centre_us", "us_per_rad", "min_us", "max_us", "pin")
        assert all(getattr(b, k) == getattr(c, k) for k in same), c.joint
        assert b.lo <= c.lo < c.hi <= b.hi, c.joint


def _urdf_arm():
    """The SO-100 as its URDF alone limits it (no board)."""
    from core.arm import urdf

    return urdf.load(arm_of(sc.load(SO100)).spec)


def test_the_so100_plans_within_the_tighter_of_its_urdf_and_its_board(run):
    arm, own = arm_of(sc.load(SO100)), _urdf_arm()
    prof = actuators.profile_of(arm)
    for j, c in enumerate(prof.joints[: arm.dof]):
        assert arm.lower[j] == max(own.lower[j], c.lo) and arm.upper[j] == min(own.upper[j], c.hi)
        assert arm.max_speed[j] == min(own.max_speed[j], c.max_speed - actuators.ROUNDING_SPEED)
    q = run.trajectory.q
    assert np.all(q >= arm.lower - 1e-9) and np.all(q <= arm.upper + 1e-9)


def test_a_urdf_arm_gets_the_allowed_cell_mask_and_the_tool_boxes():
    s = sc.load(SO100)
    scene = scene_of(s)
    with_arm = planners.make_problem(s, scene=scene)
    point = planners.make_problem(s, arm=False)
    allowed, point_free = with_arm.grid.free, point.grid.free
    # the arm takes fewer cells than the point (some are out of its reach with the tool down)
    assert allowed.sum() < point_free.sum() and not np.any(allowed & ~point_free)
    boxes = mask.tool_boxes(scene)
    assert [n for n, _, _ in boxes] == ["block (gripper)"]
    # allowed cells: the IK solves them and the whole arm in that pose is clear
    cells = with_arm.grid.coords[allowed][::25]
    pts = scene.to_base(cells)
    rots = mask.cell_orientations(s, cells).as_matrix()
    q, ok = scene.arm.ik_batch(rots, pts, np.asarray(scene.arm.home))
    assert ok.all() and np.allclose(scene.arm.fk(q)[:, :3, 3], pts, atol=1e-6)
    assert not scene.collider().hits(q, ok).any()
    # the reasons the mask gives: some free cells have no joint solution with the tool down
    reason = mask.arm_mask(scene, with_arm.grid.coords, point_free).reason
    assert set(np.unique(reason[point_free])) <= set(mask.REASONS) | {0}
    assert (reason[point_free] == 2).any()


def test_a_urdf_arm_gets_the_grasp_check_and_a_verified_board_motion(run):
    r = run.result
    assert r.success, r.message
    assert r.extra["grasp_ok"] is True and r.extra["arm_collision_free"] is True
    m = run.motion
    assert m is not None, run.why_no_motion
    assert Path(m.profile).name == "so100-board.csv"
    assert m.trajectory.q.shape[1] == 5 and m.hold == (0.0,)
    board = m.board_q()
    assert board.shape == (len(m.trajectory), 6) and np.all(board[:, 5] == 0.0)
    assert np.array_equal(board[:, :5], m.trajectory.q)
    # the path part is the plan's trajectory on the board's grid, in the plan's time
    assert m.path_duration == pytest.approx(r.extra["duration_s"], abs=0.0015)


def test_a_part_too_heavy_for_the_so100_is_refused_before_planning():
    text = SO100.read_text().replace("mass_kg = 0.05", "mass_kg = 0.4")
    pr = pipeline.run(sc.loads(text, SO100))
    assert not pr.success and pr.motion is None
    assert pr.result.message.startswith("part too heavy: 0.4 kg > maximum load 0.25 kg")
    assert pr.result.extra["grasp_ok"] is False


def test_a_part_that_slips_in_the_so100s_jaws_fails_the_plan(tmp_path):
    """The jaws of the arm file decide the grasp (Eqs. 3, 4, 6): weak jaws let the part slip."""
    arm_dir = ROOT / "core" / "arms"
    weak = (arm_dir / "so100.toml").read_text().replace("grip_force_n = 10 ", "grip_force_n = 0.1")
    (tmp_path / "so100.toml").write_text(weak)
    (tmp_path / "so100-board.csv").write_text((arm_dir / "so100-board.csv").read_text())
    scene = tmp_path / "so100-desk.toml"
    scene.write_text(SO100.read_text().replace('preset = "so100"', 'preset = "so100.toml"'))
    assert "grip_force_n = 0.1" in weak
    pr = pipeline.run(sc.load(scene), motion=False)
    assert not pr.success and pr.result.extra["grasp_ok"] is False
    assert pr.result.message.startswith("part slips in the jaws"), pr.result.message


def _arm_file_scene(tmp_path, arm_text: str, board_text: str | None = None) -> Path:
    arm_dir = ROOT / "core" / "arms"
    (tmp_path / "so100.toml").write_text(arm_text)
    board = board_text if board_text is not None else (arm_dir / "so100-board.csv").read_text()
    (tmp_path / "so100-board.csv").write_text(board)
    scene = tmp_path / "scene.toml"
    scene.write_text(SO100.read_text().replace('preset = "so100"', 'preset = "so100.toml"'))
    return scene


def _check(scene: Path):
    import subprocess
    import sys

    return subprocess.run(
        [sys.executable, "-m", "esaco_tui.cli", "check", str(scene)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=600,
    )


@pytest.mark.parametrize(
    "old, new, says",
    [
        ('actuators = "so100-board.csv"', "actuators = 5", "actuators: must be the path"),
        ("jaw_min = 0.005 ", "jaw_min = 2 ", "grasp.jaw_min: must be a number from 0 to 1"),
        ("jaw_max = 0.05 ", "jaw_max = 0.001 ", "grasp.jaw_min: must be below grasp.jaw_max"),
        ("friction = 0.5 ", "friction = 0.5\nsqueeze = 3\n", "grasp.squeeze: unknown key"),
    ],
)
def test_a_bad_board_or_grasp_key_of_an_arm_file_is_one_line_naming_it(tmp_path, old, new, says):
    text = (ROOT / "core" / "arms" / "so100.toml").read_text()
    assert old in text
    p = _check(_arm_file_scene(tmp_path, text.replace(old, new)))
    assert p.returncode == 2 and p.stdout == "", (p.stdout, p.stderr)
    (line,) = p.stderr.splitlines()
    assert line.startswith("esaco: ") and "arm.preset (" in line and says in line, line


def test_a_board_profile_looser_than_the_arm_is_refused_at_load(tmp_path):
    text = (ROOT / "core" / "arms" / "so100.toml").read_text()
    board = (ROOT / "core" / "arms" / "so100-board.csv").read_text()
    wide = board.replace("q1,0,-114.5,114.5,", "q1,0,-170,170,")
    assert wide != board
    p = _check(_arm_file_scene(tmp_path, text, wide))
    assert p.returncode == 2, (p.stdout, p.stderr)
    (line,) = p.stderr.splitlines()
    assert "actuators: " in line and "q1: range [-170, 170] deg is wider than the arm's" in line
