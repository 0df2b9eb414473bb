"""One source of joint limits: the arm file declares the arm, the board's actuator profile
(firmware/limits.csv: servo calibration, pins, the board's range and speed limits) is checked
against it, the firmware's compiled table is generated from it, and timing uses the tighter."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from core import scenario as sc
from core.arm import actuators
from core.arm.pipeline import arm_of
from core.arm.preset import load_preset

REPO = Path(__file__).resolve().parents[2]
PAPER = REPO / "scenarios" / "paper-3-obstacles.toml"


def test_the_paper_arm_names_the_boards_profile_and_the_profile_fits_it():
    arm = load_preset("paper-6dof")
    profile = actuators.profile_of(arm)
    assert profile is not None and Path(profile.source) == actuators.DEFAULT_PROFILE.resolve()
    assert actuators.mismatches(arm, profile) == []


def test_a_profile_wider_than_the_arm_is_refused_naming_the_file_and_joint(tmp_path):
    text = actuators.DEFAULT_PROFILE.read_text().replace("q2,1,-70,120", "q2,1,-80,120")
    bad = tmp_path / "limits.csv"
    bad.write_text(text)
    arm = load_preset("paper-6dof")
    problems = actuators.mismatches(arm, actuators.load_profile(bad))
    assert problems and all(str(bad) in p and "q2" in p for p in problems)
    assert "wider than the arm" in problems[0]  # (and -80 deg needs a pulse below the clamp)
    with pytest.raises(actuators.ProfileError, match="wider than the arm"):
        actuators.limited(arm, actuators.load_profile(bad))


def test_the_firmwares_compiled_table_is_the_one_generated_from_the_profile():
    """firmware/joint_table.h (JOINT_TABLE and the servo pins) is what the CSV gives; after an
    edit of limits.csv, `python -m core.arm.actuators` regenerates it."""
    text = actuators.c_header(actuators.load_profile())
    assert actuators.HEADER.read_text() == text
    assert actuators.main(["--check"]) == 0


def test_the_generated_table_changes_with_the_profile(tmp_path):
    """The check above can fail: another speed limit gives another table."""
    text = actuators.DEFAULT_PROFILE.read_text().replace("q1,0,-170,170,120", "q1,0,-170,170,110")
    other = tmp_path / "limits.csv"
    other.write_text(text)
    assert actuators.c_header(actuators.load_profile(other)) != actuators.HEADER.read_text()
    assert "{-1700,  1700,  1100," in actuators.c_header(actuators.load_profile(other))


def test_the_host_codec_reads_the_same_numbers():
    from hil import protocol

    profile = actuators.load_profile()
    for c, lim in zip(profile.channels, protocol.load_limits()):
        assert c.joint == lim.name and c.pin == lim.pin
        assert math.degrees(c.lo) == pytest.approx(lim.min_deg)
        assert math.degrees(c.max_speed) == pytest.approx(lim.max_speed_deg_s)
        assert c.angle_of(1700.0) == pytest.approx(math.radians(lim.angle_from_us(1700.0)))


def test_timing_uses_the_tighter_of_the_arms_and_the_boards_speed_limits():
    arm = load_preset("paper-6dof")
    profile = actuators.profile_of(arm)
    timed = arm_of(sc.load(PAPER))
    board = np.array([c.max_speed for c in profile.joints]) - actuators.ROUNDING_SPEED
    assert np.allclose(timed.max_speed, np.minimum(arm.max_speed, board))
    assert np.all(timed.max_speed < arm.max_speed)  # every joint of this board is slower
    assert np.allclose(timed.lower, np.maximum(arm.lower, [c.lo for c in profile.joints]))


def test_a_copy_of_the_preset_elsewhere_names_the_same_board_and_a_wrong_path_is_one_error(
    tmp_path,
):
    from core.arm.preset import PRESET_DIR, ArmPresetError

    text = (PRESET_DIR / "paper-6dof.toml").read_text()
    copy = tmp_path / "my-arm.toml"
    copy.write_text(text)
    assert Path(load_preset(str(copy)).actuators) == actuators.DEFAULT_PROFILE.resolve()
    wrong = tmp_path / "wrong.toml"
    wrong.write_text(text.replace('actuators = "../../firmware/limits.csv"', 'actuators = "x.csv"'))
    with pytest.raises(ArmPresetError, match="actuators: no such actuator profile"):
        load_preset(str(wrong))
