"""Scenario files (docs/scenario-format.md): load, validate, save atomically.

A scenario describes the cell: the workspace, the box obstacles, the gripper's start and goal, the
planner's parameters, and optionally the arm and the part being carried. Files declare their
`units` ("cm" by default, as in the paper); everything in a loaded `Scenario` is SI (metres,
radians). Conversion happens here and nowhere else.

Every key the format has is declared once, in `core.schema` (its type, default, bounds and
meaning); `parse` checks each key against that declaration, then relates the keys to each other
in one pass. Every problem found in a file is reported as a `ScenarioIssue(key, message)`;
`ScenarioError` carries all of them and formats each as one line: `FILE: KEY: MESSAGE`.
"""

from __future__ import annotations

import math
import os
import stat
import tempfile
import tomllib
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import tomli_w

from core.registry import planner_names
from core.schema import (  # noqa: F401 (the declaration; its names are this module's too)
    BAD,
    BETA_SCALES,
    DEAD_ENDS,
    DEFAULT_ALGORITHM,
    FINALS,
    FORMAT,
    HEURISTICS,
    MAX_ANGLE_DEG,
    MAX_ANTS,
    MAX_BUDGET_S,
    MAX_COORD_M,
    MAX_EXPONENT,
    MAX_ITERATIONS,
    MAX_OBSTACLES,
    MAX_PART_MASS_KG,
    MAX_Q,
    MAX_SEED,
    MAX_THETA,
    MIN_RESOLUTION_M,
    PER_METRE,
    UNITS,
    Checker,
    ScenarioIssue,
    check_table,
    keys_of,
    names_of,
)

# The planner names: those of the registry (core.registry), OMPL's peers among them.
ALGORITHMS = planner_names()
# The planners whose deposit is Eq. 15's, which theta must keep positive.
EQ15_PLANNERS = ("eaco", "esaco", "esaco-fast")

# Resource bounds of more than one key, or of the file, checked before any work starts
# (docs/limits.md gives each with its message; the bounds of single keys are in core.schema).
MAX_FILE_BYTES = 1 << 20  # a scenario file is read up to this many bytes (1 MiB)
MAX_NESTING = 32  # arrays and tables nested in each other, and the parts of a dotted key
MAX_REPORTED = 50  # problems printed, one line each; then one line saying how many more
MAX_CELLS = 20_000_000  # grid lattice points
MAX_ANT_WALKS = 10_000_000  # ants x iterations
# The memory a plan may need, estimated from the grid and the colony (`estimate_memory`); the
# environment variable ESACO_MEMORY_BUDGET (bytes) replaces it on a bigger machine.
MEMORY_BUDGET = 2 * 1024**3
# Measured peak bytes per grid cell (tests/unit/test_limits.py checks the estimate stays above
# what is used): the grid with its move table and connectivity graph, the arm's mask (solved in
# chunks, core.arm.mask.MASK_CHUNK), and the colony: pheromone on 26 moves, the heuristic, one
# byte per ant for its walk, and each thread's walk buffers.
GRID_BYTES_PER_CELL = 1300
ARM_BYTES_PER_CELL = 150
COLONY_BYTES_PER_CELL = 26 * 8 + 8 + 2 * 49
COLONY_BYTES_PER_ANT_CELL = 1

# Significant digits tried first when converting SI back to file units on save: a value a person
# typed comes back as they typed it, and `_to_units` makes load(save(s)) == s exact.
_SAVE_DIGITS = 12

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Box:
    """An axis-aligned box obstacle, in metres."""

    name: str
    min: Vec3
    max: Vec3

    def inflated(self, margin: float) -> tuple[Vec3, Vec3]:
        return (
            tuple(v - margin for v in self.min),  # type: ignore[return-value]
            tuple(v + margin for v in self.max),
        )


@dataclass(frozen=True)
class Workspace:
    """The axis-aligned workspace and its grid, in metres."""

    min: Vec3
    max: Vec3
    resolution: float
    clearance: float
    origin_in_base: Vec3 | None = None


@dataclass(frozen=True)
class Pose:
    """A gripper pose: position in metres; orientation roll-pitch-yaw in radians (optional)."""

    position: Vec3
    orientation_rpy: Vec3 | None = None


_PLANNER = {k.name: k.default for k in keys_of("planner")}  # the declared defaults


@dataclass(frozen=True)
class PlannerConfig:
    """Planner parameters, with the defaults declared in core.schema: the colony's are the
    paper's section 4.1 values."""

    algorithm: str = _PLANNER["algorithm"]
    ants: int = _PLANNER["ants"]
    iterations: int = _PLANNER["iterations"]
    alpha: float = _PLANNER["alpha"]
    beta: float = _PLANNER["beta"]
    rho: float = _PLANNER["rho"]
    q: float = _PLANNER["q"]
    omega: float = _PLANNER["omega"]
    theta: float = _PLANNER["theta"]
    heuristic: str = _PLANNER["heuristic"]
    seed: int = _PLANNER["seed"]
    beta_scale: str = _PLANNER["beta_scale"]
    dead_end: str = _PLANNER["dead_end"]
    # ESACO's final path: "taut" (the corridor's shortest path, corners rounded) or "paper"
    # (shortcuts and the segmented B-spline, as the paper describes; Tables 4 and 5 as published).
    final: str = _PLANNER["final"]
    # Eq. 2: minimise length - clearance_weight * least clearance (0: length alone).
    clearance_weight: float = _PLANNER["clearance_weight"]
    # Anytime: seconds the colony may search (0: its iterations, as the paper); the best verified
    # path when it ends, never longer than the default's first answer (core.anyangle).
    budget_s: float = _PLANNER["budget_s"]


@dataclass(frozen=True)
class ArmConfig:
    preset: str = "paper-6dof"
    urdf: Any = None  # core.arm.urdf.UrdfSpec when [arm] names a URDF (`urdf = "..."`)

    def to_table(self) -> dict:
        """The `[arm]` table that loads back to this: a preset's name, or a URDF arm's keys."""
        if self.urdf is None:
            return {"preset": self.preset}
        from core.arm.urdf import spec_to_table

        return spec_to_table(self.urdf)


@dataclass(frozen=True)
class Part:
    """The part carried across the jaws: size in metres, mass in kilograms."""

    size: float
    mass_kg: float


@dataclass(frozen=True)
class Scenario:
    name: str
    workspace: Workspace
    start: Pose
    goal: Pose
    obstacles: tuple[Box, ...]
    planner: PlannerConfig = PlannerConfig()
    arm: ArmConfig | None = None
    part: Part | None = None
    units: str = "cm"
    source: Path | None = field(default=None, compare=False)
    meshes: tuple = ()  # core.mesh.MeshObstacle: `[[obstacles]] mesh = "..."`

    @property
    def scale(self) -> float:
        """Metres per file unit."""
        return UNITS[self.units]

    def inflated_boxes(self) -> list[tuple[Vec3, Vec3]]:
        """The obstacles inflated by the workspace clearance, as (min, max) pairs in metres."""
        return [b.inflated(self.workspace.clearance) for b in self.obstacles]

    def with_planner(self, **changes: Any) -> Scenario:
        return replace(self, planner=replace(self.planner, **changes))


class ScenarioError(ValueError):
    """One or more problems in a scenario; each formats as `FILE: KEY: MESSAGE`."""

    def __init__(self, source: str | os.PathLike | None, issues: list[ScenarioIssue]):
        self.source = str(source) if source is not None else "<scenario>"
        self.issues = list(issues)
        super().__init__("\n".join(self.lines()))

    def lines(self) -> list[str]:
        out = [f"{self.source}: {i.key}: {i.message}" for i in self.issues[:MAX_REPORTED]]
        if len(self.issues) > MAX_REPORTED:
            more = len(self.issues) - MAX_REPORTED
            out.append(f"{self.source}: (file): {more} more problems not shown")
        return out


def _fmt(v: float) -> str:
    return f"{v:g}"


def _fmt3(v: Vec3) -> str:
    return "(" + ", ".join(_fmt(c) for c in v) + ")"


def _inside(p: Vec3, lo: Vec3, hi: Vec3) -> bool:
    return all(lo[i] < p[i] < hi[i] for i in range(3))


def _good(*values: Any) -> bool:
    return all(v is not BAD and v is not None for v in values)


# --------------------------------------------------------------------------------------------


def parse(data: dict, source: str | os.PathLike | None = None) -> Scenario:
    """Validate a parsed TOML document and build a `Scenario` (SI units).

    Two passes: every key against its declaration (`core.schema`: type, bounds, unknown keys),
    then what relates keys to each other (`_relate`)."""
    c = Checker()
    values = _declared(c, data)
    return _relate(c, values, source)


def _declared(c: Checker, data: dict) -> dict:
    """The first pass: each table's values in file units (a key's default when absent, BAD when
    it had a problem), or None for a table that is absent or not a table."""
    c.unknown(data, names_of(""), "")
    out: dict[str, Any] = check_table(c, data, "", "")
    if out["units"] is BAD:
        out["units"] = "cm"
    c.units, c.per_m = out["units"], PER_METRE[out["units"]]
    for name in ("workspace", "start", "goal", "planner", "part"):
        t = c.table(data, name, names_of(name))
        out[name] = None if t is None else check_table(c, t, name, name)
    obs = data.get("obstacles", [])
    if not isinstance(obs, list) or any(not isinstance(o, dict) for o in obs):
        c.add("obstacles", "must be an array of tables ([[obstacles]])")
        obs = []
    elif len(obs) > MAX_OBSTACLES:
        c.add("obstacles", f"{len(obs):,} boxes; at most {MAX_OBSTACLES:,} are supported")
        obs = []
    items = []
    for i, o in enumerate(obs):
        variant = "mesh" if "mesh" in o else "box"
        at = f"obstacles[{i}]"
        c.unknown(o, names_of("obstacles", variant), at)
        keys = keys_of("obstacles", variant)
        name = c.value(keys[0], o, at)
        if not isinstance(name, str):
            name = f"{variant}-{i + 1}"
        prefix = f"{at} ({name})"
        vals = {k.name: c.value(k, o, prefix) for k in keys[1:]}
        items.append({"variant": variant, "name": name, "prefix": prefix, "values": vals, "raw": o})
    out["obstacles"] = items
    at = c.table(data, "arm", names_of("arm"))
    out["arm"] = None
    if at is not None:
        variant = "urdf" if "urdf" in at else "preset"
        arm = check_table(c, at, "arm", "arm", variant)
        if variant == "urdf":
            g = c.table(at, "arm.gripper", names_of("arm.gripper"), "arm")
            arm["gripper"] = None if g is None else check_table(c, g, "arm.gripper", "arm.gripper")
        else:
            for k in keys_of("arm", "urdf"):
                if k.variant == "urdf" and k.table == "arm" and k.name in at:
                    c.add(k.path, "is a key of a URDF arm: give `urdf` too, or remove it")
            if "gripper" in at:
                c.add("arm.gripper", "is a table of a URDF arm: give `urdf` too, or remove it")
        out["arm"] = {"variant": variant, "values": arm, "raw": at}
    return out


def _relate(c: Checker, v: dict, source) -> Scenario:
    """The second pass: the relations between keys (a box's min below its max, the start and
    goal inside the workspace and outside every obstacle, the grid's size and the memory
    budget, the arm's files), then the `Scenario` in SI units."""
    default_name = Path(source).stem if source is not None else "scenario"
    name = v["name"] if isinstance(v["name"], str) else default_name
    units = v["units"]
    per_m = PER_METRE[units]

    def si(p: Vec3 | None) -> Vec3 | None:
        return None if p is None else (p[0] / per_m, p[1] / per_m, p[2] / per_m)

    def section_ok(prefix: str) -> bool:
        return not any(i.key == prefix or i.key.startswith(prefix + ".") for i in c.issues)

    workspace = None
    w = v["workspace"]
    if w is not None:
        wmin, wmax, res = w["min"], w["max"], w["resolution"]
        if w["clearance"] is None:
            w["clearance"] = res / 2 if _good(res) else 0.0
        if _good(wmin, wmax):
            bad = [a for a, lo, hi in zip("xyz", wmin, wmax) if lo >= hi]
            if bad:
                c.add(
                    "workspace",
                    f"min {_fmt3(wmin)} must be below max {_fmt3(wmax)} on every axis (not on {', '.join(bad)})",
                )
            elif _good(res):
                cells = math.prod(grid_shape(si(wmin), si(wmax), res / per_m))
                if cells < 2:
                    c.add("workspace.resolution", f"{_fmt(res)} is larger than the workspace")
        origin = w["origin_in_base"]
        if _good(wmin, wmax, res, w["clearance"]) and origin is not BAD and section_ok("workspace"):
            workspace = Workspace(
                si(wmin), si(wmax), res / per_m, w["clearance"] / per_m, si(origin)
            )

    boxes, meshes = _obstacles(c, v["obstacles"], source, per_m, si)

    poses: dict[str, Pose | None] = {}
    for key in ("start", "goal"):
        t = v[key]
        poses[key] = None
        if t is None or not _good(t["position"]):
            continue
        p, rpy = t["position"], t["orientation_rpy_deg"]
        p_si = si(p)
        if workspace is not None:
            lo, hi = workspace.min, workspace.max
            if not all(lo[i] - 1e-12 <= p_si[i] <= hi[i] + 1e-12 for i in range(3)):
                c.add(
                    f"{key}.position",
                    f"{_fmt3(p)} is outside the workspace {_fmt3(w['min'])}..{_fmt3(w['max'])}",
                )
                continue
            hit = _touched(p_si, boxes, workspace.clearance)
            if hit is not None:
                b = boxes[hit]
                what = (
                    "inside obstacle"
                    if _inside(p_si, b.min, b.max)
                    else "within the clearance of obstacle"
                )
                c.add(
                    f"{key}.position",
                    f"{_fmt3(p)} is {what} {b.name} (at the clearance counts as touching)",
                )
            else:
                for mo in meshes:
                    from core.mesh import inside_or_within

                    what = inside_or_within(mo, p_si, workspace.clearance)
                    if what is not None:
                        c.add(f"{key}.position", f"{_fmt3(p)} is {what} mesh {mo.name}")
                        break
        rpy_rad = None if not _good(rpy) else tuple(math.radians(a) for a in rpy)
        poses[key] = Pose(p_si, rpy_rad)  # type: ignore[arg-type]

    planner = PlannerConfig()
    pv = v["planner"]
    if pv is not None and _good(*pv.values()):
        planner = PlannerConfig(**pv)
        deposit = (1 - planner.rho) * planner.q - planner.theta**2
        if planner.algorithm in EQ15_PLANNERS and deposit <= 0:
            c.add(
                "planner.theta",
                f"(1 - rho) * q - theta^2 = {deposit:g} <= 0: Eq. 15 would deposit no pheromone",
            )

    arm = None
    if v["arm"] is not None:
        av, raw = v["arm"]["values"], v["arm"]["raw"]
        if v["arm"]["variant"] == "urdf":
            if "preset" in raw:
                c.add("arm", "give either preset or urdf, not both")
            elif section_ok("arm"):
                arm = _urdf_arm(c, raw, source)
        else:
            preset = av["preset"] if isinstance(av["preset"], str) else "paper-6dof"
            arm = ArmConfig(preset=preset)
            if av["preset"] is not BAD:
                _check_arm(c, preset, source)

    part = None
    pt = v["part"]
    if pt is not None and _good(pt["size"], pt["mass_kg"]):
        part = Part(pt["size"] / per_m, pt["mass_kg"])

    if workspace is not None:
        c.issues += bound_issues(workspace, planner, uses_arm(arm))
        if not c.issues and uses_arm(arm):
            c.issues += motion_issues(workspace, arm, source)
    if c.issues:
        raise ScenarioError(source, c.issues)
    if poses["start"] and poses["goal"] and poses["start"].position == poses["goal"].position:
        raise ScenarioError(
            source, [ScenarioIssue("goal.position", "is the same point as the start")]
        )
    return Scenario(
        name=name,
        workspace=workspace,  # type: ignore[arg-type]
        start=poses["start"],  # type: ignore[arg-type]
        goal=poses["goal"],  # type: ignore[arg-type]
        obstacles=tuple(boxes),
        planner=planner,
        arm=arm,
        part=part,
        units=units,
        source=Path(source) if source is not None else None,
        meshes=tuple(meshes),
    )


def _obstacles(c: Checker, items: list[dict], source, per_m: float, si) -> tuple[list, list]:
    """The boxes (min/max or center/size, min below max) and the meshes (loaded and placed:
    core.mesh) of the [[obstacles]] tables, their names unique."""
    boxes: list[Box] = []
    meshes: list = []
    seen: dict[str, int] = {}
    scene_triangles = 0
    for i, item in enumerate(items):
        name, prefix, ov, raw = item["name"], item["prefix"], item["values"], item["raw"]
        if item["variant"] == "mesh":
            if not _good(ov["mesh"], ov["position"], ov["scale"]) or ov["rpy_deg"] is BAD:
                continue
            from core.mesh import MAX_SCENE_TRIANGLES, MeshError, load_mesh, obstacle_from_table

            try:
                mo = obstacle_from_table(raw, name, source, per_m)
            except MeshError as e:
                c.add(f"{prefix}.mesh", str(e))
                continue
            scene_triangles += len(load_mesh(mo.path).faces)
            if scene_triangles > MAX_SCENE_TRIANGLES:
                c.add(
                    f"{prefix}.mesh",
                    f"brings the scenario's meshes to {scene_triangles:,} triangles; at "
                    f"most {MAX_SCENE_TRIANGLES:,} are supported",
                )
                break
            if name in seen:
                c.add(f"{prefix}.name", f"duplicate obstacle name (also obstacles[{seen[name]}])")
            else:
                seen[name] = i
                meshes.append(mo)
            continue
        has_mm = "min" in raw or "max" in raw
        has_cs = "center" in raw or "size" in raw
        if has_mm and has_cs:
            c.add(prefix, "give either min/max or center/size, not both")
            continue
        pair = ("center", "size") if has_cs else ("min", "max")
        for k in pair:
            if k not in raw:
                c.add(f"{prefix}.{k}", "missing; expected [x, y, z]")
        a, b = ov[pair[0]], ov[pair[1]]
        if not _good(a, b):
            continue
        if has_cs:
            if any(s <= 0 for s in b):
                c.add(f"{prefix}.size", f"must be positive on every axis, got {_fmt3(b)}")
                continue
            bmin = tuple(cc - sz / 2 for cc, sz in zip(a, b))
            bmax = tuple(cc + sz / 2 for cc, sz in zip(a, b))
        else:
            bmin, bmax = a, b
            bad = [ax for ax, lo, hi in zip("xyz", bmin, bmax) if lo >= hi]
            if bad:
                c.add(
                    prefix,
                    f"min {_fmt3(bmin)} must be below max {_fmt3(bmax)} on every axis (not on {', '.join(bad)})",
                )
                continue
        if name in seen:
            c.add(f"{prefix}.name", f"duplicate obstacle name (also obstacles[{seen[name]}])")
            continue
        seen[name] = i
        boxes.append(Box(name, si(bmin), si(bmax)))  # type: ignore[arg-type]
    return boxes, meshes


def grid_shape(lo: Vec3, hi: Vec3, resolution: float) -> tuple[int, int, int]:
    """Lattice points per axis of the grid over [lo, hi] (metres), as core.grid.build_grid
    counts them. Inputs within the bounds above give finite, exact counts."""
    return tuple(int(math.floor((h - l) / resolution + 1e-9)) + 1 for l, h in zip(lo, hi))  # type: ignore[return-value]


def uses_arm(arm: ArmConfig | None) -> bool:
    """Does a plan of a scenario with this `[arm]` build the arm's allowed cells?"""
    return (arm.preset if arm is not None else "paper-6dof") != "none"


def memory_budget() -> int:
    """Bytes a plan may need: ESACO_MEMORY_BUDGET if set to a positive integer, else
    MEMORY_BUDGET."""
    env = os.environ.get("ESACO_MEMORY_BUDGET", "")
    return int(env) if env.isdigit() and int(env) > 0 else MEMORY_BUDGET


def estimate_memory(cells: int, ants: int, arm: bool) -> int:
    """Peak bytes of the grid (with the arm's mask when `arm`) and the colony over it."""
    per_cell = GRID_BYTES_PER_CELL + COLONY_BYTES_PER_CELL + COLONY_BYTES_PER_ANT_CELL * ants
    if arm:
        per_cell += ARM_BYTES_PER_CELL
    return cells * per_cell


def _gib(n: float) -> str:
    return f"{n / 1024**3:.1f} GiB"


def bound_issues(
    workspace: Workspace,
    planner: PlannerConfig,
    arm: bool,
    names: dict[str, str] | None = None,
) -> list[ScenarioIssue]:
    """The resource bounds that depend on more than one value: grid cells, ants x iterations,
    and the estimated memory against the budget. `names` renames the keys in the messages (the
    command line's flags for values given there)."""
    n = {"resolution": "workspace.resolution", "ants": "planner.ants"}
    n["iterations"] = "planner.iterations"
    n.update(names or {})
    out: list[ScenarioIssue] = []
    cells = math.prod(grid_shape(workspace.min, workspace.max, workspace.resolution))
    if cells > MAX_CELLS:
        out.append(
            ScenarioIssue(
                n["resolution"], f"gives {cells:,} grid cells; at most {MAX_CELLS:,} are supported"
            )
        )
    walks = planner.ants * planner.iterations
    if walks > MAX_ANT_WALKS:
        out.append(
            ScenarioIssue(
                f"{n['ants']} x {n['iterations']}",
                f"{planner.ants:,} x {planner.iterations:,} = {walks:,} ant walks; "
                f"at most {MAX_ANT_WALKS:,} are supported",
            )
        )
    need, budget = estimate_memory(cells, planner.ants, arm), memory_budget()
    if cells <= MAX_CELLS and need > budget:
        out.append(
            ScenarioIssue(
                n["resolution"],
                f"{cells:,} grid cells with {planner.ants:,} ants need about {_gib(need)}, "
                f"over the {_gib(budget)} budget (a coarser grid, fewer ants, or "
                "ESACO_MEMORY_BUDGET)",
            )
        )
    return out


def motion_issues(workspace: Workspace, arm: ArmConfig | None, source) -> list[ScenarioIssue]:
    """The arm's speed and acceleration limits against the memory budget, before any work: the
    slowest simple motion they allow (core.arm.timing.motion_estimate: the TCP across the
    workspace's diagonal, or a joint through its range), sampled every core.arm.timing.DT,
    must fit the budget the grid is held to (core.arm.timing.max_samples)."""
    from core.arm import timing
    from core.arm.scene import load_arm

    model = load_arm(arm, source)
    key = "arm" if arm is not None and arm.preset == "urdf" else "arm.preset"
    diagonal = math.dist(workspace.min, workspace.max)
    T, what = timing.motion_estimate(model, diagonal)
    n = T / timing.DT
    if n > timing.max_samples():
        need = n * timing.BYTES_PER_SAMPLE
        tcp = what.startswith("max_")
        k = f"{key}.{what}" if tcp and key == "arm" else key
        across = "the TCP across the workspace" if tcp else f"{what} through its range"
        return [
            ScenarioIssue(
                k,
                f"the limits make a motion of {across} take about {T:.3g} s, "
                + (f"{n:,.0f} samples" if n < 1e15 else f"{n:.3g} samples")
                + f" at {timing.DT * 1000:g} ms, about {_gib(need)}, over the "
                f"{_gib(memory_budget())} budget (faster limits, or ESACO_MEMORY_BUDGET)",
            )
        ]
    return []


def _touched(p: Vec3, boxes: list[Box], clearance: float) -> int | None:
    """The first box whose clearance the point touches, by the grid's own rule
    (core.collision.touching: the closed inflated box grown by core.geometry.TOUCH_TOL), so a
    start or goal that validation accepts is one the grid can join."""
    if not boxes:
        return None
    from core.collision import touching

    lo_hi = [b.inflated(clearance) for b in boxes]
    arr = [list(lo) + list(hi) for lo, hi in lo_hi]
    hit = touching([p], arr)[0]
    return None if hit < 0 else int(hit)


def _check_arm(c: Checker, preset: str, source) -> None:
    """`arm.preset` names a shipped preset, "none", or a valid arm file (core.arm.preset)."""
    from core.arm.preset import NONE, ArmPresetError, load_preset

    if preset == NONE:
        return
    try:
        load_preset(preset, relative_to=source)
    except ArmPresetError as e:
        for key, message in e.problems:
            where = "arm.preset" if e.source == "arm.preset" else f"arm.preset ({e.source})"
            c.add(where, f"{key}: {message}")


def _urdf_arm(c: Checker, table: dict, source) -> ArmConfig | None:
    """`[arm] urdf = "..."` with base_link, tip_link and the rest (core.arm.urdf), loaded so
    that a missing link or an unreadable URDF is reported with the scenario."""
    from core.arm.urdf import KEYS, UrdfArmError, load, parse_table

    if "preset" in table:
        c.add("arm", "give either preset or urdf, not both")
        return None
    try:
        spec = parse_table(table, str(source or "<scenario>"), prefix="arm")
        load(spec)
    except UrdfArmError as e:
        for key, message in e.problems:
            if key.startswith("arm."):
                c.add(key, message)
            elif key in KEYS:
                c.add(f"arm.{key}", message)
            else:
                c.add("arm.urdf", f"{e.source}: {key}: {message}")
        return None
    return ArmConfig(preset="urdf", urdf=spec)


def _prescan(text: str) -> str | None:
    """Why the text nests too deep for the TOML parser, or None.

    tomllib recurses once per nested array or inline table (a RecursionError past about a
    thousand) and keeps every prefix of a dotted key (memory quadratic in its length), and has no
    limit of its own; so the brackets and the dots between two separators are counted first,
    outside strings and comments. Written by hand: no TOML library offers a depth limit. A float
    or a date has one dot, so values are not mistaken for dotted keys.
    """
    depth = dots = 0
    line = 1
    i, n = 0, len(text)
    while i < n:
        ch = text[i]
        if ch in "\"'":
            q3 = text.startswith(ch * 3, i)
            end_q = ch * 3 if q3 else ch
            j = i + len(end_q)
            while j < n:
                if ch == '"' and text[j] == "\\":
                    j += 2
                    continue
                if text.startswith(end_q, j):
                    break
                if text[j] == "\n":
                    if not q3:
                        break
                    line += 1
                j += 1
            i = j + len(end_q)
            continue
        if ch == "#":
            j = text.find("\n", i)
            i = n if j < 0 else j
            continue
        if ch in "[{":
            depth += 1
            dots = 0
            if depth > MAX_NESTING:
                return f"line {line}: arrays and tables nested deeper than {MAX_NESTING} levels"
        elif ch in "]}":
            depth -= 1
            dots = 0
        elif ch == ".":
            dots += 1
            if dots > MAX_NESTING:
                return f"line {line}: a dotted key of more than {MAX_NESTING} parts"
        elif ch in "=,\n":
            dots = 0
            if ch == "\n":
                line += 1
        i += 1
    return None


def _too_deep(data: Any) -> bool:
    """Does the parsed document nest deeper than MAX_NESTING? (iterative: no recursion)"""
    stack = [(data, 0)]
    while stack:
        v, d = stack.pop()
        if d > MAX_NESTING:
            return True
        if isinstance(v, dict):
            stack.extend((x, d + 1) for x in v.values())
        elif isinstance(v, list):
            stack.extend((x, d + 1) for x in v)
    return False


def loads(text: str, source: str | os.PathLike | None = None) -> Scenario:
    """Parse scenario text. Raises `ScenarioError` for any problem, syntax included."""
    deep = _prescan(text)
    if deep is not None:
        raise ScenarioError(source, [ScenarioIssue("(syntax)", deep)])
    try:
        data = tomllib.loads(text)
    except (tomllib.TOMLDecodeError, ValueError) as e:  # ValueError: an integer of > 4300 digits
        raise ScenarioError(source, [ScenarioIssue("(syntax)", f"not valid TOML: {e}")]) from None
    if _too_deep(data):
        raise ScenarioError(
            source, [ScenarioIssue("(syntax)", f"nested deeper than {MAX_NESTING} levels")]
        )
    return parse(data, source)


_KINDS = (
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def read_bounded(path: str | os.PathLike) -> bytes:
    """The bytes of a regular file of at most MAX_FILE_BYTES; `ScenarioError` otherwise.

    Opened without blocking (a FIFO with no writer would wait forever), checked to be a regular
    file before anything is read (a device such as /dev/zero never ends), and read no further
    than the bound (a file may grow while it is read)."""
    p = Path(path)

    def fail(message: str) -> ScenarioError:
        return ScenarioError(p, [ScenarioIssue("(file)", message)])

    try:
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise fail("no such file") from None
    except IsADirectoryError:
        raise fail("is a directory, not a scenario file") from None
    except OSError as e:
        raise fail(f"cannot be read: {e.strerror}") from None
    try:
        mode = os.fstat(fd).st_mode
        if stat.S_ISDIR(mode):
            raise fail("is a directory, not a scenario file")
        for test, kind in _KINDS:
            if test(mode):
                raise fail(f"is {kind}, not a regular file")
        if not stat.S_ISREG(mode):
            raise fail("is not a regular file")
        chunks, size = [], 0
        while size <= MAX_FILE_BYTES:
            b = os.read(fd, MAX_FILE_BYTES + 1 - size)
            if not b:
                break
            chunks.append(b)
            size += len(b)
        if size > MAX_FILE_BYTES:
            raise fail(f"is larger than {MAX_FILE_BYTES:,} bytes, the most a scenario may be")
        return b"".join(chunks)
    except OSError as e:
        raise fail(f"cannot be read: {e.strerror}") from None
    finally:
        os.close(fd)


def load(path: str | os.PathLike) -> Scenario:
    """Load and validate a scenario file."""
    p = Path(path)
    raw = read_bounded(p)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ScenarioError(
            p, [ScenarioIssue("(file)", f"is not UTF-8 text (byte {e.start})")]
        ) from None
    return loads(text, p)


def to_dict(s: Scenario) -> dict:
    """The scenario as a TOML-ready document in its own units."""
    per_m = PER_METRE[s.units]

    def num(v: float) -> float | int:
        out = _to_units(v, per_m)
        return int(out) if out.is_integer() and abs(out) < 2**53 else out

    def vec(v: Vec3) -> list:
        return [num(c) for c in v]

    ws = s.workspace
    doc: dict[str, Any] = {"format": FORMAT, "name": s.name, "units": s.units}
    doc["workspace"] = {
        "min": vec(ws.min),
        "max": vec(ws.max),
        "resolution": num(ws.resolution),
        "clearance": num(ws.clearance),
    }
    if ws.origin_in_base is not None:
        doc["workspace"]["origin_in_base"] = vec(ws.origin_in_base)
    for key, pose in (("start", s.start), ("goal", s.goal)):
        doc[key] = {"position": vec(pose.position)}
        if pose.orientation_rpy is not None:
            doc[key]["orientation_rpy_deg"] = [
                float(f"{math.degrees(a):.{_SAVE_DIGITS}g}") for a in pose.orientation_rpy
            ]
    doc["obstacles"] = [{"name": b.name, "min": vec(b.min), "max": vec(b.max)} for b in s.obstacles]
    for mo in s.meshes:
        doc["obstacles"].append(
            {
                "name": mo.name,
                "mesh": mo.file,
                "position": vec(mo.position),
                "rpy_deg": [float(f"{math.degrees(a):.{_SAVE_DIGITS}g}") for a in mo.rpy],
                "scale": [num(v) for v in mo.scale],
            }
        )
    doc["planner"] = {f.name: getattr(s.planner, f.name) for f in fields(PlannerConfig)}
    if s.arm is not None:
        doc["arm"] = s.arm.to_table()
    if s.part is not None:
        doc["part"] = {"size": num(s.part.size), "mass_kg": s.part.mass_kg}
    return doc


def _to_units(x: float, per_m: float) -> float:
    """The shortest value in file units that loads back to exactly `x` metres."""
    y = x * per_m
    for digits in range(_SAVE_DIGITS, 18):
        c = float(f"{y:.{digits}g}")
        if c / per_m == x:
            return c
    for c in (y, math.nextafter(y, math.inf), math.nextafter(y, -math.inf)):
        if c / per_m == x:
            return c
    return y


def dumps(s: Scenario) -> str:
    return tomli_w.dumps(to_dict(s))


def _plain(item: Any) -> Any:
    """A tomlkit item as plain Python data."""
    return item.unwrap() if hasattr(item, "unwrap") else item


def _merge(doc: Any, new: dict) -> None:
    """Write `new` into the tomlkit container `doc` in place. Values that did not change are left
    exactly as written, with their comments; tables and arrays of tables are merged item by item;
    keys that are gone are removed."""
    import tomlkit.items as ti

    for key in [k for k in doc if k not in new]:
        del doc[key]
    for key, value in new.items():
        old = doc.get(key)
        if isinstance(value, dict) and isinstance(old, (ti.Table, ti.InlineTable)):
            _merge(old, value)
        elif (
            isinstance(value, list)
            and isinstance(old, ti.AoT)
            and len(old) == len(value)
            and all(isinstance(v, dict) for v in value)
        ):
            for table, v in zip(old, value):
                _merge(table, v)
        elif old is None or _plain(old) != value:
            doc[key] = value


def dumps_over(s: Scenario, previous: str) -> str:
    """The scenario as TOML written over an earlier text of the same file, so that its comments
    and layout survive wherever the values did not change (tomlkit); plain `dumps` when the
    earlier text is not TOML."""
    import tomlkit

    try:
        doc = tomlkit.parse(previous)
    except Exception:  # not TOML (any tomlkit parse error): nothing to keep
        return dumps(s)
    _merge(doc, to_dict(s))
    return tomlkit.dumps(doc)


def save(s: Scenario, path: str | os.PathLike) -> Path:
    """Write the scenario atomically: a temporary file in the same folder, fsync, rename.

    When the file exists, its comments and layout are kept wherever the values did not change.
    """
    p = Path(path)
    if s.meshes:  # mesh files are named relative to the scenario's folder (core.mesh)
        from core.mesh import relocated

        s = replace(s, meshes=relocated(s.meshes, p.parent))
    try:
        text = dumps_over(s, p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError):
        text = dumps(s)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return p
