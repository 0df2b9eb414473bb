"""A URDF read and checked before pinocchio sees it, so that no element is dropped quietly.

urdfdom (the C++ parser under pinocchio) prints `Error: radius [0,05] is not a valid float` to
the process's stderr and goes on without the element: a link's collision cylinder vanishes, and
the arm is "clear" through a box; `<mass value="nan"/>` zeroes a mass. So every number of every
link's collision and inertial elements and of every joint is parsed here, by the URDF
specification's rules, and checked (finite, positive where a size, within the coordinate
bound); every mesh a collision element names is resolved (`package://` within its package, a
relative name next to the URDF) and read with the same checks as an obstacle's mesh
(core.mesh.read_mesh: a regular file, bounded size and triangles, finite, non-degenerate). The
text handed to pinocchio has each mesh's resolved absolute path, so what pinocchio loads is
what was checked. Problems come back as (key, message) pairs naming the link or joint and the
attribute (`link link2: collision[0].geometry.cylinder.radius: ...`).

Written by hand with ElementTree: urdfdom's own checks are the ones that drop elements, and no
Python URDF library checks finiteness or sizes.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

MAX_URDF_BYTES = 8 * 1024**2  # a URDF file (the shipped ones are under 60 kB)
MAX_URDF_ELEMENTS = 100_000  # XML elements of a URDF
MIN_SIZE_M = 1e-6  # a collision primitive's sizes, and a joint's smallest speed limit (rad/s)
MAX_SIZE_M = 1000.0  # a collision primitive's sizes and origins (the coordinate bound)
MAX_MASS_KG = 1e5  # a link's mass; 0 is allowed (a massless frame), below MIN_MASS_KG is not
MIN_MASS_KG = 1e-9
MAX_INERTIA = 1e6  # kg m^2, each inertia entry
MAX_JOINT_SPEED = 1e3  # rad/s (or m/s for a prismatic joint), a joint's velocity limit
MAX_JOINT_RANGE = 1e3  # rad (or m), |lower| and |upper|
XACRO_NS = "http://www.ros.org/wiki/xacro"


@dataclass
class Checked:
    """A checked URDF: the text for pinocchio, the mimic joints, the links' mesh triangles."""

    xml: str
    mimic: dict[str, str] = field(default_factory=dict)  # joint -> the joint it mimics
    triangles: int = 0


def read(path: Path, package_dirs, resolve) -> tuple[Checked | None, list[tuple[str, str]]]:
    """(the checked URDF or None, problems). `resolve(uri, relative_to, package_dirs)` is
    core.arm.urdf.resolve."""
    from core.mesh import MeshError, file_problem, read_mesh

    problems: list[tuple[str, str]] = []
    if path.suffix.lower() == ".xacro" or path.name.lower().endswith(".urdf.xacro"):
        return None, [
            ("(urdf)", "is a xacro file: expand it with xacro first (xacro FILE > arm.urdf)")
        ]
    why = file_problem(path, "a URDF file", MAX_URDF_BYTES)
    if why is not None:
        return None, [("(urdf)", why)]
    try:
        raw = path.read_bytes()[: MAX_URDF_BYTES + 1]
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        return None, [("(urdf)", f"is not UTF-8 text (byte {e.start})")]
    except OSError as e:
        return None, [("(urdf)", f"cannot be read: {e.strerror}")]
    head = text[:4096].upper()
    if "<!DOCTYPE" in head or "<!ENTITY" in text.upper():
        return None, [("(urdf)", "declares a DTD or entities, which a URDF never needs: refused")]
    try:
        root = ET.fromstring(text)
    except ET.ParseError as e:
        return None, [("(syntax)", f"not well-formed XML: {e}")]
    if any(str(el.tag).startswith(f"{{{XACRO_NS}}}") for el in root.iter()):
        return None, [
            ("(urdf)", "is a xacro file: expand it with xacro first (xacro FILE > arm.urdf)")
        ]
    if root.tag != "robot":
        return None, [("(urdf)", f"the root element is <{root.tag}>, not <robot>")]
    if sum(1 for _ in root.iter()) > MAX_URDF_ELEMENTS:
        return None, [("(urdf)", f"has more than {MAX_URDF_ELEMENTS:,} XML elements")]

    def num(where: str, el, attr: str, n: int, *, default=None, lo=None, hi=None, positive=False):
        """The `n` numbers of attribute `attr` of `el`, each finite, |v| <= hi, > lo."""
        v = el.get(attr)
        if v is None:
            if default is None:
                problems.append((where, f"{attr}: missing"))
            return default
        if "${" in v or "$(" in v:
            problems.append(
                (where, f"{attr}: {v!r} is a xacro expression: expand the file with xacro first")
            )
            return default
        parts = v.split()
        vals = []
        for s in parts:
            try:
                vals.append(float(s))
            except ValueError:
                problems.append((where, f"{attr}: {v!r} is not {_count(n)}"))
                return default
        if len(vals) != n:
            problems.append((where, f"{attr}: {v!r} is not {_count(n)}"))
            return default
        for x in vals:
            if not math.isfinite(x):
                problems.append((where, f"{attr}: {v!r} is not finite"))
                return default
            if positive and not x > 0:
                problems.append((where, f"{attr}: {v!r} must be > 0"))
                return default
            if lo is not None and 0 < abs(x) < lo:
                problems.append((where, f"{attr}: {v!r} is below {lo:g}"))
                return default
            if hi is not None and abs(x) > hi:
                problems.append((where, f"{attr}: {v!r} is beyond {hi:g}"))
                return default
        return vals

    def origin(where: str, el) -> None:
        o = el.find("origin")
        if o is not None:
            num(f"{where}.origin", o, "xyz", 3, default=[0, 0, 0], hi=MAX_SIZE_M)
            num(f"{where}.origin", o, "rpy", 3, default=[0, 0, 0], hi=1e3)

    out = Checked(xml="")
    for li, link in enumerate(root.iter("link")):
        lname = link.get("name") or f"#{li}"
        base = f"link {lname}"
        inertial = link.findall("inertial")
        for ine in inertial:
            w = f"{base}: inertial"
            origin(w, ine)
            m = ine.find("mass")
            if m is None:
                problems.append((w, "mass: missing"))
            else:
                mv = num(f"{w}.mass", m, "value", 1, hi=MAX_MASS_KG)
                if mv is not None and (mv[0] < 0 or 0 < mv[0] < MIN_MASS_KG):
                    problems.append(
                        (
                            f"{w}.mass",
                            f"value: {m.get('value')!r} must be 0 or {MIN_MASS_KG:g} to {MAX_MASS_KG:g}",
                        )
                    )
            i = ine.find("inertia")
            if i is not None:
                for a in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
                    vals = num(f"{w}.inertia", i, a, 1, default=[0.0], hi=MAX_INERTIA)
                    if vals is not None and a in ("ixx", "iyy", "izz") and vals[0] < 0:
                        problems.append((f"{w}.inertia", f"{a}: {i.get(a)!r} must be >= 0"))
        for k, col in enumerate(link.findall("collision")):
            w = f"{base}: collision[{k}]"
            origin(w, col)
            g = col.find("geometry")
            shapes = [] if g is None else list(g)
            if len(shapes) != 1:
                problems.append((f"{w}.geometry", "must hold exactly one shape"))
                continue
            sh = shapes[0]
            ws = f"{w}.geometry.{sh.tag}"
            size = dict(lo=MIN_SIZE_M, hi=MAX_SIZE_M, positive=True)
            if sh.tag == "box":
                num(ws, sh, "size", 3, **size)
            elif sh.tag in ("cylinder", "capsule"):
                num(ws, sh, "radius", 1, **size)
                num(ws, sh, "length", 1, **size)
            elif sh.tag == "sphere":
                num(ws, sh, "radius", 1, **size)
            elif sh.tag == "mesh":
                sc = num(ws, sh, "scale", 3, default=[1.0, 1.0, 1.0], lo=1e-9, hi=1e9)
                if sc is not None and any(x == 0 for x in sc):
                    problems.append((ws, f"scale: {sh.get('scale')!r} must not be 0"))
                uri = sh.get("filename")
                if not uri:
                    problems.append((ws, "filename: missing"))
                    continue
                try:
                    p = _resolve_mesh(uri, path, package_dirs, resolve)
                except (FileNotFoundError, ValueError) as e:
                    problems.append((ws, f"filename: {e}"))
                    continue
                try:
                    mesh = read_mesh(p, solid=False)
                except MeshError as e:
                    problems.append((ws, f"filename: {e}"))
                    continue
                far = float(abs(mesh.vertices).max()) * max(abs(x) for x in (sc or [1.0]))
                if not far <= MAX_SIZE_M:
                    problems.append(
                        (ws, f"filename: {p}: scaled, it reaches {far:.3g} m from its origin, "
                         f"beyond {MAX_SIZE_M:g} m")
                    )  # fmt: skip
                    continue
                out.triangles += len(mesh.faces)
                sh.set("filename", str(p.resolve()))
            else:
                problems.append((ws, f"unknown shape <{sh.tag}>"))
    for ji, joint in enumerate(root.iter("joint")):
        jname = joint.get("name") or f"#{ji}"
        w = f"joint {jname}"
        origin(w, joint)
        ax = joint.find("axis")
        if ax is not None:
            a = num(f"{w}.axis", ax, "xyz", 3, default=[1, 0, 0], hi=1e6)
            if a is not None and not math.hypot(*a) > 1e-9:
                problems.append((f"{w}.axis", f"xyz: {ax.get('xyz')!r} is not a direction"))
        lim = joint.find("limit")
        if lim is not None:
            lo = num(f"{w}.limit", lim, "lower", 1, default=[0.0], hi=MAX_JOINT_RANGE)
            up = num(f"{w}.limit", lim, "upper", 1, default=[0.0], hi=MAX_JOINT_RANGE)
            vel = num(f"{w}.limit", lim, "velocity", 1, default=[0.0], hi=MAX_JOINT_SPEED)
            num(f"{w}.limit", lim, "effort", 1, default=[0.0], hi=1e9)
            if vel is not None and vel[0] < 0:
                problems.append((f"{w}.limit", f"velocity: {lim.get('velocity')!r} must be >= 0"))
            if lo is not None and up is not None and joint.get("type") in ("revolute", "prismatic"):
                if lo[0] > up[0]:
                    problems.append((f"{w}.limit", f"lower {lo[0]:g} is above upper {up[0]:g}"))
        mimic = joint.find("mimic")
        if mimic is not None:
            num(f"{w}.mimic", mimic, "multiplier", 1, default=[1.0], hi=1e6)
            num(f"{w}.mimic", mimic, "offset", 1, default=[0.0], hi=1e6)
            out.mimic[jname] = mimic.get("joint", "")
    from core.mesh import MAX_SCENE_TRIANGLES

    if out.triangles > MAX_SCENE_TRIANGLES:
        problems.append(
            ("(urdf)", f"its collision meshes have {out.triangles:,} triangles; at most "
             f"{MAX_SCENE_TRIANGLES:,} are supported")
        )  # fmt: skip
    if problems:
        return None, problems
    out.xml = ET.tostring(root, encoding="unicode")
    return out, []


def _count(n: int) -> str:
    return "a number" if n == 1 else f"{n} numbers"


def _resolve_mesh(uri: str, urdf: Path, package_dirs, resolve) -> Path:
    """A collision mesh's file: `package://PKG/rest` within PKG's folder (`resolve` refuses a
    name that leaves it), `file://` or a path, relative names next to the URDF."""
    if uri.startswith("file://"):
        uri = uri[len("file://") :]
    return resolve(uri, urdf, package_dirs)
