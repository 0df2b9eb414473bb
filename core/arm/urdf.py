"""Arms from URDF: kinematics, dynamics and inverse kinematics with pinocchio, whole-arm
collision geometry from the URDF's collision elements in python-fcl.

An arm is the chain from `base_link` to `tip_link` of a URDF (joints off that chain, such as a
hand's fingers, are locked at their neutral value); its tool point (TCP) is `tip_link` moved by
`tcp_xyz`/`tcp_rpy_deg` and, when the arm carries the project's own gripper (`[gripper]`), by the
gripper's length along the TCP frame's z. Everything is in the base link's frame, metres and
radians.

- FK and the frame Jacobian: pinocchio (`framesForwardKinematics`, `computeFrameJacobian`).
- IK: damped least squares (Levenberg-Marquardt) on the pose error, projected into the joint
  limits at every step, seeded from the previous configuration so that along a path the branch
  stays continuous; arms with fewer than six joints solve for the position and the tool axis
  only (the turn about the tool axis is free). Written here (pinocchio gives the Jacobians; a
  dozen lines of Gauss-Newton on top, as in pinocchio's own IK example) because pinocchio ships
  no IK solver.
- Dynamics: pinocchio's RNEA on the URDF's own inertias (the payload a point mass at the TCP).
- Collision: every collision element of the chain's links (meshes through trimesh into
  `fcl.BVHModel`, boxes, cylinders, spheres as fcl primitives), plus the project gripper's body
  and finger rod when there is one, against the scene's obstacles, in fcl managers.

Arm files (`format = "esaco-urdf-arm/1"`, in `core/arms/` or anywhere) and a scenario's
`[arm] urdf = ...` table take the same keys (`parse_table`). `package://NAME/...` URIs resolve
through `package_dirs` and the share folder of the `example-robot-data` wheel, so the shipped
arms need nothing downloaded at run time.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import sys
import tomllib
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from pathlib import Path

import numpy as np

FORMAT = "esaco-urdf-arm/1"
ERD = "example-robot-data"
IK_TOL = 1e-9  # m: a solution's position error (the tests ask 1e-6 m along a path)
# rad: a solution's orientation error. Not zero: URDFs often write their angles rounded
# (1.57079 for pi/2), and then an arm with five joints cannot point its tool exactly down.
IK_ROT_TOL = 1e-4
_POS_WEIGHT = 10.0  # position rows weigh this much more than orientation rows (m against rad)
IK_ITERATIONS = 100
IK_RESTARTS = 24  # seeds tried for a first pose that the given seed does not reach
MASK_IK_ITERATIONS = 30  # per seed in `ik_batch` (the mask): a lattice neighbour's seed is near
_LIMIT_TOL = 1e-9
MIN_JOINT_SPEED = 1e-3  # rad/s (m/s): a chain joint's velocity limit times speed_scale, least
MIN_JOINTS, MAX_JOINTS = 5, 7  # a chain's joints: the IK needs 5 for position and tool axis


class UrdfArmError(ValueError):
    """A problem with a URDF arm: `FILE: KEY: MESSAGE` lines, like the preset loader's."""

    def __init__(self, source: str, problems: list[tuple[str, str]]):
        self.source = source
        self.problems = problems
        super().__init__("\n".join(f"{source}: {k}: {m}" for k, m in problems))


@lru_cache(maxsize=1)
def erd_share() -> Path | None:
    """The folder that holds `example-robot-data/robots` (from the installed wheel), or None."""
    from importlib import metadata

    try:
        d = metadata.distribution(ERD)
    except metadata.PackageNotFoundError:
        return None
    p = Path(str(d.locate_file("cmeel.prefix/share")))
    return p if (p / ERD / "robots").is_dir() else None


def resolve(uri: str, relative_to: str | os.PathLike | None, package_dirs=()) -> Path:
    """A URDF (or mesh) location as a file: `package://PKG/rest` through the package folders
    (each holding PKG/), else a path relative to the file that names it. ValueError for a
    package URI whose path leaves its package (`package://PKG/../../etc/passwd`)."""
    if uri.startswith("package://"):
        rest = uri[len("package://") :]
        pkg = rest.split("/", 1)[0]
        norm = os.path.normpath(rest)
        if (
            not pkg
            or os.path.isabs(rest)
            or norm.split(os.sep, 1)[0] != pkg
            or ".." in norm.split(os.sep)
        ):
            raise ValueError(f"{uri}: the path leaves its package {pkg!r}: refused")
        for d in [*package_dirs, erd_share()]:
            if d is not None and os.path.lexists(Path(d) / rest):
                return Path(d) / rest
        hint = " (pip install example-robot-data)" if pkg == ERD else ""
        raise FileNotFoundError(f"{uri}: package {pkg!r} not found{hint}")
    p = Path(uri)
    if not p.is_absolute() and relative_to is not None:
        p = Path(relative_to).parent / p
    return p


@dataclass(frozen=True)
class GripperGeometry:
    """The project's gripper on a bare flange: a box body then a finger rod along the TCP z."""

    length: float  # flange -> TCP
    finger_length: float
    finger_radius: float
    body_size: tuple[float, float]
    mass: float


@dataclass(frozen=True)
class UrdfSpec:
    """What an arm file or a scenario's [arm] table says (SI units)."""

    name: str
    urdf: Path
    base_link: str
    tip_link: str
    tcp_xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    tcp_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    home: tuple[float, ...] | None = None  # rad; default: the middle of each joint's range
    max_accel: tuple[float, ...] | None = None  # rad/s^2; default: 4 x the URDF's speed limit
    speed_scale: float = 1.0  # the URDF's velocity limits times this
    max_tcp_speed: float = 1.0  # m/s
    max_tcp_accel: float = 5.0  # m/s^2
    max_energy: float = 1000.0  # J
    max_load: float = 3.0  # kg
    gripper: GripperGeometry | None = None
    package_dirs: tuple[Path, ...] = ()
    source: str = field(default="", compare=False)
    table: str = ""  # the table as written (JSON), so that saving a scenario gives it back


KEYS = {
    "urdf", "base_link", "tip_link", "tcp_xyz", "tcp_rpy_deg", "home_deg", "max_accel_deg_s2",
    "speed_scale", "max_tcp_speed_m_s", "max_tcp_accel_m_s2", "max_energy_j", "max_load_kg",
    "gripper", "package_dirs",
}  # fmt: skip
GRIPPER_KEYS = {"length", "finger_length", "finger_radius", "body_size", "mass_kg"}
# (least, most) of each gripper number (m, kg; body_size's two take length's): finite, and
# sized like a gripper, so that no capsule or box of fcl's is degenerate or astronomic.
GRIPPER_BOUNDS = {
    "length": (1e-4, 2.0),
    "finger_length": (1e-4, 2.0),
    "finger_radius": (1e-5, 0.5),
    "mass_kg": (1e-3, 100.0),
}
# (least, most) of the [arm] limits that size the timing's work: a trajectory is sampled every
# core.arm.timing.DT, so its samples grow as 1/speed and 1/sqrt(acceleration) (docs/limits.md).
LIMIT_BOUNDS = {
    "speed_scale": (1e-2, 10.0),
    "max_tcp_speed_m_s": (1e-3, 10.0),
    "max_tcp_accel_m_s2": (1e-2, 1000.0),
    "max_energy_j": (1e-3, 1e9),
    "max_load_kg": (1e-3, 1e4),
}
ACCEL_BOUNDS_DEG_S2 = (1.0, 1e6)  # each of max_accel_deg_s2


def parse_table(t: dict, source: str, prefix: str = "", name: str | None = None) -> UrdfSpec:
    """Validate the keys of a URDF arm (an arm file's top level, or a scenario's [arm]
    table with `prefix="arm"`); lengths in metres, angles in degrees."""
    problems: list[tuple[str, str]] = []

    def key(k: str) -> str:
        return f"{prefix}.{k}" if prefix else k

    def text(k: str, required: bool = True) -> str | None:
        v = t.get(k)
        if v is None:
            if required:
                problems.append((key(k), "missing"))
            return None
        if not isinstance(v, str) or not v.strip():
            problems.append((key(k), f"must be a non-empty string, got {v!r}"))
            return None
        return v

    def nums(k: str, n: int | None, bound: float) -> list[float] | None:
        v = t.get(k)
        if v is None:
            return None
        if (
            not isinstance(v, list)
            or (n is not None and len(v) != n)
            or (n is None and not 1 <= len(v) <= MAX_JOINTS)
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)
            or not all(math.isfinite(x) and abs(x) <= bound for x in v)
        ):
            what = f"{n} numbers" if n else f"1 to {MAX_JOINTS} numbers"
            problems.append((key(k), f"must be {what} within ±{bound:g}, got {_short(v)}"))
            return None
        return [float(x) for x in v]

    def pos(k: str, default: float) -> float:
        v = t.get(k, default)
        lo, hi = LIMIT_BOUNDS[k]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not lo <= v <= hi:
            problems.append((key(k), f"must be a number from {lo:g} to {hi:g}, got {v!r}"))
            return default
        return float(v)

    for k in t:
        if k not in KEYS and k not in ("format", "name", "preset"):
            problems.append((key(k), f"unknown key; known: {', '.join(sorted(KEYS))}"))
    uri = text("urdf")
    base = text("base_link")
    tip = text("tip_link")
    dirs = t.get("package_dirs", [])
    if not isinstance(dirs, list) or not all(isinstance(d, str) for d in dirs):
        problems.append((key("package_dirs"), "must be a list of folder paths"))
        dirs = []
    pdirs = tuple(Path(d) if Path(d).is_absolute() else Path(source).parent / d for d in dirs)
    urdf = None
    if uri is not None:
        try:
            urdf = resolve(uri, source, pdirs)
        except (FileNotFoundError, ValueError) as e:
            problems.append((key("urdf"), str(e)))
        else:
            from core.arm.urdf_xml import MAX_URDF_BYTES
            from core.mesh import file_problem

            why = file_problem(urdf, "a URDF file", MAX_URDF_BYTES)
            if why is not None:
                problems.append((key("urdf"), f"{urdf}: {why}"))
    xyz = nums("tcp_xyz", 3, 10.0) or [0.0, 0.0, 0.0]
    rpy = nums("tcp_rpy_deg", 3, 3600.0) or [0.0, 0.0, 0.0]
    home = nums("home_deg", None, 3600.0)
    acc = nums("max_accel_deg_s2", None, math.inf)
    a_lo, a_hi = ACCEL_BOUNDS_DEG_S2
    if acc is not None and not all(a_lo <= a <= a_hi for a in acc):
        problems.append((key("max_accel_deg_s2"), f"must all be from {a_lo:g} to {a_hi:g}"))
    gripper = None
    g = t.get("gripper")
    if g is not None:
        if not isinstance(g, dict):
            problems.append((key("gripper"), "must be a table"))
        else:
            for k in g:
                if k not in GRIPPER_KEYS:
                    problems.append(
                        (
                            key(f"gripper.{k}"),
                            f"unknown key; known: {', '.join(sorted(GRIPPER_KEYS))}",
                        )
                    )
            vals = {}
            n_good = len(problems)
            for k, (lo, hi) in GRIPPER_BOUNDS.items():
                v = g.get(k)
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not lo <= v <= hi:
                    unit = "kg" if k == "mass_kg" else "m"
                    problems.append(
                        (
                            key(f"gripper.{k}"),
                            f"must be a number from {lo:g} to {hi:g} {unit}, got {v!r}",
                        )
                    )
                    v = 1.0
                vals[k] = float(v)
            bs = g.get("body_size")
            lo, hi = GRIPPER_BOUNDS["length"]
            if (
                not isinstance(bs, list)
                or len(bs) != 2
                or not all(
                    isinstance(x, (int, float)) and not isinstance(x, bool) and lo <= x <= hi
                    for x in bs
                )
            ):
                problems.append(
                    (
                        key("gripper.body_size"),
                        f"must be two numbers from {lo:g} to {hi:g} m, got {bs!r}",
                    )
                )
                bs = [0.01, 0.01]
            if len(problems) > n_good:
                pass  # a number out of its bounds: the relations between them are not asked
            elif vals["finger_length"] >= vals["length"]:
                problems.append(
                    (key("gripper.finger_length"), "must be shorter than gripper.length")
                )
            elif not vals["finger_radius"] < vals["finger_length"] / 2:
                problems.append(
                    (
                        key("gripper.finger_radius"),
                        f"{vals['finger_radius']:g} must be below half of gripper.finger_length "
                        f"({vals['finger_length'] / 2:g}): the finger rod is a capsule of that length",
                    )
                )
            gripper = GripperGeometry(
                vals["length"], vals["finger_length"], vals["finger_radius"],
                (float(bs[0]), float(bs[1])), vals["mass_kg"],
            )  # fmt: skip
    spec_kwargs = dict(
        speed_scale=pos("speed_scale", 1.0),
        max_tcp_speed=pos("max_tcp_speed_m_s", 1.0),
        max_tcp_accel=pos("max_tcp_accel_m_s2", 5.0),
        max_energy=pos("max_energy_j", 1000.0),
        max_load=pos("max_load_kg", 3.0),
    )
    if problems:
        raise UrdfArmError(source, problems)
    return UrdfSpec(
        name=name or (urdf.stem if urdf else "urdf-arm"),
        urdf=urdf,  # type: ignore[arg-type]
        base_link=base,  # type: ignore[arg-type]
        tip_link=tip,  # type: ignore[arg-type]
        tcp_xyz=tuple(xyz),  # type: ignore[arg-type]
        tcp_rpy=tuple(math.radians(a) for a in rpy),  # type: ignore[arg-type]
        home=None if home is None else tuple(math.radians(a) for a in home),
        max_accel=None if acc is None else tuple(math.radians(a) for a in acc),
        gripper=gripper,
        package_dirs=pdirs,
        source=source,
        table=json.dumps({k: v for k, v in t.items() if k in KEYS}, sort_keys=True),
        **spec_kwargs,
    )


def _short(v) -> str:
    r = repr(v)
    return r if len(r) <= 80 else r[:77] + "..."


def spec_to_table(spec: UrdfSpec) -> dict:
    """The [arm] table a spec was read from (for saving a scenario)."""
    return json.loads(spec.table)


def load_file(path: str | os.PathLike) -> UrdfArm:
    """An arm file (`format = "esaco-urdf-arm/1"`)."""
    from core.mesh import file_problem

    p = Path(path)
    why = file_problem(p, "an arm file", 1 << 20)  # a FIFO would block, /dev/zero not end
    if why is not None:
        raise UrdfArmError(str(p), [("(file)", why)])
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as e:
        raise UrdfArmError(str(p), [("(file)", f"cannot be read: {e}")]) from None
    except tomllib.TOMLDecodeError as e:
        raise UrdfArmError(str(p), [("(syntax)", f"not valid TOML: {e}")]) from None
    if data.get("format") != FORMAT:
        raise UrdfArmError(str(p), [("format", f'must be "{FORMAT}", got {data.get("format")!r}')])
    # What only an arm file says (a scenario's [arm] table takes the URDF keys alone): the board
    # that drives the arm and the jaws the grasp check needs.
    actuators, jaws = _board_keys(data, str(p))
    spec = parse_table(data, str(p), name=str(data.get("name", p.stem)))
    arm = load(spec)
    return arm.with_board(actuators, jaws) if (actuators or jaws) else arm


GRASP_KEYS = {"jaw_min", "jaw_max", "grip_force_n", "friction"}
GRASP_BOUNDS = {  # metres, newtons, a friction coefficient
    "jaw_min": (0.0, 1.0),
    "jaw_max": (1e-4, 1.0),
    "grip_force_n": (1e-3, 1e4),
    "friction": (1e-3, 10.0),
}


def _board_keys(data: dict, source: str):
    """(actuators path or "", core.arm.grasp.Jaws or None) from an arm file's `actuators` and
    [grasp] keys, taken out of `data`; UrdfArmError names what is wrong."""
    problems: list[tuple[str, str]] = []
    actuators = data.pop("actuators", "")
    if not isinstance(actuators, str):
        problems.append(
            ("actuators", f"must be the path of an actuator profile, got {actuators!r}")
        )
        actuators = ""
    elif actuators:
        a = Path(actuators)
        actuators = str(a if a.is_absolute() else (Path(source).parent / a).resolve())
    jaws = None
    g = data.pop("grasp", None)
    if g is not None:
        if not isinstance(g, dict):
            problems.append(("grasp", "must be a table"))
        else:
            vals = {}
            for k in g:
                if k not in GRASP_KEYS:
                    problems.append(
                        (f"grasp.{k}", f"unknown key; known: {', '.join(sorted(GRASP_KEYS))}")
                    )
            for k, (lo, hi) in GRASP_BOUNDS.items():
                v = g.get(k)
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not lo <= v <= hi:
                    problems.append(
                        (f"grasp.{k}", f"must be a number from {lo:g} to {hi:g}, got {v!r}")
                    )
                    v = 1.0
                vals[k] = float(v)
            if not problems and not vals["jaw_min"] < vals["jaw_max"]:
                problems.append(("grasp.jaw_min", "must be below grasp.jaw_max"))
            if not problems:
                from core.arm.grasp import Jaws

                jaws = Jaws(
                    vals["jaw_min"], vals["jaw_max"], vals["grip_force_n"], vals["friction"]
                )
    if problems:
        raise UrdfArmError(source, problems)
    return actuators, jaws


def load(spec: UrdfSpec) -> UrdfArm:
    return _load(spec, _digest(spec))


def _digest(spec: UrdfSpec) -> str:
    """A digest of the URDF's bytes and of the size and modification time of every file it
    names (its meshes): the arm kept in memory, and the cache keys made from it, change when
    a link's mesh is written again. A URDF too large or unreadable is digested by its stat
    alone (UrdfArm's checks then say what is wrong)."""
    import re

    from core.arm.urdf_xml import MAX_URDF_BYTES
    from core.mesh import file_problem

    p = Path(spec.urdf)
    h = hashlib.sha256()
    if file_problem(p, "a URDF file", MAX_URDF_BYTES) is not None:
        h.update(repr(_stat(p)).encode())
        return h.hexdigest()[:16]
    raw = p.read_bytes()
    h.update(raw)
    for uri in sorted(set(re.findall(rb'filename\s*=\s*"([^"]{1,4096})"', raw))):
        try:
            f = resolve(
                uri.decode("utf-8", "replace").removeprefix("file://"), p, spec.package_dirs
            )
        except (FileNotFoundError, ValueError):
            f = None
        h.update(uri + repr(_stat(f)).encode())
    return h.hexdigest()[:16]


def _stat(p: Path | None) -> tuple | None:
    try:
        st = os.stat(p) if p is not None else None
    except OSError:
        return None
    return None if st is None else (st.st_mtime_ns, st.st_size, st.st_ino)


@lru_cache(maxsize=8)
def _load(spec: UrdfSpec, digest: str) -> UrdfArm:
    return UrdfArm(spec, digest)


def is_urdf_file(path: Path) -> bool:
    """Whether an arm .toml file is a URDF arm (`esaco-urdf-arm/1`) rather than a D-H preset."""
    from core.mesh import file_problem

    if file_problem(Path(path), "an arm file", 1 << 20) is not None:
        return False
    try:
        return tomllib.loads(Path(path).read_text(encoding="utf-8")).get("format") == FORMAT
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return False


def _unique_names(xml: str) -> str | None:
    """The URDF text with each joint that shares its name with a link renamed `NAME_joint`
    (pinocchio's model reduction cannot tell such a joint's frame from the link's), or None
    when the names are already unique."""
    import xml.etree.ElementTree as ET

    root = ET.fromstring(xml)
    links = {e.get("name") for e in root.iter("link")}
    clash = {e.get("name") for e in root.iter("joint")} & links
    if not clash:
        return None
    for e in root.iter():
        if e.tag in ("joint", "mimic") and e.get("name" if e.tag == "joint" else "joint") in clash:
            key = "name" if e.tag == "joint" else "joint"
            e.set(key, e.get(key) + "_joint")
    return ET.tostring(root, encoding="unicode")


class _Captured:
    text = ""


@contextlib.contextmanager
def _captured_stderr():
    """The process's file descriptor 2 redirected to a temporary file while the block runs
    (urdfdom, through console_bridge, and coal write their warnings and errors there from C++,
    past Python's sys.stderr); the text is in the yielded object's `text` afterwards. Only fd 2:
    console_bridge writes to stdout only below its default level, and the terminal app draws on
    fd 1 from another thread."""
    import tempfile

    out = _Captured()
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield out
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            out.text = tmp.read(65536).decode("utf-8", "replace")


def _one_line(msg: str) -> str:
    """A C++ library's message on one line, without its source location."""
    import re

    msg = " ".join(msg.split())
    msg = re.sub(r"\s*at line \d+ in \S+", "", msg)
    if len(msg) > 160 and ". " in msg[:160]:  # its first sentence (urdfdom's run on)
        msg = msg[: msg.rindex(". ", 0, 160) + 1]
    return msg[:300]


def _se3(xyz, rpy):
    import pinocchio as pin

    return pin.SE3(pin.rpy.rpyToMatrix(*rpy), np.asarray(xyz, dtype=np.float64))


class UrdfArm:
    """A URDF arm's chain with pinocchio's model, its limits and its collision geometry."""

    def __init__(self, spec: UrdfSpec, digest: str = ""):
        import pinocchio as pin

        self.spec = spec
        self.name = spec.name
        self.source = spec.source
        self.digest = digest
        src = str(spec.urdf)
        from core.arm import urdf_xml

        checked, bad = urdf_xml.read(Path(src), spec.package_dirs, resolve)
        if checked is None:
            raise UrdfArmError(src, bad)
        dirs = [str(d) for d in spec.package_dirs] + [str(erd_share() or ""), str(Path(src).parent)]
        xml = _unique_names(checked.xml) or checked.xml
        err = _Captured()
        try:
            with _captured_stderr() as err:
                full = pin.buildModelFromXML(xml)
                geom = pin.buildGeomFromUrdfString(full, xml, pin.COLLISION, package_dirs=dirs)
        except Exception as e:  # pinocchio raises plain RuntimeError/ValueError with a message
            said = [ln for ln in err.text.splitlines() if "error" in ln.lower()]
            why = f"urdfdom: {said[0]}" if said else str(e)  # urdfdom's says what, pinocchio's not
            raise UrdfArmError(src, [("(urdf)", f"cannot be loaded: {_one_line(why)}")]) from None
        said = [ln for ln in err.text.splitlines() if "error" in ln.lower()]
        if said:  # urdfdom reports an element it dropped on stderr only: fail closed
            raise UrdfArmError(src, [("(urdf)", f"urdfdom: {_one_line(said[0])}")])
        problems = []
        for what, link in (("base_link", spec.base_link), ("tip_link", spec.tip_link)):
            if not full.existFrame(link, pin.BODY):
                links = sorted(f.name for f in full.frames if f.type == pin.BODY)
                problems.append((what, f"no link {link!r} in the URDF; links: {', '.join(links)}"))
        if problems:
            raise UrdfArmError(spec.source or src, problems)
        tip_f = full.getFrameId(spec.tip_link, pin.BODY)
        base_f = full.getFrameId(spec.base_link, pin.BODY)
        chain = []
        j = full.frames[tip_f].parentJoint
        while j != 0:
            chain.append(j)
            j = full.parents[j]
        chain = chain[::-1]
        base_joint = full.frames[base_f].parentJoint
        if base_joint in chain:
            chain = chain[chain.index(base_joint) + 1 :]
        elif base_joint != 0:
            raise UrdfArmError(
                spec.source or src,
                [("base_link", f"{spec.base_link!r} moves with joints that are not on the chain")],
            )
        if not chain:
            raise UrdfArmError(spec.source or src, [("tip_link", "no joint between base and tip")])
        names = {full.names[jid] for jid in chain}
        for jname, leader in checked.mimic.items():
            if jname in names or f"{jname}_joint" in names:
                raise UrdfArmError(
                    src,
                    [(jname, f"mimics joint {leader!r}: a mimic joint on the chain is not "
                      "supported (the arm's joints must move independently)")],
                )  # fmt: skip
        if not MIN_JOINTS <= len(chain) <= MAX_JOINTS:
            raise UrdfArmError(
                spec.source or src,
                [("tip_link", f"the chain {spec.base_link} -> {spec.tip_link} has {len(chain)} "
                  f"joints; {MIN_JOINTS} to {MAX_JOINTS} are supported (position and tool axis "
                  "need 5)")],
            )  # fmt: skip
        for jid in chain:
            if full.joints[jid].nq != 1 or full.joints[jid].nv != 1:
                raise UrdfArmError(
                    spec.source or src,
                    [(full.names[jid], "only revolute and prismatic joints are supported")],
                )
        lock = [jid for jid in range(1, full.njoints) if jid not in chain]
        qref = pin.neutral(full)
        qref = np.clip(qref, full.lowerPositionLimit, full.upperPositionLimit)
        self.model, self.geom = pin.buildReducedModel(full, geom, lock, qref)
        self.data = self.model.createData()
        self.gdata = pin.GeometryData(self.geom)
        self.tip_frame = self.model.getFrameId(spec.tip_link, pin.BODY)
        self.base_frame = self.model.getFrameId(spec.base_link, pin.BODY)
        self.n = self.model.nq
        self.joint_names = tuple(self.model.names[1:])
        pin.framesForwardKinematics(self.model, self.data, pin.neutral(self.model))
        self._base_inv = self.data.oMf[self.base_frame].inverse()
        tcp = _se3(spec.tcp_xyz, spec.tcp_rpy)
        self.flange = tcp  # tip -> the frame the gripper is mounted in
        if spec.gripper is not None:
            tcp = tcp * _se3((0.0, 0.0, spec.gripper.length), (0.0, 0.0, 0.0))
        self.tcp_in_tip = tcp
        self.lower = np.array(self.model.lowerPositionLimit, dtype=np.float64)
        self.upper = np.array(self.model.upperPositionLimit, dtype=np.float64)
        vel = np.array(self.model.velocityLimit, dtype=np.float64) * spec.speed_scale
        if not (np.all(np.isfinite(self.lower)) and np.all(self.upper > self.lower)):
            raise UrdfArmError(spec.source or src, [("(urdf)", "every joint needs limits")])
        slow = [self.joint_names[i] for i in np.nonzero(~(vel >= MIN_JOINT_SPEED))[0]]
        if slow:
            raise UrdfArmError(
                src,
                [("(urdf)", f"joint {slow[0]}: its velocity limit (times speed_scale) is below "
                  f"{MIN_JOINT_SPEED:g} rad/s; every joint needs one")],
            )  # fmt: skip
        self.max_speed = vel
        if spec.max_accel is not None:
            if len(spec.max_accel) != self.n:
                raise UrdfArmError(
                    spec.source or src,
                    [("max_accel_deg_s2", f"needs {self.n} values, one per joint")],
                )
            self.max_accel = np.asarray(spec.max_accel)
        else:
            self.max_accel = 4.0 * vel
        if spec.home is not None:
            if len(spec.home) != self.n:
                raise UrdfArmError(
                    spec.source or src, [("home_deg", f"needs {self.n} angles, one per joint")]
                )
            if not self.within_limits(np.asarray(spec.home)):
                raise UrdfArmError(
                    spec.source or src, [("home_deg", "is outside the joint limits")]
                )
            self.home = tuple(spec.home)
        else:
            self.home = tuple(0.5 * (self.lower + self.upper))
        self.max_tcp_speed = spec.max_tcp_speed
        self.max_tcp_accel = spec.max_tcp_accel
        self.max_energy = spec.max_energy
        self.max_load = spec.max_load
        self.gripper = spec.gripper
        self.orientation = "full" if self.n >= 6 else "axis"
        self.actuators = ""  # the board's actuator profile: an arm file's `actuators` (load_file)
        self._jaws = None  # an arm file's [grasp] table (load_file): the grasp check's jaws

    # -- kinematics --------------------------------------------------------------------------

    def fingerprint(self) -> str:
        return repr(self.cache_inputs())

    def cache_inputs(self) -> tuple:
        """What the arm is made from, for core.cache keys: its spec, the URDF's digest, the
        limits it plans with (the board's, when tighter), its actuator profile and jaws."""
        return (
            self.spec, self.digest, self.lower, self.upper, self.max_speed, self.actuators,
            self._jaws,
        )  # fmt: skip

    # -- the Arm interface (core.interfaces.Arm) ---------------------------------------------

    @property
    def dof(self) -> int:
        return self.n

    @property
    def jaws(self):
        """The gripper's jaws for the grasp check (an arm file's [grasp] table), or None."""
        return self._jaws

    def with_limits(self, lower, upper, max_speed) -> UrdfArm:
        """A copy planning with these joint ranges and speed limits (the model is shared)."""
        import copy

        out = copy.copy(self)
        out.lower = np.array(lower, dtype=np.float64)
        out.upper = np.array(upper, dtype=np.float64)
        out.max_speed = np.array(max_speed, dtype=np.float64)
        return out

    def with_board(self, actuators: str, jaws) -> UrdfArm:
        """A copy that names its actuator profile and jaws (an arm file's)."""
        import copy

        out = copy.copy(self)
        out.actuators, out._jaws = actuators, jaws
        return out

    def collision(self, scene, margin: float = 0.0) -> UrdfCollision:
        """The URDF's collision elements (and the project gripper) against the scene's exact
        obstacles (meshes as BVHs)."""
        return UrdfCollision(self, scene.fcl_obstacles, margin=margin)

    def ik_batch(self, R, p, ref) -> tuple[np.ndarray, np.ndarray]:
        """`ik` for K poses, each from the last pose solved (neighbouring cells of a lattice
        have neighbouring solutions) and, where that fails, from `ref`, each try at most
        MASK_IK_ITERATIONS steps: (q (K, n), ok (K,)). Conservative for the allowed-cell mask:
        a pose the solver does not reach so counts as unreachable."""
        R = np.asarray(R, dtype=np.float64).reshape(-1, 3, 3)
        p = np.asarray(p, dtype=np.float64).reshape(-1, 3)
        ref = np.broadcast_to(np.asarray(ref, dtype=np.float64), (len(p), self.n))
        q = np.clip(ref, self.lower, self.upper).copy()
        ok = np.zeros(len(p), dtype=bool)
        last = None
        T = np.eye(4)
        for k in range(len(p)):
            T[:3, :3], T[:3, 3] = R[k], p[k]
            qk = None
            if last is not None:
                qk = self.ik(T, last, iterations=MASK_IK_ITERATIONS, stall=True)
            if qk is None:
                qk = self.ik(T, ref[k], iterations=MASK_IK_ITERATIONS, stall=True)
            if qk is not None:
                q[k], ok[k], last = qk, True, qk
        return q, ok

    def tool_bodies(self) -> dict[str, np.ndarray]:
        """Corners (8, 3), in the TCP frame, of the collision elements on the last joint (they
        turn with the tool) and of the project gripper's body."""
        out = {}
        home = np.asarray(self.home, dtype=np.float64)
        inv = np.linalg.inv(self.fk(home))
        poses = self.geometry_poses(home)
        for g, T in zip(self.geom.geometryObjects, poses):
            if g.parentJoint != self.n:
                continue
            lo, hi = _local_bounds(g)
            c = np.array(
                [(x, y, z) for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
            )
            out[g.name] = (inv @ T @ np.c_[c, np.ones(8)].T).T[:, :3]
        gr = self.gripper
        if gr is not None:
            bx, by = gr.body_size[0] / 2, gr.body_size[1] / 2
            out["gripper"] = np.array(
                [
                    (x, y, -z)
                    for x in (-bx, bx)
                    for y in (-by, by)
                    for z in (gr.finger_length, gr.length)
                ]
            )
        return out  # fmt: skip

    @cached_property
    def working_radius(self) -> float:
        """No tool point is farther than this from the base origin (a sum of the chain's
        lengths: an upper bound, used as the quick reach check of Eqs. 7-8)."""
        return float(self.reach[0])

    @cached_property
    def reach(self) -> np.ndarray:
        """reach[i]: no point of the arm beyond joint i is farther than this from joint i's
        origin (reach[0]: from the base origin), for any configuration: the chain's lengths
        and the collision geometry's bounding radii, summed (triangle inequality)."""
        m = self.model
        seg = np.array(
            [np.linalg.norm(m.jointPlacements[j].translation) for j in range(1, m.njoints)]
        )
        tip_off = np.linalg.norm(m.frames[self.tip_frame].placement.translation) + np.linalg.norm(
            self.tcp_in_tip.translation
        )
        extra = tip_off
        if self.gripper is not None:
            extra += math.hypot(*self.gripper.body_size)
        geo = np.zeros(self.n + 1)
        for g in self.geom.geometryObjects:
            r = np.linalg.norm(g.placement.translation) + _radius(g)
            geo[g.parentJoint] = max(geo[g.parentJoint], r)
        out = np.zeros(self.n + 1)
        for i in range(self.n + 1):  # i = 0: the base origin; i >= 1: joint i
            down = seg[i:].sum() if i < self.n else 0.0
            out[i] = down + max(extra, geo[i:].max())
        # from the base origin to joint 1's origin as well
        out[0] += np.linalg.norm(self._base_inv.translation)
        return out

    def motion_bound(self) -> np.ndarray:
        """rho (n,): a change dq moves no point of the arm by more than sum |dq_i| rho_i."""
        return self.reach[1:]

    def link_points(self, q) -> np.ndarray:
        """The joint origins and the TCP, (..., n + 1, 3) in the base frame."""
        import pinocchio as pin

        q = np.asarray(q, dtype=np.float64)
        flat = q.reshape(-1, self.n)
        out = np.empty((len(flat), self.n + 1, 3))
        for k, qk in enumerate(flat):
            pin.forwardKinematics(self.model, self.data, qk)
            for j in range(1, self.n + 1):
                out[k, j - 1] = (self._base_inv * self.data.oMi[j]).translation
            out[k, self.n] = self.fk_one(qk).translation
        return out.reshape(q.shape[:-1] + (self.n + 1, 3))

    def display_meshes(self) -> list:
        """(name, vertices, faces) of every collision element and the gripper (display_meshes)."""
        return display_meshes(self)

    def reach_at(self, q) -> np.ndarray:
        """r_j (n,): no point of the arm is farther than r_j from joint j's axis, at any
        configuration (the motion bound: the chain's lengths and the geometry's radii)."""
        return self.motion_bound()

    def _place(self, q) -> None:
        import pinocchio as pin

        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=np.float64))

    def fk_one(self, q):
        """The TCP pose as a pinocchio SE3 in the base frame."""
        self._place(q)
        return self._base_inv * self.data.oMf[self.tip_frame] * self.tcp_in_tip

    def fk(self, q) -> np.ndarray:
        """TCP poses (..., 4, 4) in the base frame for q (..., n)."""
        q = np.asarray(q, dtype=np.float64)
        flat = q.reshape(-1, self.n)
        out = np.empty((len(flat), 4, 4))
        for k, qk in enumerate(flat):
            out[k] = self.fk_one(qk).homogeneous
        return out.reshape(q.shape[:-1] + (4, 4))

    def within_limits(self, q) -> np.ndarray:
        q = np.asarray(q)
        return np.all((q >= self.lower - _LIMIT_TOL) & (q <= self.upper + _LIMIT_TOL), axis=-1)

    def _error(self, T_target, q) -> tuple[np.ndarray, np.ndarray]:
        """The pose error (6,) in the base frame and its Jacobian (6, n) at q."""
        import pinocchio as pin

        m, d = self.model, self.data
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        oMtip = d.oMf[self.tip_frame]
        cur = self._base_inv * oMtip * self.tcp_in_tip
        J6 = pin.getFrameJacobian(m, d, self.tip_frame, pin.LOCAL_WORLD_ALIGNED)
        R_b = self._base_inv.rotation
        Jv = R_b @ J6[:3]
        Jw = R_b @ J6[3:]
        # The TCP is offset from the tip frame: v_tcp = v_tip + w x r.
        r = cur.translation - (self._base_inv * oMtip).translation
        Jv = Jv - _cross_rows(r, Jw)
        ep = T_target.translation - cur.translation
        if self.orientation == "full":
            ew = cur.rotation @ pin.log3(cur.rotation.T @ T_target.rotation)
            return np.concatenate((ep, ew)), np.vstack([Jv, Jw])
        z, zt = cur.rotation[:, 2], T_target.rotation[:, 2]
        ew = _cross_rows(z, zt[:, None])[:, 0]
        P = np.eye(3) - np.outer(z, z)
        return np.concatenate((ep, ew)), np.vstack([Jv, P @ Jw])

    def ik(
        self,
        T,
        seed,
        tol: float = IK_TOL,
        rot_tol: float = IK_ROT_TOL,
        iterations: int = IK_ITERATIONS,
        stall: bool = False,
    ) -> np.ndarray | None:
        """A configuration within the limits whose TCP pose is T (4x4), near `seed`; None when
        the solver does not converge from there within `iterations` (position within `tol`,
        orientation within `rot_tol`). With `stall`, it also gives up when five steps have not
        halved the error (a target out of reach: the mask's `ik_batch`, where a give-up only
        marks a cell unreachable)."""
        import pinocchio as pin

        T = np.asarray(T, dtype=np.float64)
        target = pin.SE3(T[:3, :3], T[:3, 3])
        q = np.clip(np.asarray(seed, dtype=np.float64), self.lower, self.upper)
        w = np.r_[np.full(3, _POS_WEIGHT), np.ones(3)]
        lam = 1e-4
        e, J = self._error(target, q)
        err = float(np.sum((w * e) ** 2))

        def good(e) -> bool:
            return bool(np.max(np.abs(e[:3])) < tol and np.max(np.abs(e[3:])) < rot_tol)

        history = [err]
        for _ in range(iterations):
            if np.max(np.abs(e)) < 1e-12 or (good(e) and lam > 1e-2):
                break
            if stall and len(history) > 5 and not err < 0.5 * history[-6]:
                break
            history.append(err)
            step = self._step(J * w[:, None], e * w, q, lam)
            qn = np.clip(q + step, self.lower, self.upper)
            en, Jn = self._error(target, qn)
            errn = float(np.sum((w * en) ** 2))
            if errn < err:
                q, e, J, err = qn, en, Jn, errn
                lam = max(lam * 0.3, 1e-12)
            else:
                lam *= 10.0
                if lam > 1e6:
                    break
        return q if good(e) else None

    def _step(self, Jw: np.ndarray, ew: np.ndarray, q: np.ndarray, lam: float) -> np.ndarray:
        """The damped least-squares step, with the joints that sit at a limit and would be
        pushed past it held still (an active set: clipping them afterwards instead would leave
        a step that is no longer a descent direction, and the solver would stall at the
        limit)."""
        free = np.ones(self.n, dtype=bool)
        step = np.zeros(self.n)
        for _ in range(self.n):
            Jf = Jw[:, free]
            step[:] = 0.0
            step[free] = np.linalg.solve(Jf.T @ Jf + lam * np.eye(int(free.sum())), Jf.T @ ew)
            out = free & (
                ((q <= self.lower + _LIMIT_TOL) & (step < 0))
                | ((q >= self.upper - _LIMIT_TOL) & (step > 0))
            )
            if not out.any():
                break
            free &= ~out
            if not free.any():
                return np.zeros(self.n)
        return step

    def ik_nearest(self, T, ref) -> np.ndarray | None:
        """A solution for T: from `ref` first, then from seeded restarts (the nearest to ref)."""
        q = self.ik(T, ref)
        if q is not None:
            return q
        rng = np.random.default_rng(0)
        best = None
        for _ in range(IK_RESTARTS):
            seed = rng.uniform(self.lower, self.upper)
            q = self.ik(T, seed)
            if q is not None and (
                best is None or np.sum(np.abs(q - ref)) < np.sum(np.abs(best - ref))
            ):
                best = q
        return best

    def solve_path(self, points, rots, q_start=None, max_jump: float = 0.1, max_depth: int = 8):
        """Like core.arm.kinematics.solve_path: configurations for TCP points with orientations
        `rots`, each IK seeded from the previous solution; where a joint would jump more than
        `max_jump` or the solver fails, poses are inserted (lerp / slerp) up to `max_depth`
        halvings (`kinematics.refine`, the same refinement as the D-H arms'). Returns
        (u, q, bad)."""
        from core.arm.kinematics import pose, refine

        mats = rots.as_matrix()
        ref = np.asarray(self.home if q_start is None else q_start, dtype=np.float64)
        pts = np.asarray(points, dtype=np.float64)
        q0 = self.ik_nearest(pose(pts[0], rots[0]), ref)
        if q0 is None:
            return np.zeros(0), np.zeros((0, self.n)), 0
        us, qs = [0.0], [q0]
        for i in range(1, len(pts)):
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = mats[i], pts[i]
            q = self.ik(T, qs[-1])
            if q is not None and np.max(np.abs(q - qs[-1])) <= max_jump:
                us.append(float(i))
                qs.append(q)
            elif not refine(self.ik, pts, rots, i - 1.0, float(i), qs, us, max_jump, max_depth):
                return np.array(us), np.array(qs), i
        return np.array(us), np.array(qs), None

    # -- dynamics ----------------------------------------------------------------------------

    def torques(self, q, qd, qdd, payload_kg: float = 0.0) -> np.ndarray:
        """Joint torques (K, n) by RNEA on the URDF's inertias, with the project gripper's mass
        (when it has one) and the payload as point masses at its middle and at the TCP."""
        import pinocchio as pin

        m = self.model.copy()
        m.gravity = pin.Motion(np.array([0, 0, -9.81, 0, 0, 0]))
        tip = m.frames[self.tip_frame]
        jid, place = tip.parentJoint, tip.placement
        if self.gripper is not None:
            mid = place * self.flange * _se3((0, 0, self.gripper.length / 2), (0, 0, 0))
            m.appendBodyToJoint(
                jid,
                pin.Inertia(self.gripper.mass, mid.translation, np.eye(3) * 1e-6),
                pin.SE3.Identity(),
            )
        if payload_kg > 0:
            at = (place * self.tcp_in_tip).translation
            m.appendBodyToJoint(
                jid, pin.Inertia(payload_kg, at, np.eye(3) * 1e-6), pin.SE3.Identity()
            )
        d = m.createData()
        out = np.empty((len(q), self.n))
        for k in range(len(q)):
            out[k] = pin.rnea(m, d, q[k], qd[k], qdd[k])
        return out

    @property
    def total_mass(self) -> float:
        return float(sum(i.mass for i in self.model.inertias)) + (
            self.gripper.mass if self.gripper else 0.0
        )

    # -- geometry for collision and recordings ----------------------------------------------

    def geometry_poses(self, q) -> list[np.ndarray]:
        """The base-frame pose (4x4) of every collision element of the chain at q."""
        import pinocchio as pin

        pin.updateGeometryPlacements(
            self.model, self.data, self.geom, self.gdata, np.asarray(q, float)
        )
        return [(self._base_inv * M).homogeneous for M in self.gdata.oMg]

    def gripper_poses(self, q) -> list[np.ndarray]:
        """Base-frame poses of the project gripper's body (box centre) and finger rod centre."""
        if self.gripper is None:
            return []
        self._place(q)
        fl = self._base_inv * self.data.oMf[self.tip_frame] * self.flange
        g = self.gripper
        body = fl * _se3((0, 0, (g.length - g.finger_length) / 2), (0, 0, 0))
        # The finger capsule (total length finger_length, its round end's tip at the TCP): its
        # centre half the finger length back from the TCP.
        fing = fl * _se3((0, 0, g.length - g.finger_length / 2), (0, 0, 0))
        return [body.homogeneous, fing.homogeneous]


def display_meshes(arm: UrdfArm) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(name, vertices (V, 3) m in the element's own frame, triangles (T, 3)) for every collision
    element of the chain and the project gripper's parts, in the order of `display_poses`:
    what the arm stage checks, drawn (primitives tessellated by trimesh)."""
    import trimesh

    out = []
    for g in arm.geom.geometryObjects:
        geo, kind = g.geometry, type(g.geometry).__name__
        if kind == "Box":
            m = trimesh.creation.box(extents=2 * np.asarray(geo.halfSide))
        elif kind == "Cylinder":
            m = trimesh.creation.cylinder(radius=geo.radius, height=2 * geo.halfLength)
        elif kind == "Capsule":
            m = trimesh.creation.capsule(height=2 * geo.halfLength, radius=geo.radius)
        elif kind == "Sphere":
            m = trimesh.creation.icosphere(subdivisions=2, radius=geo.radius)
        else:
            v, f = _mesh(g.meshPath, tuple(float(s) for s in g.meshScale))
            out.append((g.name, v, f))
            continue
        out.append((g.name, np.asarray(m.vertices), np.asarray(m.faces)))
    gr = arm.gripper
    if gr is not None:
        body = trimesh.creation.box(extents=(*gr.body_size, gr.length - gr.finger_length))
        fing = trimesh.creation.capsule(
            height=gr.finger_length - 2 * gr.finger_radius, radius=gr.finger_radius
        )
        out += [("gripper", np.asarray(body.vertices), np.asarray(body.faces))]
        out += [("fingers", np.asarray(fing.vertices), np.asarray(fing.faces))]
    return out


def display_poses(arm: UrdfArm, q: np.ndarray) -> np.ndarray:
    """(N, G, 4, 4): the base-frame pose of each of `display_meshes` at each configuration."""
    q = np.asarray(q, dtype=np.float64).reshape(-1, arm.n)
    return np.array([arm.geometry_poses(qk) + arm.gripper_poses(qk) for qk in q])


def _radius(g) -> float:
    """The bounding radius of a pinocchio geometry object around its own origin."""
    geo = g.geometry
    kind = type(geo).__name__
    if kind == "Box":
        return float(np.linalg.norm(geo.halfSide))
    if kind in ("Cylinder", "Capsule"):
        return float(
            math.hypot(geo.radius, geo.halfLength) + (geo.radius if kind == "Capsule" else 0)
        )
    if kind == "Sphere":
        return float(geo.radius)
    return float(np.max(np.linalg.norm(_mesh(g.meshPath, tuple(g.meshScale))[0], axis=1)))


def _local_bounds(g) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) of a pinocchio geometry object in its own frame."""
    geo = g.geometry
    kind = type(geo).__name__
    if kind == "Box":
        h = np.asarray(geo.halfSide, dtype=np.float64)
    elif kind in ("Cylinder", "Capsule"):
        h = np.array(
            [geo.radius, geo.radius, geo.halfLength + (geo.radius if kind == "Capsule" else 0)]
        )
    elif kind == "Sphere":
        h = np.full(3, float(geo.radius))
    else:
        v = _mesh(g.meshPath, tuple(float(s) for s in g.meshScale))[0]
        return v.min(axis=0), v.max(axis=0)
    return -h, h


def _mesh(path: str, scale: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    """(vertices, triangles) of a mesh file, scaled (trimesh reads STL, OBJ, PLY, DAE). Kept
    in memory by path, scale and the file's modification time and size: a mesh written again
    while a process (a warm server) lives is read again."""
    st = os.stat(path)
    return _mesh_at(path, tuple(scale), st.st_mtime_ns, st.st_size)


@lru_cache(maxsize=64)
def _mesh_at(path: str, scale: tuple, mtime_ns: int, size: int) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    m = trimesh.load(path, force="mesh", process=False)
    return np.asarray(m.vertices, dtype=np.float64) * np.asarray(scale), np.asarray(
        m.faces, dtype=np.int64
    )


def _mesh_bvh(path: str, scale: tuple[float, float, float]):
    """(fcl.BVHModel, (lo, hi) of its vertices) of a mesh file, scaled, kept like `_mesh`:
    building the BVH of a link's mesh costs about 3 ms, and every whole-arm check of a plan
    made them all again. A BVH is only read by fcl; `UrdfCollision` gives two elements of one
    arm that use the same file separate ones."""
    st = os.stat(path)
    return _bvh_at(path, tuple(scale), st.st_mtime_ns, st.st_size)


@lru_cache(maxsize=64)
def _bvh_at(path: str, scale: tuple, mtime_ns: int, size: int):
    v, f = _mesh_at(path, scale, mtime_ns, size)
    return bvh(v, f), (v.min(axis=0), v.max(axis=0))


@dataclass(frozen=True)
class Hit:
    body: str
    obstacle: str
    why: str = ""  # when set: the collision library's failure, counted as a hit


class DistanceFailure(RuntimeError):
    """fcl answered a negative or non-finite distance: counted as a hit (fail closed)."""

    def __init__(self, hit: Hit, value: float):
        self.hit, self.value = hit, value
        super().__init__(
            f"the collision library gave the distance {value!r} between the arm's {hit.body} "
            f"and obstacle {hit.obstacle}"
        )


@dataclass(eq=False)
class UrdfCollision:
    """The arm's collision elements against the scene's obstacles (base frame), python-fcl.

    `obstacles` is a list of (name, fcl geometry, 4x4 pose), as made by `core.mesh` and
    `box_obstacles`, optionally with a fourth item: (lo, hi), bounds of the geometry in its own
    frame (`core.mesh.fcl_obstacles` gives them for meshes); every query is one
    manager-against-manager call, like core.arm.collision.

    `lower_bound()` is the same distance query on stand-ins that contain the real geometry:
    each mesh (a link's or an obstacle's) replaced by the box of its bounds in its own frame,
    primitives kept. A box-to-box query costs microseconds where a mesh-to-mesh one costs about
    a millisecond, and since every stand-in contains what it stands for, the stand-ins are never
    farther apart than the real geometry: what they give is a lower bound on `distance()`
    (minus LOWER_BOUND_SLACK for the solvers' own rounding). `check_path` uses it to ask for the
    exact distance only where it can change the answer."""

    arm: UrdfArm
    obstacles: list
    margin: float = 0.0  # the links (not the parts on the tool) count as hitting within this
    _fcl: object = field(init=False, repr=False)

    def __post_init__(self) -> None:
        import fcl

        self._fcl = fcl
        self._keep = []
        self._obstacle_names = {}
        objs = []
        stand_ins = []
        for name, geom, T, *bounds in self.obstacles:
            objs.append(fcl.CollisionObject(geom, fcl.Transform(T[:3, :3], T[:3, 3])))
            self._obstacle_names[id(geom)] = name
            self._keep.append(geom)
            sg, centre = _stand_in(geom, bounds[0] if bounds else None)
            c = T[:3, :3] @ centre + T[:3, 3]
            stand_ins.append(fcl.CollisionObject(sg, fcl.Transform(T[:3, :3], c)))
            self._keep.append(sg)
        self.obstacle_manager = fcl.DynamicAABBTreeCollisionManager()
        self.obstacle_manager.registerObjects(objs)
        self.obstacle_manager.setup()
        self._obstacle_objs = objs
        self._stand_in_obstacles = fcl.DynamicAABBTreeCollisionManager()
        self._stand_in_obstacles.registerObjects(stand_ins)
        self._stand_in_obstacles.setup()
        self._obstacle_stand_ins = stand_ins
        self._body_names = {}
        self.body_names: list[str] = []  # in the order of the bodies (elements, then gripper)
        self._bodies = []
        self._body_stand_ins = []
        self._stand_in_centres = []
        for g in self.arm.geom.geometryObjects:
            geom, bounds = _fcl_geometry(g)
            if id(geom) in self._body_names:  # a second element on the same mesh file: its own
                geom = bvh(*_mesh(g.meshPath, tuple(float(s) for s in g.meshScale)))
            self._body_names[id(geom)] = g.name
            self.body_names.append(g.name)
            self._bodies.append(fcl.CollisionObject(geom, fcl.Transform()))
            self._keep.append(geom)
            self._add_stand_in(geom, bounds)
        self._n_urdf = len(self._bodies)
        gr = self.arm.gripper
        if gr is not None:
            body = fcl.Box(gr.body_size[0], gr.body_size[1], gr.length - gr.finger_length)
            fing = fcl.Capsule(gr.finger_radius, gr.finger_length - 2 * gr.finger_radius)
            for name, geom in (("gripper", body), ("fingers", fing)):
                self._body_names[id(geom)] = name
                self.body_names.append(name)
                self._bodies.append(fcl.CollisionObject(geom, fcl.Transform()))
                self._keep.append(geom)
                self._add_stand_in(geom, None)
        self.body_manager = fcl.DynamicAABBTreeCollisionManager()
        self.body_manager.registerObjects(self._bodies)
        self.body_manager.setup()
        # The links (the elements not on the last joint), for the allowed-cell mask's margin.
        on_tool = [g.parentJoint == self.arm.n for g in self.arm.geom.geometryObjects]
        self._links = [b for b, t in zip(self._bodies[: self._n_urdf], on_tool) if not t]
        self.link_manager = None
        if self.margin > 0 and self._links:
            self.link_manager = fcl.DynamicAABBTreeCollisionManager()
            self.link_manager.registerObjects(self._links)
            self.link_manager.setup()
        self._stand_in_bodies = fcl.DynamicAABBTreeCollisionManager()
        self._stand_in_bodies.registerObjects(self._body_stand_ins)
        self._stand_in_bodies.setup()
        self._poses: list[np.ndarray] = []
        self._unplaced: str | None = None

    def _add_stand_in(self, geom, bounds) -> None:
        sg, centre = _stand_in(geom, bounds)
        self._body_stand_ins.append(self._fcl.CollisionObject(sg, self._fcl.Transform()))
        self._stand_in_centres.append(centre)
        self._keep.append(sg)

    def place(self, q) -> None:
        fcl = self._fcl
        poses = self.arm.geometry_poses(q) + self.arm.gripper_poses(q)
        for obj, T in zip(self._bodies, poses):
            obj.setTransform(fcl.Transform(T[:3, :3], T[:3, 3]))
        self.body_manager.update()
        if self.link_manager is not None:
            self.link_manager.update()
        self._poses = poses
        # fail closed: a pose that is not finite (a NaN configuration) is a hit, whatever fcl
        # would answer for it
        self._unplaced = next(
            (n for n, T in zip(self.body_names, poses) if not np.all(np.isfinite(T))), None
        )

    @property
    def has_obstacles(self) -> bool:
        return bool(self._obstacle_objs)

    def lower_bound(self) -> float:
        """A lower bound on `distance()` at the placed configuration, from the stand-ins (the
        class docstring): 0 when they overlap; inf without obstacles."""
        fcl = self._fcl
        if not self._obstacle_objs:
            return math.inf
        for obj, T, c in zip(self._body_stand_ins, self._poses, self._stand_in_centres):
            obj.setTransform(fcl.Transform(T[:3, :3], T[:3, :3] @ c + T[:3, 3]))
        self._stand_in_bodies.update()
        dd = fcl.DistanceData()
        self._stand_in_bodies.distance(self._stand_in_obstacles, dd, fcl.defaultDistanceCallback)
        d = float(dd.result.min_distance) - LOWER_BOUND_SLACK
        return d if 0.0 < d < math.inf else 0.0  # NaN or inf: no bound (the exact query decides)

    def hit(self) -> Hit | None:
        fcl = self._fcl
        if not self._obstacle_objs:
            return None
        if self._unplaced is not None:
            return Hit(self._unplaced, "(a pose that is not finite)")
        cd = fcl.CollisionData(
            request=fcl.CollisionRequest(num_max_contacts=1, enable_contact=True)
        )
        self.body_manager.collide(self.obstacle_manager, cd, fcl.defaultCollisionCallback)
        if not cd.result.is_collision:
            if self.link_manager is None:
                return None
            if self.lower_bound() > self.margin:  # the stand-ins are no nearer than the links
                return None
            dd = fcl.DistanceData()
            self.link_manager.distance(self.obstacle_manager, dd, fcl.defaultDistanceCallback)
            if dd.result.min_distance > self.margin:  # NaN is not: fail closed
                return None
            r = dd.result
            a = self._body_names.get(id(r.o1)) or self._body_names.get(id(r.o2), "?")
            b = self._obstacle_names.get(id(r.o2)) or self._obstacle_names.get(id(r.o1), "?")
            return Hit(a, b)
        c = cd.result.contacts[0]
        a = self._body_names.get(id(c.o1)) or self._body_names.get(id(c.o2), "?")
        b = self._obstacle_names.get(id(c.o2)) or self._obstacle_names.get(id(c.o1), "?")
        return Hit(a, b)

    def distance(self) -> float:
        """The least distance between the placed arm and the obstacles (inf without obstacles).
        Fails closed: a negative (penetration that `hit` missed) or non-finite answer from fcl
        raises `DistanceFailure`, which the arm stage counts as a hit."""
        fcl = self._fcl
        if not self._obstacle_objs:
            return math.inf
        dd = fcl.DistanceData()
        self.body_manager.distance(self.obstacle_manager, dd, fcl.defaultDistanceCallback)
        d = float(dd.result.min_distance)
        if not (0.0 <= d < math.inf):
            r = dd.result
            a = self._body_names.get(id(r.o1)) or self._body_names.get(id(r.o2), "?")
            b = self._obstacle_names.get(id(r.o2)) or self._obstacle_names.get(id(r.o1), "?")
            raise DistanceFailure(Hit(a, b), d)
        return d

    def check(self, q) -> Hit | None:
        self.place(q)
        return self.hit()

    def clearance(self, q) -> float:
        self.place(q)
        return 0.0 if self.hit() is not None else self.distance()

    def hits(self, q, todo) -> np.ndarray:
        """Whether the arm hits (or, with a margin, its links come that near) at each
        configuration of q (K, n) where `todo` (False elsewhere)."""
        out = np.zeros(len(q), dtype=bool)
        for k in np.nonzero(todo)[0]:
            out[k] = self.check(q[k]) is not None
        return out

    def probe(self, q) -> tuple[Hit | None, float]:
        """(hit or None, clearance) at q; a distance fcl cannot give is a hit (fail closed)."""
        self.place(q)
        h = self.hit()
        if h is not None:
            return h, 0.0
        try:
            return None, self.distance()
        except DistanceFailure as e:
            return Hit(e.hit.body, e.hit.obstacle, str(e)), 0.0

    def sweep(self, q, stop: bool = True, delta=None) -> tuple[np.ndarray, int | None, Hit | None]:
        """The clearances of the configurations q (K, n) in order (core.interfaces.ArmCollider).

        With `delta` (how far any point of the arm can move between neighbours), the exact
        (mesh) distance of a configuration is asked for only where it can change the answer of
        core.arm.pipeline.check_path: each gets the cheap `lower_bound` first; an interval whose
        ends' bounds already exceed its motion needs no halving (nor would it with the exact
        distances, which are no smaller), so only the ends of the others are measured exactly;
        and the least clearance takes the configurations in order of their bounds, stopping at
        the first bound at or above the least exact distance so far. The clearances returned
        are exact where measured, bounds elsewhere (each at or above the least exact one): same
        hits, same intervals halved, same least clearance as with every configuration measured
        (tests/arm/test_urdf.py), at a few exact queries instead of one each.

        Where the exact query is cheap anyway (obstacles far from the arm's meshes, which fcl's
        broad phase then skips, or small meshes) the bounds cost more than they save: the first
        configuration times both queries, and when the exact one is under BOUND_PAYS times the
        bound's, every configuration is measured exactly. Only the time taken depends on that
        choice, never the answer."""
        qs = np.asarray(q, dtype=np.float64).reshape(-1, self.arm.n)
        n = len(qs)
        dist = np.zeros(n)
        if delta is not None and n and self.has_obstacles and self.bounds_pay(qs[0]):
            bound = np.empty(n)
            for k in range(n):
                self.place(qs[k])
                h = self.hit()
                if h is not None:
                    return bound[:k], k, h
                bound[k] = self.lower_bound()
            exact = np.full(n, np.nan)

            def measure(k: int) -> float:
                if np.isnan(exact[k]):
                    h, exact[k] = self.probe(qs[k])
                    if h is not None:
                        raise _Touch(k, h)
                return float(exact[k])

            try:
                for k in np.nonzero(np.maximum(bound[:-1], bound[1:]) <= delta)[0]:
                    measure(int(k))
                    measure(int(k) + 1)
                best = math.inf if np.all(np.isnan(exact)) else float(np.nanmin(exact))
                for k in np.argsort(bound, kind="stable"):
                    if bound[k] >= best:
                        break
                    best = min(best, measure(int(k)))
            except _Touch as t:
                return np.where(np.isnan(exact), bound, exact)[: t.k], t.k, t.hit
            return np.where(np.isnan(exact), bound, exact), None, None
        first, first_hit = None, None
        for k in range(n):
            h, d = self.probe(qs[k])
            if h is not None:
                if first is None:
                    first, first_hit = k, h
                if stop:
                    return dist[:k], first, first_hit
                continue
            dist[k] = d
        return dist, first, first_hit

    def bounds_pay(self, q) -> bool:
        """Whether the lower bounds are worth their cost here (`sweep`): the exact query at q
        takes at least BOUND_PAYS times the bound's."""
        import time

        self.place(q)
        t0 = time.perf_counter()
        try:
            self.distance()
        except DistanceFailure:
            pass  # only timed here: the sweep meets this configuration's hit and names it
        t1 = time.perf_counter()
        self.lower_bound()
        t2 = time.perf_counter()
        return not (t1 - t0 < BOUND_PAYS * (t2 - t1))


# check_path measures a path's samples exactly only where their lower bounds leave it open when an
# exact distance costs at least this many lower bounds (a third to a half of the samples need
# one near the obstacles of the UR5 scenes).
BOUND_PAYS = 3.0


class _Touch(Exception):
    def __init__(self, k: int, hit: Hit):
        self.k, self.hit = k, hit


# Taken off every stand-in distance (metres): GJK's and the box solver's rounding (tolerance
# 1e-6) is below it, so a lower bound is never above the exact distance of the real geometry.
LOWER_BOUND_SLACK = 1e-5


def _cross_rows(r: np.ndarray, W: np.ndarray) -> np.ndarray:
    """r x w for every column w of W (3, n): numpy.cross's products and differences, in its
    order (the same bits), without its per-call overhead (most of the IK's time on 3-vectors)."""
    return np.array(
        [
            r[1] * W[2] - r[2] * W[1],
            r[2] * W[0] - r[0] * W[2],
            r[0] * W[1] - r[1] * W[0],
        ]
    )


def _fcl_geometry(g):
    """(python-fcl geometry, bounds) for a pinocchio collision element: primitives as themselves
    (bounds None), meshes as a BVH of their triangles (read by trimesh) with the (lo, hi) of
    their vertices in the element's frame."""
    import fcl

    geo = g.geometry
    kind = type(geo).__name__
    if kind == "Box":
        return fcl.Box(*(2 * np.asarray(geo.halfSide))), None
    if kind == "Cylinder":
        return fcl.Cylinder(geo.radius, 2 * geo.halfLength), None
    if kind == "Capsule":
        return fcl.Capsule(geo.radius, 2 * geo.halfLength), None
    if kind == "Sphere":
        return fcl.Sphere(geo.radius), None
    return _mesh_bvh(g.meshPath, tuple(float(s) for s in g.meshScale))


def _stand_in(geom, bounds):
    """(geometry, centre in the geometry's frame) of what stands in for `geom` in
    `UrdfCollision.lower_bound`: the box of a mesh's bounds, a primitive itself. A mesh without
    bounds stands for itself (exact, only not faster)."""
    import fcl

    if bounds is None:
        return geom, np.zeros(3)
    lo, hi = np.asarray(bounds[0], float), np.asarray(bounds[1], float)
    return fcl.Box(*np.maximum(hi - lo, 1e-9)), (lo + hi) / 2


def bvh(vertices: np.ndarray, faces: np.ndarray):
    """An fcl.BVHModel of a triangle mesh; ValueError for vertices that are not finite (fcl
    builds a BVH of them and answers finite, wrong distances) or triangles naming no vertex."""
    import fcl

    vertices, faces = np.asarray(vertices, np.float64), np.asarray(faces, np.int64)
    if not np.all(np.isfinite(vertices)):
        raise ValueError("a mesh vertex is not finite")
    if len(faces) and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise ValueError("a mesh triangle names a vertex the mesh does not have")

    m = fcl.BVHModel()
    m.beginModel(len(vertices), len(faces))
    m.addSubModel(np.asarray(vertices, np.float64), np.asarray(faces, np.int64))
    m.endModel()
    return m


def box_obstacles(boxes) -> list:
    """(name, lo, hi) boxes as (name, fcl.Box, pose) obstacles."""
    import fcl

    out = []
    for name, lo, hi in boxes:
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        T = np.eye(4)
        T[:3, 3] = (lo + hi) / 2
        out.append((name, fcl.Box(*(hi - lo)), T))
    return out


def dh_to_urdf(arm) -> str:
    """A URDF of a D-H preset (core.arm.preset.ArmPreset): the same chain, limits, masses and
    envelopes. Joint i turns about z of D-H frame i-1; the fixed part of T_i,
    Tz(d_i) Tx(a_i) Rx(alpha_i), is the origin of joint i+1 (then of the flange joint), and the
    TCP link sits the gripper's length along the flange's z. Each link's inertia is the solid
    cylinder of core.arm.energy, so both models give the same torques; its collision element
    is a cylinder of the envelope radius along the link's D-H segment; the gripper's mass is the
    flange link's."""
    from core.arm.energy import _cylinder_inertia

    def f(v: float) -> str:
        return repr(float(v))

    def vec(v) -> str:
        return " ".join(f(x) for x in v)

    out = [
        '<?xml version="1.0"?>',
        f"<!-- Generated by scripts/dh_to_urdf.py from core/arms/{arm.name}.toml: do not edit. -->",
        f'<robot name="{arm.name}">',
        '  <link name="base_link">',
        "    <inertial>",
        f'      <origin xyz="0 0 {f(arm.links[0].d / 2)}"/>',
        f'      <mass value="{f(arm.base_mass)}"/>',
        '      <inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/>',
        "    </inertial>",
        "    <collision>",
        f'      <origin xyz="0 0 {f(arm.links[0].d / 2)}"/>',
        f'      <geometry><cylinder radius="{f(arm.base_radius)}" length="{f(arm.links[0].d)}"/></geometry>',
        "    </collision>",
        "  </link>",
    ]
    parent = "base_link"
    origin_xyz, origin_rpy = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    for i, lk in enumerate(arm.links, 1):
        seg = np.array([lk.a, 0.0, lk.d])
        length = float(np.linalg.norm(seg))
        I = _cylinder_inertia(lk.mass, lk.radius, seg, length)
        out += [
            f'  <joint name="joint{i}" type="revolute">',
            f'    <parent link="{parent}"/>',
            f'    <child link="link{i}"/>',
            f'    <origin xyz="{vec(origin_xyz)}" rpy="{vec(origin_rpy)}"/>',
            '    <axis xyz="0 0 1"/>',
            f'    <limit lower="{f(lk.lo)}" upper="{f(lk.hi)}" velocity="{f(lk.max_speed)}" effort="1000"/>',
            "  </joint>",
            f'  <link name="link{i}">',
            "    <inertial>",
            f'      <origin xyz="{vec(seg / 2)}"/>',
            f'      <mass value="{f(lk.mass)}"/>',
            f'      <inertia ixx="{f(I[0, 0])}" ixy="{f(I[0, 1])}" ixz="{f(I[0, 2])}" '
            f'iyy="{f(I[1, 1])}" iyz="{f(I[1, 2])}" izz="{f(I[2, 2])}"/>',
            "    </inertial>",
        ]
        if length > 1e-9:
            # a cylinder along the segment: z of the element's frame turned onto seg
            pitch = math.atan2(seg[0], seg[2])
            out += [
                "    <collision>",
                f'      <origin xyz="{vec(seg / 2)}" rpy="0 {f(pitch)} 0"/>',
                f'      <geometry><cylinder radius="{f(lk.radius)}" length="{f(length)}"/></geometry>',
                "    </collision>",
            ]
        else:
            out += [
                "    <collision>",
                f'      <geometry><sphere radius="{f(lk.radius)}"/></geometry>',
                "    </collision>",
            ]
        out.append("  </link>")
        parent = f"link{i}"
        origin_xyz, origin_rpy = (lk.a, 0.0, lk.d), (lk.alpha, 0.0, 0.0)
    g = arm.gripper
    Ig = _cylinder_inertia(g.mass, max(g.body_size) / 2, np.array([0.0, 0.0, 1.0]), g.length)
    out += [
        '  <joint name="flange_joint" type="fixed">',
        f'    <parent link="{parent}"/>',
        '    <child link="flange"/>',
        f'    <origin xyz="{vec(origin_xyz)}" rpy="{vec(origin_rpy)}"/>',
        "  </joint>",
        '  <link name="flange">',
        "    <inertial>",
        f'      <origin xyz="0 0 {f(g.length / 2)}"/>',
        f'      <mass value="{f(g.mass)}"/>',
        f'      <inertia ixx="{f(Ig[0, 0])}" ixy="0" ixz="0" iyy="{f(Ig[1, 1])}" iyz="0" '
        f'izz="{f(Ig[2, 2])}"/>',
        "    </inertial>",
        "  </link>",
        '  <joint name="tcp_joint" type="fixed">',
        '    <parent link="flange"/>',
        '    <child link="tcp"/>',
        f'    <origin xyz="0 0 {f(g.length)}"/>',
        "  </joint>",
        '  <link name="tcp"/>',
        "</robot>",
        "",
    ]
    return "\n".join(out)
