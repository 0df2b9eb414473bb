"""Arms from URDF: the paper arm's URDF against its D-H table, and the UR5, Panda and SO-100 of
the example-robot-data wheel planned end to end by `esaco plan`."""

from __future__ import annotations

import functools
import json
import math
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core import scenario as sc
from core.arm import energy, kinematics, urdf
from core.arm.preset import PRESET_DIR, load_preset
from core.arm.scene import arm_of

ROOT = Path(__file__).resolve().parents[2]
PAPER_URDF = PRESET_DIR / "paper-6dof.urdf"
SCENES = {
    "ur5": ROOT / "scenarios" / "ur5-pick-place.toml",
    "panda": ROOT / "scenarios" / "panda-shelf.toml",
    "so100": ROOT / "scenarios" / "so100-desk.toml",
    "ur5-mesh": ROOT / "scenarios" / "ur5-mesh-cell.toml",  # an STL fixture in the cell
}


def paper_from_urdf() -> urdf.UrdfArm:
    spec = urdf.parse_table(
        {"urdf": str(PAPER_URDF), "base_link": "base_link", "tip_link": "tcp"}, str(PAPER_URDF)
    )
    return urdf.load(spec)


_NUMBER = re.compile(r"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")


def test_the_committed_paper_urdf_is_what_the_generator_writes():
    """Text for text, and number for number to 1e-12: the inertias go through numpy's norm,
    whose last bit depends on the CPU's BLAS kernels (it differed on an AMD EPYC host)."""
    committed = PAPER_URDF.read_text(encoding="utf-8")
    written = urdf.dh_to_urdf(load_preset("paper-6dof"))
    assert _NUMBER.split(committed) == _NUMBER.split(written)
    a = [float(x) for x in _NUMBER.findall(committed)]
    b = [float(x) for x in _NUMBER.findall(written)]
    assert len(a) == len(b) and np.allclose(a, b, rtol=1e-12, atol=1e-15)


_DH = load_preset("paper-6dof")
_q = st.tuples(*(st.floats(lk.lo, lk.hi) for lk in _DH.links))


@settings(max_examples=200, deadline=None)
@given(_q)
def test_paper_arm_fk_from_its_urdf_equals_its_dh_fk(q):
    arm = paper_from_urdf()
    T_urdf = arm.fk(np.array(q))
    T_dh = kinematics.fk(_DH, np.array(q))
    assert np.max(np.abs(T_urdf[:3, 3] - T_dh[:3, 3])) <= 1e-9
    assert np.max(np.abs(T_urdf[:3, :3] - T_dh[:3, :3])) <= 1e-9


def test_paper_arm_torques_from_its_urdf_equal_the_dh_models():
    arm = paper_from_urdf()
    rng = np.random.default_rng(3)
    q = rng.uniform(_DH.lower, _DH.upper, (20, 6))
    qd, qdd = rng.normal(size=(20, 6)), rng.normal(size=(20, 6)) * 5
    assert np.allclose(
        arm.torques(q, qd, qdd, 0.4), energy.torques(_DH, q, qd, qdd, 0.4), atol=1e-9
    )


def test_numerical_ik_of_the_paper_arm_finds_the_analytic_ik_pose():
    arm = paper_from_urdf()
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = rng.uniform(_DH.lower, _DH.upper)
        T = kinematics.fk(_DH, q)
        qi = arm.ik(T, q + rng.normal(scale=0.05, size=6))
        assert qi is not None
        assert np.all(arm.within_limits(qi))
        assert np.linalg.norm(kinematics.fk(_DH, qi)[:3, 3] - T[:3, 3]) < 1e-9


def esaco(*args):
    return subprocess.run(
        [sys.executable, "-m", "esaco_tui.cli", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=600,
    )


def urdf_limits(scene: sc.Scenario) -> dict[str, tuple[float, float]]:
    """The joint limits as the URDF file writes them, read with ElementTree (not pinocchio)."""
    root = ET.parse(arm_of(scene).spec.urdf).getroot()
    out = {}
    for j in root.iter("joint"):
        lim = j.find("limit")
        if j.get("type") in ("revolute", "prismatic") and lim is not None:
            out[j.get("name")] = (float(lim.get("lower")), float(lim.get("upper")))
    return out


@pytest.fixture(scope="module", params=sorted(SCENES))
def planned(request, tmp_path_factory):
    path = SCENES[request.param]
    p = esaco("plan", path, "--json")
    assert p.returncode == 0, p.stderr
    return request.param, sc.load(path), json.loads(p.stdout.splitlines()[0])


def test_urdf_arm_plans_succeed_with_the_whole_arm_clear(planned):
    name, scene, run = planned
    assert run["success"] and run["collision_free"] and run["arm_collision_free"], run["message"]
    assert run["min_clearance_cm"] > 0
    assert run["duration_s"] > 0 and run["energy_j"] > 0
    # The executed samples, checked again with coal (pinocchio's own collision library, not the
    # python-fcl code the stage used) against the real boxes and meshes: every URDF collision
    # element.
    import coal
    import pinocchio as pin

    arm = arm_of(scene)
    origin = np.asarray(scene.workspace.origin_in_base)
    gd = pin.GeometryData(arm.geom)
    q = np.radians(run["joint_trajectory"]["q_deg"])
    boxes = []
    for b in scene.obstacles:
        lo, hi = np.asarray(b.min) + origin, np.asarray(b.max) + origin
        boxes.append((coal.Box(*(hi - lo)), coal.Transform3s(np.eye(3), (lo + hi) / 2)))
    for mo in scene.meshes:
        m = mo.mesh()
        bvh = coal.BVHModelOBBRSS()
        bvh.beginModel(len(m.faces), len(m.vertices))
        bvh.addVertices(np.asarray(m.vertices, dtype=np.float64) + origin)
        bvh.addTriangles(np.asarray(m.faces, dtype=np.int64))
        bvh.endModel()
        boxes.append((bvh, coal.Transform3s()))
    assert len(boxes) == len(scene.obstacles) + len(scene.meshes) > 0
    for qk in q[:: max(1, len(q) // 200)]:
        pin.updateGeometryPlacements(arm.model, arm.data, arm.geom, gd, qk)
        for g, M in zip(arm.geom.geometryObjects, gd.oMg):
            Mb = arm._base_inv * M
            tf = coal.Transform3s(Mb.rotation, Mb.translation)
            for box, btf in boxes:
                req, res = coal.CollisionRequest(), coal.CollisionResult()
                assert coal.collide(g.geometry, tf, box, btf, req, res) == 0, (name, g.name)


def test_urdf_arm_plans_keep_every_sample_within_the_urdfs_joint_limits(planned):
    name, scene, run = planned
    limits = urdf_limits(scene)
    names = run["joint_names"]
    q = np.radians(np.asarray(run["joint_trajectory"]["q_deg"]))
    assert q.shape[1] == len(names) == {"ur5": 6, "panda": 7, "so100": 5, "ur5-mesh": 6}[name]
    lo = np.array([limits[n][0] for n in names])
    hi = np.array([limits[n][1] for n in names])
    # q_deg is rounded to 1e-6 degrees in the JSON
    slack = math.radians(1e-6)
    assert np.all(q >= lo - slack) and np.all(q <= hi + slack)


def test_urdf_arm_fk_of_ik_is_on_the_path(planned):
    name, scene, run = planned
    arm = arm_of(scene)
    assert run["ik_max_error_m"] < 1e-6
    origin = np.asarray(scene.workspace.origin_in_base)
    path = np.asarray(run["path_cm"]) / 100 + origin
    # densify, as the arm stage does, then solve again from the home pose
    from core.arm.pipeline import PATH_STEP, resample

    pts = resample(path, PATH_STEP)
    seg = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))]
    rots = kinematics.orientations(None, None, seg / seg[-1])
    u, q, bad = arm.solve_path(pts, rots)
    assert bad is None
    on = u == np.round(u)  # the poses at the path's own samples
    err = np.linalg.norm(arm.fk(q[on])[:, :3, 3] - pts[u[on].astype(int)], axis=1)
    assert np.max(err) < 1e-6
    assert np.all(arm.within_limits(q))
    assert np.max(np.abs(np.diff(q, axis=0))) <= 0.1 + 1e-12  # one continuous branch


def test_a_seven_joint_arms_ik_is_seeded_from_the_previous_pose():
    scene = sc.load(SCENES["panda"])
    arm = urdf.load(scene.arm.urdf)
    assert arm.n == 7
    home = np.asarray(arm.home)
    T0 = arm.fk(home)
    # a straight line of poses; each solved from the last is close to it (the redundancy does
    # not jump), and the same pose from a different seed may land elsewhere on the self-motion
    line = T0[:3, 3] + np.linspace(0, 1, 30)[:, None] * np.array([0.0, 0.15, -0.1])
    q = home
    for p in line:
        T = T0.copy()
        T[:3, 3] = p
        qn = arm.ik(T, q)
        assert qn is not None and np.all(arm.within_limits(qn))
        assert np.linalg.norm(arm.fk(qn)[:3, 3] - p) < 1e-9
        assert np.max(np.abs(qn - q)) < 0.1
        q = qn


def test_a_urdf_scenario_with_a_missing_link_is_one_line_naming_the_key(tmp_path):
    text = SCENES["ur5"].read_text().replace('tip_link = "tool0"', 'tip_link = "tool9"')
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    p = esaco("check", bad)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "arm.tip_link" in lines[0] and "tool9" in lines[0], p.stderr
    text = SCENES["ur5"].read_text().replace("ur5_robot.urdf", "nope.urdf")
    bad.write_text(text)
    p = esaco("check", bad)
    assert p.returncode == 2 and "arm.urdf" in p.stderr and "nope.urdf" in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1


def test_a_urdf_scenario_saves_and_loads_back_equal(tmp_path):
    s = sc.load(SCENES["so100"])
    out = tmp_path / "so100.toml"
    sc.save(s, out)
    assert sc.load(out) == s


@pytest.mark.parametrize("name", ["ur5", "panda", "so100"])
def test_urdf_ik_from_a_nearby_seed_returns_the_pose_within_the_limits(name):
    """FK(IK(FK(q))) = FK(q) for random q in the limits, the IK seeded near q (as along a path):
    hypothesis draws the configurations. Configurations at a kinematic singularity (the task
    Jacobian loses rank: an elbow folded flat, aligned wrist axes) are left out: there the
    pose does not fix the nearby joints' motion and no Newton-type solver converges quickly."""
    import pinocchio as pin
    from hypothesis import assume

    arm = arm_of(sc.load(SCENES[name]))

    @settings(max_examples=30, deadline=None)
    @given(
        st.lists(st.floats(0.0, 1.0), min_size=arm.n, max_size=arm.n),
        st.lists(st.floats(-0.05, 0.05), min_size=arm.n, max_size=arm.n),
    )
    def check(u, dq):
        q = arm.lower + np.asarray(u) * (arm.upper - arm.lower)
        T = arm.fk(q)
        _, J = arm._error(pin.SE3(T[:3, :3], T[:3, 3]), q)
        sv = np.linalg.svd(J, compute_uv=False)
        # the rank the task can have: with five joints (position and tool axis) the last joint
        # turns about the tool axis, which that task leaves free
        rank = min(J.shape) - (1 if arm.orientation == "axis" else 0)
        assume(sv[rank - 1] > 1e-3 * sv[0])
        qi = arm.ik(T, q + np.asarray(dq))
        assert qi is not None
        assert np.all(qi >= arm.lower) and np.all(qi <= arm.upper)
        assert np.linalg.norm(arm.fk(qi)[:3, 3] - T[:3, 3]) < 1e-9

    check()


# -- the whole-arm check of a URDF arm: exact distances only where they can change the answer ---


def _stage_inputs(name: str):
    """(collision, arm, spline, grid) that the arm stage checks for a scene's plan."""
    from core import pipeline
    from core.arm import pipeline as arm_pipeline

    seen = {}
    real = arm_pipeline.check_path

    def grab(col, arm, spline, grid, rho=None):
        seen.setdefault("args", (col, arm, spline, grid))
        return real(col, arm, spline, grid, rho)

    arm_pipeline.check_path = grab
    try:
        pipeline.run(sc.load(SCENES[name]), seed=1, motion=False)
    finally:
        arm_pipeline.check_path = real
    return seen["args"]


@pytest.fixture(scope="module", params=sorted(SCENES))
def stage(request):
    return request.param, _stage_inputs(request.param)


def _flat(checked):
    hit, clearance = checked
    return (None if hit is None else (hit[0].body, hit[0].obstacle, hit[1])), clearance


def test_a_urdf_arms_checked_path_is_the_same_with_lower_bounds_as_measured_all_exactly(
    stage, monkeypatch
):
    from core.arm.pipeline import check_path

    name, (col, arm, spline, grid) = stage
    monkeypatch.setattr(urdf, "BOUND_PAYS", math.inf)  # the bounds never used: every one exact
    reference = _flat(check_path(col, arm, spline, grid))
    monkeypatch.setattr(urdf, "BOUND_PAYS", 0.0)  # the bounds always used
    assert _flat(check_path(col, arm, spline, grid)) == reference, name
    # and where the path hits: a box on the path's middle sample, the same hit either way
    q_mid = spline(grid[len(grid) // 2])
    tcp = arm.fk(q_mid[None, :])[0, :3, 3]
    blocked = urdf.UrdfCollision(
        arm, col.obstacles + urdf.box_obstacles([("IN_THE_WAY", tcp - 0.02, tcp + 0.02)])
    )
    monkeypatch.setattr(urdf, "BOUND_PAYS", math.inf)
    hit = _flat(check_path(blocked, arm, spline, grid))
    assert hit[0] is not None and hit[0][1] == "IN_THE_WAY"
    monkeypatch.setattr(urdf, "BOUND_PAYS", 0.0)
    again = _flat(check_path(blocked, arm, spline, grid))
    # the same place and obstacle; where two bodies touch it at once (a gripper's two fingers)
    # fcl may name either, so the body named must be one that touches it there
    assert again[1] == 0.0 and again[0][1:] == hit[0][1:]
    assert again[0][0] in _bodies_touching(blocked, spline(again[0][2]), "IN_THE_WAY")


def _bodies_touching(col, q, obstacle: str) -> set[str]:
    import fcl

    col.place(q)
    names = [n for n, *_ in col.obstacles]
    target = col._obstacle_objs[names.index(obstacle)]
    return {
        name
        for body, name in zip(col._bodies, col.body_names)
        if fcl.collide(body, target, fcl.CollisionRequest(), fcl.CollisionResult())
    }


@functools.cache
def _ur5_mesh_stage():
    return _stage_inputs("ur5-mesh")


@settings(max_examples=40, deadline=None)
@given(u=st.lists(st.floats(0.0, 1.0), min_size=6, max_size=6))
def test_the_lower_bound_of_a_urdf_arms_clearance_is_never_above_the_exact_one(u):
    """At any configuration within the limits (the UR5 by its STL fixture and boxes)."""
    col, arm, _, _ = _ur5_mesh_stage()
    lo, hi = np.asarray(arm.lower), np.asarray(arm.upper)
    q = lo + np.asarray(u) * (hi - lo)
    col.place(q)
    bound = col.lower_bound()
    if col.hit() is not None:
        assert bound == 0.0
        try:  # fcl answers 0 or -1 where they touch: -1 is never taken as a clearance
            d = col.distance()
        except urdf.DistanceFailure as e:
            assert e.value < 0
        else:
            assert d <= 1e-6
    else:
        exact = col.distance()
        assert 0.0 <= bound <= exact, (bound, exact)


@settings(max_examples=200, deadline=None)
@given(
    r=st.lists(st.floats(-10, 10), min_size=3, max_size=3),
    w=st.lists(st.floats(-10, 10), min_size=21, max_size=21),
)
def test_the_iks_cross_product_is_numpys_bit_for_bit(r, w):
    r = np.asarray(r)
    W = np.asarray(w).reshape(3, 7)
    assert urdf._cross_rows(r, W).tobytes() == np.cross(r, W.T).T.tobytes()


def test_a_mesh_written_again_is_read_again_and_two_elements_on_one_file_get_their_own_bvh(
    tmp_path,
):
    import os

    import trimesh

    f = tmp_path / "part.stl"
    trimesh.creation.box((0.1, 0.1, 0.1)).export(f)
    first, _ = urdf._mesh_bvh(str(f), (1.0, 1.0, 1.0))
    assert urdf._mesh_bvh(str(f), (1.0, 1.0, 1.0))[0] is first  # kept
    trimesh.creation.box((0.2, 0.1, 0.1)).export(f)
    st = os.stat(f)
    os.utime(f, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))  # a new modification time
    again, bounds = urdf._mesh_bvh(str(f), (1.0, 1.0, 1.0))
    assert again is not first and np.allclose(bounds[1] - bounds[0], (0.2, 0.1, 0.1))
    # two links on the same mesh file: each its own BVH, so a hit names its own link
    trimesh.creation.box((0.05, 0.05, 0.2)).export(tmp_path / "link.stl")
    joint = """<joint name="{n}" type="revolute"><parent link="{p}"/><child link="{c}"/>
      <origin xyz="0 0 {z}"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10"
      velocity="2"/></joint>"""
    link = """<link name="{n}"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01"
      izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial><collision><geometry>
      <mesh filename="{mesh}"/></geometry></collision></link>"""
    (tmp_path / "two.urdf").write_text(
        '<robot name="two"><link name="base_link"/>'
        + link.format(n="a", mesh=tmp_path / "link.stl") + link.format(n="b", mesh=tmp_path / "link.stl") + '<link name="tip"/>'
        + '<link name="c"/><link name="d"/><link name="e"/>'
        + joint.format(n="j1", p="base_link", c="a", z=0.1)
        + joint.format(n="j2", p="a", c="b", z=0.3)
        + joint.format(n="j3", p="b", c="c", z=0.3)  # five joints: the least a chain may have
        + joint.format(n="j4", p="c", c="d", z=0.0)
        + joint.format(n="j5", p="d", c="e", z=0.0)
        + '<joint name="j6" type="fixed"><parent link="e"/><child link="tip"/>'
        '<origin xyz="0 0 0.3"/></joint></robot>'
    )  # fmt: skip
    spec = urdf.parse_table(
        {"urdf": "two.urdf", "base_link": "base_link", "tip_link": "tip"},
        str(tmp_path / "scene.toml"),
    )
    arm = urdf.load(spec)
    col = urdf.UrdfCollision(arm, [])
    assert len(col.body_names) == 2 and len(col._body_names) == 2  # two geometries, two names
