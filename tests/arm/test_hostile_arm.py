"""Hostile arms, grippers and link meshes (issue 33): a typo or a NaN in a URDF, a link mesh or
the gripper table never becomes an "arm clear" verdict, a crash or an unbounded run. Each case
runs the real `esaco` command in a process of its own under a memory limit; the fail-closed
contract of the whole-arm check is tested on python-fcl itself."""

from __future__ import annotations

import json
import os
import re
import resource
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from core.arm import urdf
from core.arm.preset import PRESET_DIR

ROOT = Path(__file__).resolve().parents[2]
PAPER_URDF = PRESET_DIR / "paper-6dof.urdf"
MEMORY = 3 * 1024**3  # bytes of data a checked process may take; a bound not enforced dies here

# A cell with a box over the arm's start pose: the intact paper arm cannot take the start.
OVERHEAD = """format = "esaco-scenario/1"
name = "overhead"
units = "cm"
[workspace]
min = [0, 0, 0]
max = [25, 25, 50]
resolution = 2.0
[start]
position = [2, 10, 2]
[goal]
position = [20, 10, 4]
[[obstacles]]
name = "overhead"
min = [-30, -20, 38]
max = [30, 40, 42]
[planner]
ants = 10
iterations = 10
[arm]
urdf = "arm.urdf"
base_link = "base_link"
tip_link = "tcp"
"""


def _limited() -> None:
    resource.setrlimit(resource.RLIMIT_DATA, (MEMORY, MEMORY))


def esaco(*args, timeout: float = 300) -> subprocess.CompletedProcess:
    """The real command in a process of its own with at most MEMORY bytes of data."""
    return subprocess.run(
        [sys.executable, "-m", "esaco_tui.cli", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
        preexec_fn=_limited,
    )


def one_line_errors(p: subprocess.CompletedProcess, scene: Path) -> list[str]:
    """stderr's lines, each asserted to be one `esaco: FILE: ...` line (no C++ library's)."""
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert lines, p
    for ln in lines:
        assert ln.startswith(f"esaco: {scene}: "), p.stderr
    assert "Traceback" not in p.stderr
    return lines


def overhead(tmp_path: Path, urdf_text: str) -> Path:
    (tmp_path / "arm.urdf").write_text(urdf_text)
    scene = tmp_path / "over.toml"
    scene.write_text(OVERHEAD)
    return scene


def test_the_intact_paper_arm_under_the_overhead_box_is_refused_as_a_collision(tmp_path):
    scene = overhead(tmp_path, PAPER_URDF.read_text())
    p = esaco("plan", scene, "--json")
    assert p.returncode == 1, p.stderr
    run = json.loads(p.stdout.splitlines()[0])
    assert run["success"] is False and "hits overhead" in run["message"]


@pytest.mark.parametrize("bad", ["0,05", "nan", "-0.05", "inf", "1e300", "1e-300", ""])
def test_a_typo_in_a_link_radius_over_a_box_exits_2_naming_link_and_attribute(tmp_path, bad):
    text = PAPER_URDF.read_text()
    good = '<cylinder radius="0.05" length="0.28"/>'
    assert text.count(good) == 1
    scene = overhead(tmp_path, text.replace(good, f'<cylinder radius="{bad}" length="0.28"/>'))
    p = esaco("plan", scene, "--json")
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert p.stdout == ""  # no run, so no verdict
    (line,) = one_line_errors(p, scene)
    assert "link link2" in line and "radius" in line and "arm.urdf" in line


@pytest.mark.parametrize("bad", ["nan", "-1", "inf", "1e-300", "5,0"])
def test_a_bad_link_mass_exits_2_instead_of_zeroing_the_mass(tmp_path, bad):
    text = PAPER_URDF.read_text().replace('<mass value="5.0"/>', f'<mass value="{bad}"/>', 1)
    scene = overhead(tmp_path, text)
    p = esaco("check", scene)
    assert p.returncode == 2
    (line,) = one_line_errors(p, scene)
    assert "link link2: inertial.mass" in line


def link_mesh_arm(tmp_path: Path, stl: str) -> Path:
    """The paper arm with link2's cylinder replaced by `link2.stl` named relative to the URDF
    (looked up next to it), and the overhead box."""
    text = PAPER_URDF.read_text().replace(
        '<cylinder radius="0.05" length="0.28"/>', '<mesh filename="link2.stl"/>'
    )
    (tmp_path / "link2.stl").write_text(stl)
    return overhead(tmp_path, text)


def ascii_box_stl(extents=(0.1, 0.1, 0.28)) -> str:
    import trimesh

    return trimesh.creation.box(extents=extents).export(file_type="stl_ascii")


def test_a_link_mesh_named_relative_to_its_urdf_is_found_next_to_it(tmp_path):
    scene = link_mesh_arm(tmp_path, ascii_box_stl())
    p = esaco("check", scene)
    # the arm and its mesh load (not exit 2); the overhead box then blocks the arm's cells near
    # the start, which the check reports as for any arm (exit 1: its allowed-cell mask)
    assert p.returncode == 1 and not p.stderr, (p.stdout, p.stderr)
    assert "arm        urdf" in p.stdout and "cannot be joined" in p.stdout, p.stdout


@pytest.mark.parametrize("bad", ["nan", "inf", "-inf", "1e300", "0,05"])
def test_a_link_mesh_with_a_bad_vertex_exits_2(tmp_path, bad):
    stl = ascii_box_stl()
    first = re.search(r"vertex\s+(\S+)", stl)
    stl = stl[: first.start(1)] + bad + stl[first.end(1) :]
    scene = link_mesh_arm(tmp_path, stl)
    p = esaco("plan", scene, "--json")
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert p.stdout == ""
    (line,) = one_line_errors(p, scene)
    assert "link link2: collision[0].geometry.mesh: filename" in line and "link2.stl" in line


def shipped(tmp_path: Path, name: str, old: str, new: str) -> Path:
    """A shipped scenario with one line changed, written next to a copy of its meshes."""
    text = (ROOT / "scenarios" / f"{name}.toml").read_text()
    assert text.count(old) == 1, old
    scene = tmp_path / f"{name}.toml"
    scene.write_text(text.replace(old, new))
    shutil.copytree(ROOT / "scenarios" / "meshes", tmp_path / "meshes", dirs_exist_ok=True)
    return scene


@pytest.mark.parametrize(
    "old, new",
    [
        ("finger_radius = 0.004", "finger_radius = 10"),
        ("finger_radius = 0.004", "finger_radius = 0.03"),  # above half the finger length
        ("finger_radius = 0.004", "finger_radius = 1e200"),
        ("body_size = [0.06, 0.03]", "body_size = [inf, 0.03]"),
        ("mass_kg = 0.5", "mass_kg = inf"),
        ("mass_kg = 0.5", "mass_kg = -0.5"),
    ],
)
def test_a_gripper_out_of_bounds_or_inconsistent_exits_2(tmp_path, old, new):
    scene = shipped(tmp_path, "ur5-mesh-cell", old, new)
    p = esaco("plan", scene, "--json")
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert p.stdout == ""
    lines = one_line_errors(p, scene)
    assert all("arm.gripper." in ln for ln in lines)


@pytest.mark.parametrize(
    "old, new",
    [
        ("max_tcp_speed_m_s = 1.0", "max_tcp_speed_m_s = 1e-12"),
        ("max_tcp_speed_m_s = 1.0", "max_tcp_speed_m_s = 1e-300"),
        ("max_tcp_accel_m_s2 = 5.0", "max_tcp_accel_m_s2 = 1e-9"),
        ("max_tcp_accel_m_s2 = 5.0", "speed_scale = 1e-300\nmax_tcp_accel_m_s2 = 5.0"),
        ("max_accel_deg_s2 = [300, 300, 300, 600, 600, 600]",
         "max_accel_deg_s2 = [300, 300, 300, 600, 600, 1e-9]"),
    ],
)  # fmt: skip
def test_absurd_speed_and_acceleration_limits_exit_2_before_any_work(tmp_path, old, new):
    """Bounded by the process's memory limit and a timeout, not by a wall-clock assertion: on
    main these ran out of memory (721 TiB asked) or ran for minutes."""
    scene = shipped(tmp_path, "ur5-mesh-cell", old, new)
    p = esaco("plan", scene, "--json", timeout=120)
    assert p.returncode == 2, (p.stdout, p.stderr)
    (line,) = one_line_errors(p, scene)
    assert re.search(r"arm\.(max_tcp|speed_scale|max_accel)", line)


def test_the_finger_capsule_reaches_the_tool_point(tmp_path):
    """A small box just short of the TCP along the tool axis (within half a finger radius,
    which the capsule used to stop short of) is hit by the fingers; one just past it is not."""
    spec = urdf.parse_table(
        {
            "urdf": str(PAPER_URDF), "base_link": "base_link", "tip_link": "link6",
            "gripper": {"length": 0.1, "finger_length": 0.05, "finger_radius": 0.008,
                        "body_size": [0.04, 0.02], "mass_kg": 0.2},
        },
        str(PAPER_URDF),
    )  # fmt: skip
    arm = urdf.load(spec)
    q = np.asarray(arm.home)
    T = arm.fk(q)
    z, tcp = T[:3, 2], T[:3, 3]

    def hit_at(offset: float):
        c = tcp + offset * z
        return urdf.UrdfCollision(
            arm, urdf.box_obstacles([("probe", c - 0.0005, c + 0.0005)])
        ).check(q)

    h = hit_at(-0.0015)  # 1.5 mm short of the TCP: inside r/2 = 4 mm of its end
    assert h is not None and h.body == "fingers"
    assert hit_at(+0.002) is None  # 2 mm past the TCP: beyond the fingers


def test_a_negative_distance_from_fcl_raises_distance_failure_not_a_clearance():
    """Fail closed: fcl's distance between overlapping shapes is negative; `distance()` never
    returns it as a clearance."""
    arm = urdf.load(
        urdf.parse_table(
            {"urdf": str(PAPER_URDF), "base_link": "base_link", "tip_link": "tcp"},
            str(PAPER_URDF),
        )
    )
    q = np.asarray(arm.home)
    col = urdf.UrdfCollision(arm, urdf.box_obstacles([("block", (-1, -1, -1), (1, 1, 1))]))
    col.place(q)
    with pytest.raises(urdf.DistanceFailure) as e:
        col.distance()
    assert e.value.hit.obstacle == "block" and not e.value.value >= 0


def test_a_configuration_that_is_not_finite_is_a_hit():
    arm = urdf.load(
        urdf.parse_table(
            {"urdf": str(PAPER_URDF), "base_link": "base_link", "tip_link": "tcp"},
            str(PAPER_URDF),
        )
    )
    col = urdf.UrdfCollision(arm, urdf.box_obstacles([("far", (5, 5, 5), (6, 6, 6))]))
    q = np.asarray(arm.home, dtype=float)
    assert col.check(q) is None
    q[2] = np.nan
    assert col.check(q) is not None


def test_a_mesh_vertex_that_is_not_finite_never_reaches_fcl():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, np.nan]], float)
    with pytest.raises(ValueError, match="not finite"):
        urdf.bvh(v, np.array([[0, 1, 2], [0, 1, 3]]))


# -- messages ---------------------------------------------------------------------------------


def test_a_xacro_file_is_named_as_such(tmp_path):
    text = PAPER_URDF.read_text().replace(
        '<robot name="paper-6dof">',
        '<robot name="paper-6dof" xmlns:xacro="http://www.ros.org/wiki/xacro">'
        '<xacro:property name="r" value="0.05"/>',
    )
    scene = overhead(tmp_path, text)
    p = esaco("check", scene)
    assert p.returncode == 2
    (line,) = one_line_errors(p, scene)
    assert "expand it with xacro first" in line


def test_a_package_uri_that_leaves_its_package_is_refused_as_such(tmp_path):
    scene = tmp_path / "esc.toml"
    scene.write_text(
        OVERHEAD.replace(
            'urdf = "arm.urdf"',
            'urdf = "package://example-robot-data/../../../../etc/passwd"',
        )
    )
    p = esaco("check", scene)
    assert p.returncode == 2
    (line,) = one_line_errors(p, scene)
    assert "leaves its package" in line and "root:" not in p.stderr


@pytest.mark.parametrize("kind", ["fifo", "directory", "symlink loop"])
def test_a_special_file_as_urdf_or_link_mesh_is_named_as_such(tmp_path, kind):
    scene = link_mesh_arm(tmp_path, "")
    for target in (tmp_path / "link2.stl", tmp_path / "arm.urdf"):
        keep = target.read_bytes()
        target.unlink()
        if kind == "fifo":
            os.mkfifo(target)
        elif kind == "directory":
            target.mkdir()
        else:
            os.symlink(target, target)
        p = esaco("check", scene, timeout=60)
        assert p.returncode == 2
        (line,) = one_line_errors(p, scene)
        word = {"fifo": "a FIFO", "directory": "a directory", "symlink loop": "symbolic link loop"}
        assert word[kind] in line, line
        if target.is_dir() and not target.is_symlink():
            target.rmdir()
        else:
            target.unlink()
        target.write_bytes(keep)


def test_a_mimic_joint_on_the_chain_is_refused(tmp_path):
    text = PAPER_URDF.read_text().replace(
        '<joint name="joint3" type="revolute">',
        '<joint name="joint3" type="revolute"><mimic joint="joint2" multiplier="1"/>',
    )
    scene = overhead(tmp_path, text)
    p = esaco("check", scene)
    assert p.returncode == 2
    (line,) = one_line_errors(p, scene)
    assert "joint3" in line and "mimic" in line


def test_a_four_joint_chain_is_refused_at_check(tmp_path):
    scene = overhead(tmp_path, PAPER_URDF.read_text())
    scene.write_text(OVERHEAD.replace('tip_link = "tcp"', 'tip_link = "link4"'))
    p = esaco("check", scene)
    assert p.returncode == 2
    (line,) = one_line_errors(p, scene)
    assert "4 joints; 5 to 7 are supported" in line


@pytest.mark.parametrize("kind", ["xxe", "billion laughs"])
def test_a_urdf_declaring_entities_is_refused_and_leaks_nothing(tmp_path, kind):
    if kind == "xxe":
        head = '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/passwd">]>'
        body = '<robot name="&x;">'
    else:
        lol = "".join(f'<!ENTITY l{i} "{("&l" + str(i - 1) + ";") * 10}">' for i in range(1, 10))
        head = f'<?xml version="1.0"?><!DOCTYPE r [<!ENTITY l0 "lol">{lol}]>'
        body = '<robot name="&l9;">'
    text = PAPER_URDF.read_text().replace('<?xml version="1.0"?>', head, 1)
    text = text.replace('<robot name="paper-6dof">', body, 1)
    scene = overhead(tmp_path, text)
    p = esaco("check", scene, timeout=60)
    assert p.returncode == 2
    (line,) = one_line_errors(p, scene)
    assert "declares a DTD or entities" in line and "root:" not in p.stderr + p.stdout


def test_a_link_mesh_written_again_gives_the_arm_a_new_digest(tmp_path):
    """The arm kept in memory and the cache keys made from it depend on the link meshes too."""
    from core import scenario as sc

    scene = link_mesh_arm(tmp_path, ascii_box_stl())
    first = urdf.load(sc.load(scene).arm.urdf)
    (tmp_path / "link2.stl").write_text(ascii_box_stl((0.1, 0.1, 0.3)))
    st = os.stat(tmp_path / "link2.stl")
    os.utime(tmp_path / "link2.stl", ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))
    again = urdf.load(sc.load(scene).arm.urdf)
    assert again is not first and again.cache_inputs() != first.cache_inputs()


@pytest.mark.parametrize("bad", ["nan", "inf", "1e300"])
def test_an_actuator_profile_with_a_number_that_is_not_finite_is_refused(tmp_path, bad):
    """A NaN range passed every comparison of the board's range check (NaN < x is false)."""
    from core.arm import actuators

    rows = Path(actuators.DEFAULT_PROFILE).read_text().splitlines()
    head = rows[0].split(",")
    col = head.index("min_deg")
    cells = rows[1].split(",")
    cells[col] = bad
    rows[1] = ",".join(cells)
    f = tmp_path / "servos.csv"
    f.write_text("\n".join(rows) + "\n")
    with pytest.raises(actuators.ProfileError, match="line 2: every number must be finite"):
        actuators.load_profile(f)


@pytest.mark.parametrize(
    "old, new, words",
    [
        ('<parent link="link1"/>', '<parent link="nolink"/>', "parent link [nolink]"),
        ('type="revolute"', 'type="spinning"', "no known type [spinning]"),
        ("<collision>", '<visual><geometry><cylinder radius="0,1" length="1"/></geometry>'
         "</visual><collision>", "radius [0,1] is not a valid float"),
    ],
)  # fmt: skip
def test_what_urdfdom_says_on_stderr_is_one_esaco_line(tmp_path, old, new, words):
    """urdfdom writes from C++ to fd 2, a visual element's typo included (it drops the element
    and goes on): captured, refused, and said in one line."""
    scene = overhead(tmp_path, PAPER_URDF.read_text().replace(old, new, 1))
    p = esaco("check", scene)
    assert p.returncode == 2
    (line,) = one_line_errors(p, scene)
    assert words in line and "urdfdom" in line
