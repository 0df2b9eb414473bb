"""Arm presets (`core/arms/*.toml`, format `esaco-arm/1`): load and validate, SI units inside.

A scenario names its arm in `[arm] preset = "paper-6dof"` (a file shipped in `core/arms/`) or gives
the path of a user's own arm file (relative to the scenario file). Every problem is reported as
one `FILE: KEY: MESSAGE` line (`ArmPresetError`), like the scenario loader's.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass, fields
from functools import cached_property, lru_cache
from pathlib import Path

import numpy as np

FORMAT = "esaco-arm/1"
PRESET_DIR = Path(__file__).resolve().parent.parent / "arms"
NONE = "none"  # `[arm] preset = "none"`: plan for the gripper point only, no arm stage
_PER_METRE = {"mm": 1000.0, "cm": 100.0, "m": 1.0}


@dataclass(frozen=True)
class Link:
    """One link in standard D-H form (metres, radians) with its limits, mass and envelope."""

    d: float
    a: float
    alpha: float
    lo: float
    hi: float
    max_speed: float  # rad/s
    max_accel: float  # rad/s^2
    mass: float
    radius: float


@dataclass(frozen=True)
class Gripper:
    length: float  # flange -> TCP along z6
    finger_length: float
    finger_radius: float
    body_size: tuple[float, float]
    mass: float
    jaw_min: float
    jaw_max: float
    grip_force: float  # N, each jaw
    friction: float


@dataclass(frozen=True)
class ArmPreset:
    name: str
    links: tuple[Link, ...]
    gripper: Gripper
    max_load: float
    working_radius: float
    max_tcp_speed: float
    max_tcp_accel: float
    base_mass: float
    base_radius: float
    max_energy: float
    home: tuple[float, ...]  # radians
    source: str = ""
    actuators: str = ""  # the board's actuator profile (core.arm.actuators), a path; "" none

    @cached_property
    def d(self) -> np.ndarray:
        return np.array([lk.d for lk in self.links])

    @cached_property
    def a(self) -> np.ndarray:
        return np.array([lk.a for lk in self.links])

    @cached_property
    def alpha(self) -> np.ndarray:
        return np.array([lk.alpha for lk in self.links])

    @cached_property
    def lower(self) -> np.ndarray:
        return np.array([lk.lo for lk in self.links])

    @cached_property
    def upper(self) -> np.ndarray:
        return np.array([lk.hi for lk in self.links])

    @cached_property
    def max_speed(self) -> np.ndarray:
        return np.array([lk.max_speed for lk in self.links])

    @cached_property
    def max_accel(self) -> np.ndarray:
        return np.array([lk.max_accel for lk in self.links])

    @property
    def total_mass(self) -> float:
        return self.base_mass + sum(lk.mass for lk in self.links) + self.gripper.mass

    # -- the Arm interface (core.interfaces.Arm): a D-H chain, its analytic IK, its envelopes --

    @property
    def dof(self) -> int:
        return len(self.links)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The joints as the arm's URDF names them (core.arm.urdf.dh_to_urdf)."""
        return tuple(f"joint{i + 1}" for i in range(len(self.links)))

    @property
    def jaws(self) -> Gripper:
        return self.gripper

    def fk(self, q) -> np.ndarray:
        """The TCP pose (..., 4, 4) in the base frame (Eq. 10 times the tool offset)."""
        from core.arm import kinematics

        return kinematics.frames(self, q)[..., 7, :, :]

    def within_limits(self, q) -> np.ndarray:
        from core.arm import kinematics

        return kinematics.within_limits(self, q)

    def ik_nearest(self, T, ref) -> np.ndarray | None:
        """The analytic spherical-wrist IK's solution nearest `ref` (core.arm.kinematics)."""
        from core.arm import kinematics

        return kinematics.ik_nearest(self, T, ref)

    def ik_batch(self, R, p, ref) -> tuple[np.ndarray, np.ndarray]:
        from core.arm import kinematics

        return kinematics.ik_batch(self, R, p, ref)

    def solve_path(self, points, rots, q_start=None):
        from core.arm import kinematics

        return kinematics.solve_path(self, points, rots, q_start)

    def motion_bound(self) -> np.ndarray:
        """rho_i (6,): no point of the arm's envelopes is farther than rho_i from joint i's
        axis, so a change dq moves every point by at most sum_i |dq_i| rho_i."""
        lk = self.links
        g = self.gripper
        rest = np.array([sum(abs(x.a) + abs(x.d) for x in lk[i:]) for i in range(6)])
        size = g.length + max(g.body_size) + max(x.radius for x in lk) + self.base_radius
        return rest + size

    def link_points(self, q) -> np.ndarray:
        """The frame origins (base, joints 1..6, TCP), (..., 8, 3) in the base frame: the arm
        drawn as a line strip."""
        from core.arm import kinematics

        return kinematics.frames(self, q)[..., :3, 3]

    def display_meshes(self) -> list:
        """Meshes to draw the arm with: none (its envelopes are primitives; `link_points`)."""
        return []

    def reach_at(self, q) -> np.ndarray:
        """r_j (6,): no point of the envelopes is farther than r_j from joint j's axis at any of
        the configurations q (F, 6). The distance to a line is convex along a segment, so the
        frame origins (and the TCP) beyond joint j bound every link segment; the envelopes' own
        size is added."""
        from core.arm import kinematics

        F = kinematics.frames(self, np.asarray(q, float))  # (F, 8, 4, 4)
        g = self.gripper
        size = max(max(lk.radius for lk in self.links), float(np.hypot(*g.body_size)) / 2)
        out = np.zeros(6)
        for j in range(6):
            o = F[:, j, :3, 3][:, None, :]
            z = F[:, j, :3, 2][:, None, :]
            d = F[:, j + 1 :, :3, 3] - o
            perp = d - np.sum(d * z, axis=-1, keepdims=True) * z
            out[j] = float(np.linalg.norm(perp, axis=-1).max()) + size
        return out

    def collision(self, scene, margin: float = 0.0):
        """The envelopes against the scene's boxes (core.arm.collision.ArmCollision)."""
        from core.arm.collision import ArmCollision

        return ArmCollision(self, scene.boxes, margin=margin)

    def tool_bodies(self) -> dict[str, np.ndarray]:
        """Corners of the gripper body, the flange and the wrist housing in the tool frame (TCP
        at the origin, z6 towards the flange = -z)."""
        g = self.gripper
        d6 = self.links[5].d
        r_fl, r_wr = self.links[5].radius, self.links[4].radius
        bx, by = g.body_size[0] / 2, g.body_size[1] / 2
        return {
            "gripper": np.array(
                [(x, y, -z) for x in (-bx, bx) for y in (-by, by) for z in (g.finger_length, g.length)]
            ),
            "flange": np.array(
                [(x, y, -z) for x in (-r_fl, r_fl) for y in (-r_fl, r_fl) for z in (g.length, g.length + d6)]
            ),
            "wrist": np.array(
                [(x, y, -(g.length + d6) + z) for x in (-r_wr, r_wr) for y in (-r_wr, r_wr) for z in (-r_wr, r_wr)]
            ),
        }  # fmt: skip

    def torques(self, q, qd, qdd, payload_kg: float = 0.0) -> np.ndarray:
        from core.arm import energy

        return energy.torques(self, q, qd, qdd, payload_kg)

    def with_limits(self, lower, upper, max_speed) -> ArmPreset:
        import dataclasses

        links = tuple(
            dataclasses.replace(lk, lo=float(lo), hi=float(hi), max_speed=float(v))
            for lk, lo, hi, v in zip(self.links, lower, upper, max_speed)
        )
        return dataclasses.replace(self, links=links)

    def cache_inputs(self) -> tuple:
        return tuple(getattr(self, f.name) for f in fields(self))

    def fingerprint(self) -> str:
        """A stable text of every number, for cache keys."""
        return repr(
            [getattr(self, f.name) for f in fields(self) if f.name not in ("source", "actuators")]
        )


class ArmPresetError(ValueError):
    def __init__(self, source: str, problems: list[tuple[str, str]]):
        self.source = source
        self.problems = problems
        super().__init__("\n".join(self.lines()))

    def lines(self) -> list[str]:
        return [f"{self.source}: {k}: {m}" for k, m in self.problems]


def known_presets() -> list[str]:
    return sorted(p.stem for p in PRESET_DIR.glob("*.toml"))


def resolve(preset: str, relative_to: str | os.PathLike | None = None) -> Path:
    """The file of a preset name or path. Raises `ArmPresetError` when there is none."""
    if preset.endswith(".toml") or "/" in preset or os.sep in preset:
        p = Path(preset)
        if not p.is_absolute() and relative_to is not None:
            p = Path(relative_to).parent / p
        from core.mesh import file_problem

        why = file_problem(p, "an arm file", 1 << 20)  # a FIFO would block, /dev/zero not end
        if why is not None:
            raise ArmPresetError(
                str(p), [("(file)", "no such arm file" if why == "no such file" else why)]
            )
        return p
    p = PRESET_DIR / f"{preset}.toml"
    if not p.is_file():
        known = ", ".join([*known_presets(), NONE])
        raise ArmPresetError(
            "arm.preset",
            [(repr(preset), f"unknown preset; known: {known} (or the path of a .toml arm file)")],
        )
    return p


def load_preset(preset: str = "paper-6dof", relative_to=None):
    """The arm of a preset name or an arm file (core.interfaces.Arm): a D-H table
    (`esaco-arm/1`, this module) or a URDF arm (`esaco-urdf-arm/1`, core.arm.urdf)."""
    path = resolve(preset, relative_to)
    from core.arm import urdf

    if urdf.is_urdf_file(path):
        try:
            arm = urdf.load_file(path)
        except urdf.UrdfArmError as e:
            raise ArmPresetError(e.source, e.problems) from None
    else:
        arm = _load_file(str(path.resolve()), path.stat().st_mtime_ns)
    _check_board(arm)
    return arm


def _check_board(arm) -> None:
    """The actuator profile the arm file names must be readable and fit the arm (a board range
    wider than the arm's, a pulse outside the clamps...): else an error of the arm file."""
    from core.arm import actuators

    try:
        profile = actuators.profile_of(arm)
        bad = [] if profile is None else actuators.mismatches(arm, profile)
    except (actuators.ProfileError, OSError) as e:
        bad = [str(e)]
    if bad:
        raise ArmPresetError(arm.source, [("actuators", bad[0])])


@lru_cache(maxsize=16)
def _load_file(path: str, _mtime: int) -> ArmPreset:
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as e:
        raise ArmPresetError(path, [("(file)", f"cannot be read: {e}")]) from None
    except tomllib.TOMLDecodeError as e:
        raise ArmPresetError(path, [("(syntax)", f"not valid TOML: {e}")]) from None
    return parse(data, path)


def parse(data: dict, source: str = "<arm>") -> ArmPreset:
    problems: list[tuple[str, str]] = []

    def num(t: dict, key: str, prefix: str, lo: float | None = 0.0, positive=False) -> float:
        full = f"{prefix}.{key}" if prefix else key
        if key not in t:
            problems.append((full, "missing"))
            return math.nan
        v = t[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            problems.append((full, f"must be a finite number, got {v!r}"))
            return math.nan
        if positive and v <= 0:
            problems.append((full, f"must be > 0, got {v:g}"))
        elif lo is not None and v < lo:
            problems.append((full, f"must be >= {lo:g}, got {v:g}"))
        return float(v)

    def unknown(t: dict, allowed: set[str], prefix: str) -> None:
        for k in t:
            if k not in allowed:
                problems.append(
                    (
                        f"{prefix}.{k}" if prefix else k,
                        f"unknown key; known: {', '.join(sorted(allowed))}",
                    )
                )

    top = {
        "format", "name", "units", "max_load_kg", "working_radius", "max_tcp_speed_m_s",
        "max_tcp_accel_m_s2", "base_mass_kg", "base_radius", "max_energy_j", "home_deg",
        "links", "gripper", "actuators",
    }  # fmt: skip
    unknown(data, top, "")
    if data.get("format") != FORMAT:
        problems.append(("format", f'must be "{FORMAT}", got {data.get("format")!r}'))
    units = data.get("units", "mm")
    if units not in _PER_METRE:
        problems.append(("units", f"must be one of mm, cm, m; got {units!r}"))
        units = "mm"
    per_m = _PER_METRE[units]
    L = 1.0 / per_m
    links_raw = data.get("links")
    links: list[Link] = []
    if not isinstance(links_raw, list) or len(links_raw) != 6:
        problems.append(("links", "must be six [[links]] tables (a 6-DOF arm)"))
        links_raw = []
    link_keys = {
        "d", "a", "alpha_deg", "range_deg", "max_speed_deg_s", "max_accel_deg_s2", "mass_kg",
        "radius",
    }  # fmt: skip
    for i, t in enumerate(links_raw):
        prefix = f"links[{i}]"
        if not isinstance(t, dict):
            problems.append((prefix, "must be a table"))
            continue
        unknown(t, link_keys, prefix)
        rng = t.get("range_deg")
        if (
            not isinstance(rng, list)
            or len(rng) != 2
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in rng)
            or not rng[0] < rng[1]
        ):
            problems.append(
                (f"{prefix}.range_deg", f"must be [low, high] with low < high, got {rng!r}")
            )
            rng = [0.0, 0.0]
        links.append(
            Link(
                d=num(t, "d", prefix, lo=None) * L,
                a=num(t, "a", prefix, lo=None) * L,
                alpha=math.radians(num(t, "alpha_deg", prefix, lo=None)),
                lo=math.radians(rng[0]),
                hi=math.radians(rng[1]),
                max_speed=math.radians(num(t, "max_speed_deg_s", prefix, positive=True)),
                max_accel=math.radians(num(t, "max_accel_deg_s2", prefix, positive=True)),
                mass=num(t, "mass_kg", prefix),
                radius=num(t, "radius", prefix, positive=True) * L,
            )
        )
    g = data.get("gripper")
    gripper = None
    if not isinstance(g, dict):
        problems.append(("gripper", "missing table"))
    else:
        gkeys = {
            "length", "finger_length", "finger_radius", "body_size", "mass_kg", "jaw_min",
            "jaw_max", "grip_force_n", "friction",
        }  # fmt: skip
        unknown(g, gkeys, "gripper")
        bs = g.get("body_size")
        if (
            not isinstance(bs, list)
            or len(bs) != 2
            or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0 for v in bs
            )
        ):
            problems.append(("gripper.body_size", f"must be two positive numbers, got {bs!r}"))
            bs = [1.0, 1.0]
        gripper = Gripper(
            length=num(g, "length", "gripper", positive=True) * L,
            finger_length=num(g, "finger_length", "gripper", positive=True) * L,
            finger_radius=num(g, "finger_radius", "gripper", positive=True) * L,
            body_size=(bs[0] * L, bs[1] * L),
            mass=num(g, "mass_kg", "gripper"),
            jaw_min=num(g, "jaw_min", "gripper") * L,
            jaw_max=num(g, "jaw_max", "gripper", positive=True) * L,
            grip_force=num(g, "grip_force_n", "gripper", positive=True),
            friction=num(g, "friction", "gripper", positive=True),
        )
        if gripper.finger_length >= gripper.length:
            problems.append(("gripper.finger_length", "must be shorter than gripper.length"))
        if not gripper.finger_radius < gripper.finger_length:  # the rod's capsule has fl - r
            problems.append(("gripper.finger_radius", "must be below gripper.finger_length"))
        for k in ("length", "finger_length", "finger_radius", "jaw_max"):  # finite, gripper-sized
            if not getattr(gripper, k) <= 2.0:
                problems.append((f"gripper.{k}", "must be at most 2 m"))
        if not max(bs) * L <= 2.0:
            problems.append(("gripper.body_size", "must be at most 2 m on each side"))
        if not gripper.mass <= 100.0:
            problems.append(("gripper.mass_kg", "must be at most 100 kg"))
        if gripper.jaw_min >= gripper.jaw_max:
            problems.append(("gripper.jaw_min", "must be below gripper.jaw_max"))
    home = data.get("home_deg", [0, 0, 0, 0, 0, 0])
    if (
        not isinstance(home, list)
        or len(home) != 6
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in home)
    ):
        problems.append(("home_deg", f"must be six angles, got {home!r}"))
        home = [0] * 6
    name = data.get("name", Path(source).stem)
    actuators = data.get("actuators", "")
    if not isinstance(actuators, str):
        problems.append(
            ("actuators", f"must be the path of an actuator profile, got {actuators!r}")
        )
        actuators = ""
    elif actuators:
        # relative to the arm file (like a scenario's own arm file is relative to the scenario),
        # else to core/arms/, so a copy of a shipped preset keeps naming the same board
        ap = Path(actuators)
        if not ap.is_absolute():
            here = Path(source).resolve().parent / ap
            ap = here if here.is_file() else PRESET_DIR / ap
            if not ap.is_file():
                ap = here
        if not ap.is_file():
            problems.append(("actuators", f"no such actuator profile: {ap}"))
        actuators = str(ap.resolve())
    preset = None
    if not problems:
        preset = ArmPreset(
            name=str(name),
            links=tuple(links),
            gripper=gripper,  # type: ignore[arg-type]
            max_load=num(data, "max_load_kg", "", positive=True),
            working_radius=num(data, "working_radius", "", positive=True) * L,
            max_tcp_speed=num(data, "max_tcp_speed_m_s", "", positive=True),
            max_tcp_accel=num(data, "max_tcp_accel_m_s2", "", positive=True),
            base_mass=num(data, "base_mass_kg", ""),
            base_radius=num(data, "base_radius", "", positive=True) * L,
            max_energy=num(data, "max_energy_j", "", positive=True),
            home=tuple(math.radians(v) for v in home),
            source=source,
            actuators=actuators,
        )
        for i, (lk, h) in enumerate(zip(preset.links, preset.home)):
            if not lk.lo <= h <= lk.hi:
                problems.append((f"home_deg[{i}]", "is outside the joint's range_deg"))
    if problems:
        raise ArmPresetError(source, problems)
    return preset  # type: ignore[return-value]
