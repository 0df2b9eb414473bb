"""One number corrupted anywhere in a shipped scene's arm (hypothesis, issue 33): in the URDF of
the paper arm (over the paper's three-box scene), in a UR5 link's collision mesh, or in the UR5
scene's gripper table, a number is replaced by NaN, an infinity, its negative, 1e300, 1e-300 or
a typo that does not parse. The real `esaco plan --json` runs in a process of its own under a
memory limit and a timeout.

Where the corrupted value cannot be valid there (a size, a mass, a speed limit, any NaN,
infinity, 1e300 or typo) the answer is exit 2 with one `esaco: FILE: ...` line per problem
naming the file, no run on stdout and no C++ library's output. Where it can (a negative or tiny
origin, joint limit or vertex coordinate is a different arm, not a broken one) a plan (exit 0 or
1) is allowed, and then the arm the planner builds from the file must be whole: as many
collision elements as the intact arm, and the total mass the file's own masses add up to (read
here with ElementTree): nothing was dropped or zeroed on the way to a verdict."""

from __future__ import annotations

import json
import re
import resource
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from core import scenario as sc
from core.arm import urdf
from core.arm.preset import PRESET_DIR

ROOT = Path(__file__).resolve().parents[2]
PAPER = PRESET_DIR / "paper-6dof.urdf"
UR5_SCENE = ROOT / "scenarios" / "ur5-mesh-cell.toml"
MEMORY = 3 * 1024**3
KINDS = ["nan", "inf", "-inf", "negative", "1e300", "1e-300", "typo"]
POSITIVE = {"radius", "length", "size", "value", "velocity"}  # URDF attributes that must be > 0
SKIP = {"name", "link", "type", "filename", "joint", "version", "encoding"}  # not URDF data

_ATTR = re.compile(r'(\w+)="([^"]*)"')
_NUM = re.compile(r"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")


def _limited() -> None:
    resource.setrlimit(resource.RLIMIT_DATA, (MEMORY, MEMORY))


def corrupt(number: str, kind: str) -> str:
    if kind == "negative":
        return number[1:] if number.startswith("-") else "-" + number
    if kind == "typo":
        return number.replace(".", ",") if "." in number else number + "x"
    return kind


def numbers(text: str, attr_filter) -> list[tuple[int, int, str]]:
    """(start, end, attribute) of every number inside the numeric attributes of `text`."""
    out = []
    for m in _ATTR.finditer(text):
        if m.group(1) in SKIP or not attr_filter(m.group(1)):
            continue
        for n in _NUM.finditer(m.group(2)):
            out.append((m.start(2) + n.start(), m.start(2) + n.end(), m.group(1)))
    return out


PAPER_TEXT = PAPER.read_text()
# The paper's three-box scene with the paper arm from its URDF (the intact arm plans it).
PAPER_SCENE = (
    re.sub(
        r"(?ms)^\[arm\].*?(?=^\[|\Z)",
        "",
        (ROOT / "scenarios" / "paper-3-obstacles.toml").read_text(),
    )
    + '\n[arm]\nurdf = "arm.urdf"\nbase_link = "base_link"\ntip_link = "tcp"\n'
)

PAPER_NUMBERS = numbers(PAPER_TEXT, lambda a: True)
GRIPPER_KEYS = ["length", "finger_length", "finger_radius", "body_size", "mass_kg"]


def ur5_urdf_path() -> Path:
    return sc.load(UR5_SCENE).arm.urdf.urdf


def write_ur5(tmp: Path, urdf_text: str, scene_text: str | None = None) -> Path:
    (tmp / "ur5.urdf").write_text(urdf_text)
    text = scene_text if scene_text is not None else UR5_SCENE.read_text()
    text = re.sub(r'(?m)^urdf = ".*"$', 'urdf = "ur5.urdf"', text)
    shutil.copytree(ROOT / "scenarios" / "meshes", tmp / "meshes", dirs_exist_ok=True)
    scene = tmp / "scene.toml"
    scene.write_text(text)
    return scene


@st.composite
def corrupted_scenes(draw):
    """(where, kind, may be valid, writer(tmp) -> scene path)."""
    kind = draw(st.sampled_from(KINDS))
    where = draw(st.sampled_from(["urdf", "link mesh", "gripper"]))
    valid_kind = kind in ("negative", "1e-300")
    if where == "urdf":
        start, end, attr = draw(st.sampled_from(PAPER_NUMBERS))
        text = PAPER_TEXT[:start] + corrupt(PAPER_TEXT[start:end], kind) + PAPER_TEXT[end:]

        def write(tmp: Path) -> Path:
            (tmp / "arm.urdf").write_text(text)
            (tmp / "scene.toml").write_text(PAPER_SCENE)
            return tmp / "scene.toml"

        return f"urdf {attr}", kind, valid_kind and attr not in POSITIVE, write
    if where == "link mesh":
        link = draw(st.sampled_from(["shoulder", "upperarm", "forearm", "wrist1", "wrist3"]))
        index = draw(st.integers(0, 10_000))

        def write(tmp: Path) -> Path:
            import trimesh

            u = ur5_urdf_path()
            src = u.parents[1] / "meshes" / "ur5" / "collision" / f"{link}.stl"
            stl = trimesh.load(src, force="mesh", process=False).export(file_type="stl_ascii")
            spots = [m.span(1) for m in re.finditer(r"vertex\s+(\S+)", stl)]
            a, b = spots[index % len(spots)]
            (tmp / f"{link}.stl").write_text(stl[:a] + corrupt(stl[a:b], kind) + stl[b:])
            text = re.sub(rf'package://[^"]*/collision/{link}\.stl', f"{link}.stl", u.read_text())
            return write_ur5(tmp, text)

        return f"mesh {link}", kind, valid_kind, write
    key = draw(st.sampled_from(GRIPPER_KEYS))

    def write(tmp: Path) -> Path:
        text = UR5_SCENE.read_text()
        m = re.search(rf"(?m)^{key} = (.*?)\s*(#.*)?$", text)
        value = m.group(1)
        n = _NUM.search(value)
        bad = value[: n.start()] + corrupt(n.group(0), kind) + value[n.end() :]
        text = text[: m.start(1)] + bad + text[m.end(1) :]
        return write_ur5(tmp, ur5_urdf_path().read_text(), text)

    return f"gripper {key}", kind, False, write


def whole(scene: Path, intact: urdf.UrdfArm) -> None:
    """The arm built from a file `check` accepted has every collision element and every mass
    the file writes (ElementTree's reading, not pinocchio's)."""
    s = sc.load(scene)
    arm = urdf.load(s.arm.urdf)
    assert len(arm.geom.geometryObjects) == len(intact.geom.geometryObjects)
    root = ET.parse(s.arm.urdf.urdf).getroot()
    masses = sum(float(m.get("value")) for m in root.iter("mass"))
    grip = arm.gripper.mass if arm.gripper else 0.0
    assert abs(arm.total_mass - grip - masses) <= 1e-9 * max(1.0, masses)


@pytest.fixture(scope="module")
def intact_arms(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("intact")
    (tmp / "arm.urdf").write_text(PAPER_TEXT)
    return {
        "paper": urdf.load(
            urdf.parse_table(
                {"urdf": "arm.urdf", "base_link": "base_link", "tip_link": "tcp"},
                str(tmp / "x.toml"),
            )
        ),
        "ur5": urdf.load(sc.load(UR5_SCENE).arm.urdf),
    }


@pytest.mark.timeout(600)
@settings(
    max_examples=14,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(case=corrupted_scenes())
def test_one_corrupted_number_in_an_arm_is_exit_2_or_a_whole_arm(
    tmp_path_factory, intact_arms, case
):
    where, kind, may_be_valid, write = case
    tmp = tmp_path_factory.mktemp("case")
    scene = write(tmp)
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "esaco_tui.cli",
            "plan",
            str(scene),
            "--json",
            "--ants",
            "5",
            "--iterations",
            "5",
        ],  # fmt: skip
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
        preexec_fn=_limited,
    )
    assert p.returncode in (0, 1, 2), (where, kind, p.returncode, p.stderr[-2000:])
    if p.returncode in (0, 1):  # a plan was made: from an arm whose file holds a valid value
        assert may_be_valid, (where, kind, "a corrupted value was planned with", p.stdout[:300])
        run = json.loads(p.stdout.splitlines()[0])
        assert "arm_collision_free" in run
        whole(scene, intact_arms["ur5" if where.startswith("mesh") else "paper"])
        return
    assert p.stdout == ""  # exit 2: no run, so no verdict
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert lines and all(ln.startswith(f"esaco: {scene}: ") for ln in lines), p.stderr
    assert "Traceback" not in p.stderr
