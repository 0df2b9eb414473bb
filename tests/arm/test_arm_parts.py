"""The arm's parts on their own: placement, envelopes (fcl), mask cache, energy, grasp, preset."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from core import scenario as sc
from core.arm import energy, grasp, kinematics, mask
from core.arm.collision import ArmCollision, origin_in_base
from core.arm.preset import ArmPresetError, load_preset, parse
from core.arm.scene import scene_of
from core.collision import BoxChecker

ROOT = Path(__file__).resolve().parents[2]
SCENES = ["paper-3-obstacles", "paper-scenario-1", "paper-scenario-2"]
ARM = load_preset()


def _lattice(s):
    ws = s.workspace
    lo, hi = np.asarray(ws.min), np.asarray(ws.max)
    shape = [int(np.floor((h - l) / ws.resolution + 1e-9)) + 1 for l, h in zip(lo, hi)]
    ii, jj, kk = np.meshgrid(*(np.arange(n) for n in shape), indexing="ij")
    return lo + ws.resolution * np.stack([ii.ravel(), jj.ravel(), kk.ravel()], axis=1)


@pytest.mark.parametrize("name", SCENES)
def test_every_free_cell_of_the_paper_scenes_is_reachable_pointing_down(name):
    s = sc.load(ROOT / "scenarios" / f"{name}.toml")
    assert s.workspace.origin_in_base is None  # the default placement
    coords = _lattice(s)
    free = BoxChecker.for_scenario(s).points_free(coords)
    pts = coords[free] + np.asarray(origin_in_base(s))
    assert np.all(np.linalg.norm(pts, axis=1) <= ARM.working_radius)
    rots = mask.cell_orientations(s, coords[free]).as_matrix()
    q, ok = kinematics.ik_batch(ARM, rots, pts, ARM.home)
    assert ok.all(), f"{(~ok).sum()} free cells out of reach"
    assert kinematics.within_limits(ARM, q).all()
    assert np.allclose(kinematics.fk(ARM, q)[:, :3, 3], pts, atol=1e-9)


def test_envelopes_follow_the_links_and_the_distance_is_exact():
    q = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    F = kinematics.frames(ARM, q)
    # A box behind the base column: the clearance is the gap to the cylinder's surface.
    col = ArmCollision(ARM, [("side", np.array([-0.25, -0.05, 0.0]), np.array([-0.2, 0.05, 0.1]))])
    col.place(F)
    assert col.hit() is None
    d, body, obstacle = col.distance()
    assert body == "base" and obstacle == "side"
    assert d == pytest.approx(0.2 - ARM.base_radius, abs=1e-6)
    # A small box at the middle of the upper arm (frames 1 -> 2) is hit by the upper arm.
    mid = (F[1, :3, 3] + F[2, :3, 3]) / 2
    col = ArmCollision(ARM, [("probe", mid - 0.005, mid + 0.005)])
    assert col.check(q).body == "upper arm"
    # A box just below the TCP is missed by 1 mm; just above the tip, the fingers hit it.
    tcp = F[7, :3, 3]
    col = ArmCollision(ARM, [("below", tcp - [0.01, 0.01, 0.02], tcp - [-0.01, -0.01, 0.001])])
    col.place(F)
    assert col.hit() is None and col.distance()[0] == pytest.approx(0.001, abs=1e-6)


def test_the_mask_is_computed_once_then_read_back_from_disk(tmp_path, monkeypatch):
    monkeypatch.setenv("ESACO_CACHE", str(tmp_path))
    s = sc.load(ROOT / "scenarios" / "paper-3-obstacles.toml")
    s = sc.loads(
        (ROOT / "scenarios" / "paper-3-obstacles.toml")
        .read_text()
        .replace("resolution = 1.0", "resolution = 2.5"),
        ROOT / "scenarios" / "paper-3-obstacles.toml",
    )
    coords = _lattice(s)
    free = BoxChecker.for_scenario(s).points_free(coords)
    first = mask.arm_mask(scene_of(s, ARM), coords, free)
    assert not first.from_disk and list(tmp_path.glob("arm-mask-*.npy"))
    mask._MEMORY.clear()
    again = mask.arm_mask(scene_of(s, ARM), coords, free)
    assert again.from_disk and np.array_equal(again.allowed, first.allowed)
    assert not np.any(first.allowed & ~free)


def test_rnea_gravity_torque_matches_the_lever_arms():
    q = np.radians([20, 50, -40, 30, 60, -20])
    tau = energy.torques(ARM, q[None], np.zeros((1, 6)), np.zeros((1, 6)), payload_kg=1.0)[0]
    F = kinematics.frames(ARM, q)
    # Centres of mass: link i at the middle of its D-H segment, gripper halfway to the TCP,
    # the part at the TCP (energy.build_model); torque of gravity about joint 2's axis (z1).
    coms, masses = [], []
    for i, lk in enumerate(ARM.links):
        Tj = F[i] @ kinematics.dh(q[i], 0.0, 0.0, 0.0)
        coms.append((Tj @ np.array([lk.a / 2, 0, lk.d / 2, 1]))[:3])
        masses.append(lk.mass)
    z6, o6 = F[6, :3, 2], F[6, :3, 3]
    coms += [o6 + z6 * ARM.gripper.length / 2, F[7, :3, 3]]
    masses += [ARM.gripper.mass, 1.0]
    o1, z1 = F[1, :3, 3], F[1, :3, 2]
    expected = 0.0
    for c, m in zip(coms[1:], masses[1:]):
        expected += np.dot(np.cross(c - o1, [0, 0, -9.81 * m]), z1)
    assert tau[1] == pytest.approx(-expected, rel=1e-9)


def test_energy_is_the_integral_of_absolute_power():
    t = np.linspace(0, 2, 2001)
    tau = np.tile([2.0, -1.0, 0, 0, 0, 0], (len(t), 1))
    qd = np.tile([0.5, 1.0, 0, 0, 0, 0], (len(t), 1))
    assert energy.energy(t, tau, qd) == pytest.approx((1.0 + 1.0) * 2)


def test_three_grasp_failures_have_three_distinct_messages():
    wide = grasp.check_grasp(ARM, ARM.gripper.jaw_max * 1.5, 0.5, 1.0)
    heavy = grasp.check_grasp(ARM, 0.02, ARM.max_load + 0.5, 1.0)
    # 2 mu F = 40 N holds 2.5 kg up to a = 40 / 2.5 - 9.81 = 6.2 m/s^2.
    slips = grasp.check_grasp(ARM, 0.02, 2.5, 9.0)
    holds = grasp.check_grasp(ARM, 0.02, 2.5, 3.0)
    assert not wide.ok and wide.message.startswith("part too wide")
    assert not heavy.ok and heavy.message.startswith("part too heavy")
    assert not slips.ok and slips.message.startswith("part slips") and slips.slip_m > grasp.SLIP_TOL
    assert holds.ok and holds.slip_m < grasp.SLIP_TOL
    assert len({wide.message, heavy.message, slips.message}) == 3


def test_a_bad_arm_file_is_one_line_per_problem_naming_the_key(tmp_path):
    text = (ROOT / "core" / "arms" / "paper-6dof.toml").read_text()
    bad = tmp_path / "bad-arm.toml"
    bad.write_text(text.replace("d = 335", 'd = "tall"').replace("friction = 0.5", "friction = -1"))
    with pytest.raises(ArmPresetError) as e:
        load_preset(str(bad))
    lines = e.value.lines()
    assert any("links[0].d: must be a finite number" in x for x in lines)
    assert any("gripper.friction: must be > 0" in x for x in lines)
    assert all(str(bad) in x and "\n" not in x for x in lines)
    scen = tmp_path / "s.toml"
    scen.write_text(
        (ROOT / "scenarios" / "paper-3-obstacles.toml").read_text()
        + '\n[arm]\npreset = "bad-arm.toml"\n'
    )
    with pytest.raises(sc.ScenarioError) as e2:
        sc.load(scen)
    assert any(x.startswith(f"{scen}: arm.preset") for x in e2.value.lines())
    with pytest.raises(ArmPresetError):
        parse({"format": "esaco-arm/1"}, "x.toml")
