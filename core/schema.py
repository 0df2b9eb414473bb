"""The scenario format, declared once (docs/scenario-format.md is generated from it).

`KEYS` lists every key a scenario file may hold: its type, default, bounds and meaning. From it
come the per-key checks of `core.scenario.parse` (`check`), the terminal app's editor fields
(`esaco_tui.data.document`), the key tables of docs/scenario-format.md and docs/limits.md
(`markdown_keys`, `markdown_limits`) and the JSON Schema that editors read
(`json_schema`, committed as docs/esaco-scenario.schema.json). `scripts/scenario_schema.py`
writes the generated files; `tests/unit/test_schema.py` checks that the committed ones match.

Written as one table of our own rather than with pydantic or msgspec: msgspec stops at the first
error (a scenario reports every problem, up to `MAX_REPORTED`), and pydantic, which collects
them, words each in its own way ("Input should be a valid number") and states a bound as a fixed
number, while ours move with the file's `units` (±1000 m is ±100000 cm) and say what they are in
the file's terms; both would need a custom validator on nearly every key. The checks below are
one small function per kind of value.

Only per-key checks are here; what relates keys to each other (min below max, the start inside
the workspace and outside every obstacle, the grid's size, the memory budget) is one pass after
these, in `core.scenario`.
"""

from __future__ import annotations

import math
import reprlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

FORMAT = "esaco-scenario/1"
UNITS = {"cm": 0.01, "mm": 0.001, "m": 1.0}
# File units per metre: loading divides by these (a correctly rounded division).
PER_METRE = {"cm": 100.0, "mm": 1000.0, "m": 1.0}
HEURISTICS = ("goal", "paper")
DEAD_ENDS = ("backtrack", "die")
FINALS = ("taut", "paper")  # ESACO's final path (docs/algorithm.md, "The final path")
# How beta follows the grid spacing (core.planners.effective_beta, docs/algorithm.md "Beta and
# the grid spacing"): "grid" strengthens the goal heuristic below the paper's 1 cm spacing so an
# ant prefers a goal-ward neighbour as much as on the paper's grid; "none" keeps beta as written.
BETA_SCALES = ("grid", "none")

# Resource bounds of single keys, checked before any work starts (docs/limits.md).
MAX_OBSTACLES = 1000
MAX_ANTS = 10_000
MAX_ITERATIONS = 100_000
MAX_SEED = 2**63 - 1  # seeds are 0..2^63-1 (a numpy/numba int64)
MAX_BUDGET_S = 3600.0  # [planner] budget_s: an hour at most
MAX_COORD_M = 1000.0  # |any coordinate|, the clearance and the part's size, in metres
MAX_PART_MASS_KG = 1e4  # the part's mass (the paper arm carries 3 kg; the energy stays finite)
MIN_RESOLUTION_M = 1e-5  # the grid spacing, in metres (0.001 cm)
MAX_EXPONENT = 10.0  # alpha and beta (tau^alpha, eta^beta stay finite)
MAX_Q = 1e6
MAX_THETA = 1e3
MAX_ANGLE_DEG = 3600.0  # an orientation's roll, pitch, yaw (ten turns: any typed angle)
MAX_JOINTS = 7  # a URDF chain's joints (core.arm.urdf.MAX_JOINTS)

# The planner a scenario without `[planner] algorithm` gets (docs/algorithm.md, "Any-angle
# planners and the default"): at the exact optimum at a fraction of the colony's time.
DEFAULT_ALGORITHM = "esaco-fast"
REQUIRED = object()  # a key's default when the file must give it
BAD = object()  # the value of a key that had a problem (its issue is recorded)


@dataclass(frozen=True)
class ScenarioIssue:
    key: str
    message: str


@dataclass(frozen=True)
class Key:
    """One key of the format. `path` is dotted from the top; `obstacles[].K` for a key of every
    `[[obstacles]]` table. Bounds of `length` keys are in metres, checked in the file's units."""

    path: str
    kind: str  # const string choice number integer vec3 angles numbers strings scale
    doc: str
    default: Any = None  # REQUIRED, a value, or None (optional, absent means "not given")
    default_doc: str = ""  # how the docs state the default when it is not a plain value
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    length: bool = False
    choices: tuple[str, ...] | Callable[[], tuple[str, ...]] = ()
    count: tuple[int, int] = (3, 3)  # `numbers`: how many, least and most
    unit: str = ""  # `range` wording: the unit said after the bound
    range_wording: bool = False  # "must be a number from LO to HI" (the arm's keys)
    variant: str = ""  # obstacles: "box" or "mesh"; arm: "preset" or "urdf"
    label: str = ""  # the editor's label
    editor: bool = True  # a field of the app's editor (obstacle keys: its box editor)

    @property
    def table(self) -> str:
        return self.path.rpartition(".")[0].replace("[]", "")

    @property
    def name(self) -> str:
        return self.path.rpartition(".")[2]

    def options(self) -> tuple[str, ...]:
        return self.choices() if callable(self.choices) else self.choices


@dataclass(frozen=True)
class Table:
    """A table of the format: `[name]`, or `[[name]]` when `array`."""

    path: str
    doc: str
    required: bool = False
    array: bool = False
    max_items: int | None = None


def _algorithms() -> tuple[str, ...]:
    from core.registry import planner_names  # the registry: new planners appear here

    return planner_names()


_L = "lengths in `units`"
TABLES: tuple[Table, ...] = (
    Table("workspace", "the axis-aligned workspace and its grid", required=True),
    Table("start", "the gripper's start", required=True),
    Table("goal", "the gripper's goal", required=True),
    Table(
        "obstacles",
        "boxes (`min`/`max` or `center`/`size`) or meshes (`mesh`)",
        array=True,
        max_items=MAX_OBSTACLES,
    ),
    Table("planner", "the planner and its parameters; the defaults are the paper's section 4.1"),
    Table("arm", "the arm: a preset, or a URDF (`urdf` and its keys); default the paper's arm"),
    Table("arm.gripper", "the project's gripper on a URDF arm's bare flange (metres, kg)"),
    Table("part", "the part being carried (adds the grasp check)"),
)

KEYS: tuple[Key, ...] = (
    Key("format", "const", f'`"{FORMAT}"`', REQUIRED, editor=False),
    Key("name", "string", "shown in tables and recordings", None, "the file's name", label="name"),
    Key("units", "choice", "the unit of every length in the file", "cm", choices=tuple(UNITS),
        label="units"),
    # workspace
    Key("workspace.min", "vec3", "the workspace's lower corner", REQUIRED, label="workspace min"),
    Key("workspace.max", "vec3", "the workspace's upper corner (above `min` on every axis)",
        REQUIRED, label="workspace max"),
    Key("workspace.resolution", "number", "the grid spacing", REQUIRED, lo=MIN_RESOLUTION_M,
        hi=MAX_COORD_M, length=True, label="resolution"),
    Key("workspace.clearance", "number",
        "every obstacle is inflated by this; touching counts as a collision", None,
        "half the resolution", lo=0.0, hi=MAX_COORD_M, length=True, label="clearance"),
    Key("workspace.origin_in_base", "vec3",
        "the workspace origin in the arm's base frame ([arm.md](arm.md), \"Placement\")", None,
        "[20, -15, 0] cm", label="origin in base"),
    # start, goal
    Key("start.position", "vec3", "the gripper's start", REQUIRED, label="start"),
    Key("start.orientation_rpy_deg", "angles",
        "roll, pitch, yaw of the gripper at the start; interpolated by slerp along the path",
        None, "[180, 0, 90] (pointing down)", label="start rpy/deg"),
    Key("goal.position", "vec3", "the gripper's goal", REQUIRED, label="goal"),
    Key("goal.orientation_rpy_deg", "angles", "roll, pitch, yaw of the gripper at the goal",
        None, "[180, 0, 90] (pointing down)", label="goal rpy/deg"),
    # obstacles: boxes
    Key("obstacles[].name", "string", "the obstacle's name, unique in the file", None, "`box-N`",
        variant="box", label="box name"),
    Key("obstacles[].min", "vec3", "a box's lower corner (with `max`)", variant="box",
        label="box min"),
    Key("obstacles[].max", "vec3", "a box's upper corner (above `min` on every axis)",
        variant="box", label="box max"),
    Key("obstacles[].center", "vec3", "a box's centre (with `size`, instead of `min`/`max`)",
        variant="box", label="box min", editor=False),
    Key("obstacles[].size", "vec3", "a box's size (positive on every axis)", variant="box",
        label="box max", editor=False),
    # obstacles: meshes
    Key("obstacles[].name", "string", "the obstacle's name, unique in the file", None,
        "`mesh-N`", variant="mesh", label="mesh name"),
    Key("obstacles[].mesh", "string",
        "a closed STL, OBJ or PLY mesh, relative to the scenario ([cells.md](cells.md))",
        REQUIRED, variant="mesh", label="mesh file"),
    Key("obstacles[].position", "vec3", "where the mesh's origin is placed", REQUIRED,
        variant="mesh", label="mesh position"),
    Key("obstacles[].rpy_deg", "angles", "the mesh's roll, pitch, yaw", None, "[0, 0, 0]",
        variant="mesh", label="mesh rpy/deg"),
    Key("obstacles[].scale", "scale", "the mesh's size in `units` per mesh unit", 1.0,
        variant="mesh", label="mesh scale"),
    # planner
    Key("planner.algorithm", "choice", "the planner (`core.registry`)", DEFAULT_ALGORITHM,
        choices=_algorithms, label="algorithm"),
    Key("planner.ants", "integer", "the colony's m", 30, lo=1, hi=MAX_ANTS, label="ants m"),
    Key("planner.iterations", "integer", "the colony's N", 50, lo=1, hi=MAX_ITERATIONS,
        label="iterations N"),
    Key("planner.alpha", "number", "the pheromone exponent (Eq. 11)", 1.0, lo=0.0,
        hi=MAX_EXPONENT, label="alpha"),
    Key("planner.beta", "number", "the heuristic exponent (Eq. 11)", 3.0, lo=0.0,
        hi=MAX_EXPONENT, label="beta"),
    Key("planner.rho", "number", "evaporation (Eq. 12)", 0.3, lo=0.0, hi=1.0, lo_open=True,
        hi_open=True, label="rho"),
    Key("planner.q", "number", "the deposit Q (Eq. 13)", 100.0, lo=0.0, hi=MAX_Q, lo_open=True,
        label="Q"),
    Key("planner.omega", "number", "EACO's transition threshold (Eq. 14)", 0.3, lo=0.0, hi=1.0,
        label="omega"),
    Key("planner.theta", "number",
        "EACO's attenuation (Eq. 15; (1 - rho) Q - theta^2 must stay above 0)", 6.0, lo=0.0,
        hi=MAX_THETA, label="theta"),
    Key("planner.heuristic", "choice",
        "η = 1/d to the goal, or the paper's literal 1/d_ij ([algorithm.md](algorithm.md))",
        "goal", choices=HEURISTICS, label="heuristic"),
    Key("planner.seed", "integer", "the same seed gives the same path, bit for bit", 1, lo=0,
        hi=MAX_SEED, label="seed"),
    Key("planner.beta_scale", "choice",
        "β times 1 cm / spacing below a 1 cm grid, or the paper's β at every spacing", "grid",
        choices=BETA_SCALES, label="beta scale"),
    Key("planner.dead_end", "choice", "what an ant with no allowed move does", "backtrack",
        choices=DEAD_ENDS, label="dead end"),
    Key("planner.final", "choice",
        "ESACO's final path: the best corridors' shortest path, corners rounded; or the paper's "
        "shortcuts and B-spline", "taut", choices=FINALS, label="final path"),
    Key("planner.clearance_weight", "number", "Eq. 2: trade length for clearance", 0.0, lo=0.0,
        label="clearance weight"),
    Key("planner.budget_s", "number",
        "seconds the colony may search (0: its iterations, as the paper)", 0.0, lo=0.0,
        hi=MAX_BUDGET_S, label="budget/s"),
    # arm: a preset
    Key("arm.preset", "string",
        "a shipped arm (`core/arms/`), a path to your own arm file, or `\"none\"` (plan for the "
        "gripper point alone)", None, '`"paper-6dof"`', variant="preset", label="arm preset"),
    # arm: a URDF (core.arm.urdf.parse_table builds the arm from these)
    Key("arm.urdf", "string",
        "an arm from its URDF instead of a preset (relative to the scenario; `package://` URIs "
        "resolve through `package_dirs`)", None, variant="urdf", label="URDF file"),
    Key("arm.base_link", "string", "the chain's first link (with `urdf`)", None, variant="urdf",
        label="base link"),
    Key("arm.tip_link", "string", "the chain's last link (with `urdf`)", None, variant="urdf",
        label="tip link"),
    Key("arm.tcp_xyz", "numbers", "the tool point in `tip_link`'s frame, in metres", None,
        "[0, 0, 0]", lo=-10.0, hi=10.0, variant="urdf", label="TCP xyz/m"),
    Key("arm.tcp_rpy_deg", "numbers", "the tool frame's roll, pitch, yaw in `tip_link`'s frame",
        None, "[0, 0, 0]", lo=-3600.0, hi=3600.0, variant="urdf", label="TCP rpy/deg"),
    Key("arm.home_deg", "numbers", "the arm's home, one angle per joint", None,
        "the middle of each joint's range", lo=-3600.0, hi=3600.0, count=(1, MAX_JOINTS),
        variant="urdf", label="home/deg"),
    Key("arm.max_accel_deg_s2", "numbers", "each joint's acceleration limit", None,
        "4 x the URDF's speed limit", lo=1.0, hi=1e6, count=(1, MAX_JOINTS), variant="urdf",
        label="max accel/deg/s²"),
    Key("arm.speed_scale", "number", "the URDF's velocity limits times this", 1.0, lo=1e-2,
        hi=10.0, range_wording=True, variant="urdf", label="speed scale"),
    Key("arm.max_tcp_speed_m_s", "number", "the tool point's speed limit, m/s", 1.0, lo=1e-3,
        hi=10.0, range_wording=True, variant="urdf", label="max TCP speed/m/s"),
    Key("arm.max_tcp_accel_m_s2", "number", "the tool point's acceleration limit, m/s²", 5.0,
        lo=1e-2, hi=1000.0, range_wording=True, variant="urdf", label="max TCP accel/m/s²"),
    Key("arm.max_energy_j", "number", "E_max, the energy a motion may take, J", 1000.0, lo=1e-3,
        hi=1e9, range_wording=True, variant="urdf", label="max energy/J"),
    Key("arm.max_load_kg", "number", "the load the arm may carry, kg", 3.0, lo=1e-3, hi=1e4,
        range_wording=True, variant="urdf", label="max load/kg"),
    Key("arm.package_dirs", "strings", "folders that `package://NAME/` URIs resolve in", None,
        "[]", variant="urdf", label="package dirs"),
    Key("arm.gripper.length", "number", "flange to tool point", REQUIRED, lo=1e-4, hi=2.0,
        unit="m", range_wording=True, variant="urdf", label="gripper length/m"),
    Key("arm.gripper.finger_length", "number", "the finger rod (below `length`)", REQUIRED,
        lo=1e-4, hi=2.0, unit="m", range_wording=True, variant="urdf",
        label="finger length/m"),
    Key("arm.gripper.finger_radius", "number", "the finger rod's radius (below half its length)",
        REQUIRED, lo=1e-5, hi=0.5, unit="m", range_wording=True, variant="urdf",
        label="finger radius/m"),
    Key("arm.gripper.body_size", "numbers", "the gripper body's two sides", REQUIRED, lo=1e-4,
        hi=2.0, count=(2, 2), unit="m", variant="urdf", label="gripper body/m"),
    Key("arm.gripper.mass_kg", "number", "the gripper's mass", REQUIRED, lo=1e-3, hi=100.0,
        unit="kg", range_wording=True, variant="urdf", label="gripper mass/kg"),
    # part
    Key("part.size", "number", "across the gripper jaws", REQUIRED, lo=0.0, hi=MAX_COORD_M,
        lo_open=True, length=True, label="part size"),
    Key("part.mass_kg", "number", "the part's mass", REQUIRED, lo=0.0, hi=MAX_PART_MASS_KG,
        lo_open=True, label="part mass/kg"),
)  # fmt: skip

BY_PATH: dict[str, Key] = {}
for _k in KEYS:
    BY_PATH.setdefault(_k.path, _k)
TABLE_OF: dict[str, Table] = {t.path: t for t in TABLES}


def keys_of(table: str, variant: str | None = None) -> tuple[Key, ...]:
    """The keys of one table ("" for the top level), of one variant when given."""
    return tuple(
        k for k in KEYS if k.table == table and (variant is None or k.variant in ("", variant))
    )


def names_of(table: str, variant: str | None = None) -> set[str]:
    """The key names a table allows (its sub-tables included)."""
    out = {k.name for k in keys_of(table, variant)}
    prefix = f"{table}." if table else ""
    out |= {
        t.path[len(prefix) :]
        for t in TABLES
        if t.path.startswith(prefix) and "." not in t.path[len(prefix) :]
    }
    return out


# --------------------------------------------------------------------------------------------
# How values are worded in messages.

_REPR = reprlib.Repr()  # keyword arguments only from Python 3.12
_REPR.maxlevel, _REPR.maxlist, _REPR.maxdict = 2, 4, 3
_REPR.maxstring = _REPR.maxother = _REPR.maxlong = 30


def short(v: Any) -> str:
    s = _REPR.repr(v)  # bounded work and text, whatever the size or depth of v
    return s if len(s) <= 40 else s[:37] + "..."


def kind_of(v: Any) -> str:
    names = {
        bool: "a boolean",
        int: "an integer",
        float: "a number",
        str: "a string",
        list: "an array",
        dict: "a table",
    }
    return f"{names.get(type(v), type(v).__name__)} {short(v)}"


def fmt(v: float) -> str:
    return f"{v:g}"


def as_float(v: int | float) -> float:
    """A TOML number as a float; an integer too large for one becomes inf (rejected as such)."""
    try:
        return float(v)
    except OverflowError:
        return math.inf if v > 0 else -math.inf


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def join(prefix: str, key: str) -> str:
    return f"{prefix}.{key}" if prefix else key


# --------------------------------------------------------------------------------------------
# The per-key checks.


class Checker:
    """Checks values against their `Key`, recording one `ScenarioIssue` per problem."""

    def __init__(self, units: str = "cm") -> None:
        self.issues: list[ScenarioIssue] = []
        self.units = units
        self.per_m = PER_METRE[units]

    def add(self, key: str, message: str) -> None:
        self.issues.append(ScenarioIssue(key, message))

    def bounds(self, k: Key) -> tuple[float | None, float | None]:
        """A key's bounds in the file's units."""
        if not k.length:
            return k.lo, k.hi
        return (None if k.lo is None else k.lo * self.per_m), (
            None if k.hi is None else k.hi * self.per_m
        )

    def coord_limit(self) -> float:
        return MAX_COORD_M * self.per_m

    def unknown(self, data: dict, allowed: set[str], prefix: str) -> None:
        for name in data:
            if name not in allowed:
                hint = f"; known keys: {', '.join(sorted(allowed))}" if allowed else ""
                self.add(join(prefix, name), "unknown key" + hint)

    def table(self, data: dict, path: str, allowed: set[str], prefix: str = "") -> dict | None:
        """The sub-table `path` of `data` with its unknown keys reported, or None."""
        name = path.rpartition(".")[2]
        full = join(prefix, name)
        if name not in data:
            if TABLE_OF[path].required:
                self.add(full, "missing table")
            return None
        value = data[name]
        if not isinstance(value, dict):
            self.add(full, f"must be a table, got {kind_of(value)}")
            return None
        self.unknown(value, allowed, full)
        return value

    def value(self, k: Key, data: dict, prefix: str) -> Any:
        """The value of `k` in `data` converted (numbers as floats or ints, vectors as tuples),
        its default when absent, or BAD after recording the problem."""
        full = join(prefix, k.name)
        if k.name not in data:
            if k.default is REQUIRED:
                if k.kind == "vec3":
                    self.add(full, "missing; expected [x, y, z]")
                elif k.kind == "const":
                    self.add(full, f'missing; expected "{FORMAT}"')
                elif k.range_wording:
                    self.add(full, self._range(k, None))
                elif k.kind == "numbers":
                    self.add(full, self._numbers_wording(k, None))
                else:
                    self.add(full, "missing")
                return BAD
            return k.default
        check = getattr(self, "_" + k.kind)
        out = check(k, data[k.name])
        if isinstance(out, str):  # a problem
            self.add(full, out)
            return BAD
        return out[0]

    # Each returns (value,) or the problem's message.

    def _const(self, k: Key, v: Any):
        return (v,) if v == FORMAT else f'must be "{FORMAT}", got {short(v)}'

    def _string(self, k: Key, v: Any):
        if not isinstance(v, str) or not v.strip():
            return f"must be a non-empty string, got {kind_of(v)}"
        return (v,)

    def _choice(self, k: Key, v: Any):
        if not isinstance(v, str):
            return f"must be a string, got {kind_of(v)}"
        options = k.options()
        if v not in options:
            return f"must be one of {', '.join(options)}; got {v!r}"
        return (v,)

    def _range(self, k: Key, v: Any) -> str:
        unit = f" {k.unit}" if k.unit else ""
        return f"must be a number from {k.lo:g} to {k.hi:g}{unit}, got {v!r}"

    def _number(self, k: Key, v: Any):
        if k.range_wording:
            if not _is_num(v) or not k.lo <= v <= k.hi:  # type: ignore[operator]
                return self._range(k, v)
            return (float(v),)
        if not _is_num(v):
            return f"must be a number, got {kind_of(v)}"
        v = as_float(v)
        if not math.isfinite(v):
            return f"must be finite, got {v}"
        lo, hi = self.bounds(k)
        if lo is not None and (v < lo or (k.lo_open and v == lo)):
            return f"must be {'>' if k.lo_open else '>='} {fmt(lo)}, got {fmt(v)}"
        if hi is not None and (v > hi or (k.hi_open and v == hi)):
            return f"must be {'<' if k.hi_open else '<='} {fmt(hi)}, got {fmt(v)}"
        return (v,)

    def _integer(self, k: Key, v: Any):
        if isinstance(v, bool) or not isinstance(v, int):
            return f"must be an integer, got {kind_of(v)}"
        if k.lo is not None and v < k.lo:
            return f"must be >= {k.lo}, got {short(v)}"
        if k.hi is not None and v > k.hi:
            return f"must be <= {k.hi:,}, got {short(v)}"
        return (v,)

    def _vec3(self, k: Key, v: Any, limit: float | None = None, unit: str | None = None):
        if not isinstance(v, list) or len(v) != 3 or not all(_is_num(c) for c in v):
            return f"must be three numbers [x, y, z], got {short(v)}"
        f = tuple(as_float(c) for c in v)
        if not all(math.isfinite(c) for c in f):
            return f"must be finite, got {short(v)}"
        limit = self.coord_limit() if limit is None else limit
        if any(abs(c) > limit for c in f):
            return f"must lie within ±{limit:g} {unit or self.units}, got {short(v)}"
        return (f,)

    def _angles(self, k: Key, v: Any):
        return self._vec3(k, v, MAX_ANGLE_DEG, "degrees")

    def _numbers_wording(self, k: Key, v: Any) -> str:
        n0, n1 = k.count
        what = "two numbers" if n0 == 2 else f"{n0} numbers"  # the arm loader's words
        if n0 != n1:
            what = f"{n0} to {n1} numbers"
        unit = f" {k.unit}" if k.unit else ""
        if k.lo == -k.hi:  # type: ignore[operator]
            return f"must be {what} within ±{k.hi:g}{unit}, got {_repr80(v)}"
        return f"must be {what} from {k.lo:g} to {k.hi:g}{unit}, got {_repr80(v)}"

    def _numbers(self, k: Key, v: Any):
        n0, n1 = k.count
        if (
            not isinstance(v, list)
            or not n0 <= len(v) <= n1
            or not all(_is_num(x) and math.isfinite(x) and k.lo <= x <= k.hi for x in v)  # type: ignore[operator]
        ):
            return self._numbers_wording(k, v)
        return (tuple(float(x) for x in v),)

    def _strings(self, k: Key, v: Any):
        if not isinstance(v, list) or not all(isinstance(d, str) for d in v):
            return "must be a list of folder paths"
        return (tuple(v),)

    def _scale(self, k: Key, v: Any):
        if isinstance(v, list):
            ok = len(v) == 3 and all(_is_num(x) and math.isfinite(x) and x != 0 for x in v)
        else:
            ok = _is_num(v) and math.isfinite(v) and v > 0
        if not ok:
            return f"must be a number > 0 or three non-zero numbers, got {short(v)}"
        return (v,)


def _repr80(v: Any) -> str:
    r = repr(v)
    return r if len(r) <= 80 else r[:77] + "..."


def check_table(c: Checker, data: dict, table: str, prefix: str, variant: str | None = None):
    """Every key of `table` (one variant's) checked in `data`: name -> value, default or BAD."""
    return {k.name: c.value(k, data, prefix) for k in keys_of(table, variant)}


# --------------------------------------------------------------------------------------------
# What is derived: the docs' tables and the JSON Schema.


def type_doc(k: Key, units: str = "cm") -> str:
    """A key's type and bounds as the docs state them."""
    c = Checker(units)
    lo, hi = c.bounds(k)
    u = " `units`" if k.length else (f" {k.unit}" if k.unit else "")

    def bound() -> str:
        parts = []
        if lo is not None:
            parts.append(f"{'>' if k.lo_open else '>='} {_num_doc(lo)}")
        if hi is not None:
            parts.append(f"{'<' if k.hi_open else '<='} {_num_doc(hi)}")
        return " and ".join(parts)

    if k.kind == "const":
        return "string"
    if k.kind == "string":
        return "string"
    if k.kind == "choice":
        return " \\| ".join(f'`"{o}"`' for o in k.options())
    if k.kind == "integer":
        return f"integer {_num_doc(lo)}..{_num_doc(hi)}"
    if k.kind == "number":
        b = bound()
        return f"number {b}{u}" if b else "number"
    if k.kind == "vec3":
        return f"3 numbers within ±{_num_doc(MAX_COORD_M)} m"
    if k.kind == "angles":
        return f"3 angles within ±{_num_doc(MAX_ANGLE_DEG)}"
    if k.kind == "numbers":
        n0, n1 = k.count
        n = str(n0) if n0 == n1 else f"{n0} to {n1}"
        b = (
            f"within ±{_num_doc(k.hi)}"
            if k.lo == -k.hi
            else f"each {_num_doc(k.lo)} to {_num_doc(k.hi)}"
        )  # type: ignore[operator]
        return f"{n} numbers {b}{u}"
    if k.kind == "strings":
        return "array of strings"
    if k.kind == "scale":
        return "number > 0, or 3 non-zero numbers"
    raise ValueError(k.kind)


def _num_doc(v: float | None) -> str:
    if v is None:
        return ""
    if float(v).is_integer() and abs(v) >= 1000:
        return f"{int(v):,}"
    return f"{v:g}"


def default_doc(k: Key) -> str:
    if k.default is REQUIRED:
        return "required"
    if k.default_doc:
        return k.default_doc
    if k.default is None:
        return "none"
    if isinstance(k.default, str):
        return f'`"{k.default}"`'
    return _num_doc(k.default)


def _doc_key(path: str) -> str:
    return path.replace("obstacles[].", "obstacles.")


def markdown_keys() -> str:
    """The key table of docs/scenario-format.md."""
    rows = ["| key | type | default | meaning |", "|---|---|---|---|"]
    done: set[str] = set()
    for k in KEYS:
        key = f"`{_doc_key(k.path)}`"
        if k.variant and k.table == "obstacles":
            key += f" ({k.variant})"
        if (k.path, k.variant) in done:
            continue
        done.add((k.path, k.variant))  # type: ignore[arg-type]
        for t in TABLES:  # a table's own row before its first key
            if t.path == k.table and t.path not in done:
                done.add(t.path)
                kind = "array of tables" if t.array else "table"
                req = "required" if t.required else "optional"
                most = f", at most {t.max_items:,}" if t.max_items else ""
                rows.append(f"| `[{'[' if t.array else ''}{t.path}{']' if t.array else ''}]` "
                            f"| {kind}{most} | {req} | {t.doc} |")  # fmt: skip
        rows.append(f"| {key} | {type_doc(k)} | {default_doc(k)} | {k.doc} |")
    return "\n".join(rows) + "\n"


def example_issues(k: Key) -> list[ScenarioIssue]:
    """The messages of values just beyond the key's bounds (for docs/limits.md), made by the
    check itself so that the docs quote it exactly."""
    c = Checker("cm")
    if k.kind == "vec3":
        bads: list[Any] = [[0, 0, c.coord_limit() * 2]]
    elif k.kind == "angles":
        bads = [[0, 0, MAX_ANGLE_DEG * 2]]
    elif k.kind == "numbers":
        bads = [[k.hi * 2] * k.count[0]]  # type: ignore[operator]
    elif k.kind in ("number", "integer") and k.hi is not None:
        lo, hi = c.bounds(k)
        if k.kind == "integer":
            bads = [hi + 1, lo - 1]  # type: ignore[operator]
        else:
            below = lo if k.lo_open else (lo / 2 if lo > 0 else lo - 1)  # type: ignore[operator]
            bads = [hi * 2, below]  # type: ignore[operator]
            bads = [float(b) for b in bads]
    else:
        return []
    for bad in bads:
        c.value(k, {k.name: bad}, _doc_key(k.table))
    return c.issues


def markdown_limits() -> str:
    """The per-key rows of docs/limits.md: every bounded key, its bound, its message."""
    rows = [
        "| key | bound | message for a value beyond it (after `esaco: FILE: KEY: `) |",
        "|---|---|---|",
    ]
    groups: dict[tuple[str, str], list[str]] = {}
    for k in KEYS:
        issues = example_issues(k)
        if not issues:
            continue
        message = " / ".join(f"`{i.message}`" for i in issues)
        key = f"`{_doc_key(k.path)}`"
        keys = groups.setdefault((type_doc(k), message), [])
        if key not in keys:
            keys.append(key)
    for (bound, message), keys in groups.items():
        rows.append(f"| {', '.join(keys)} | {bound} | {message} |")
    return "\n".join(rows) + "\n"


def _json_value(k: Key, units: str | None) -> dict:
    """One key's JSON Schema; with `units`, only the bounds that depend on them (or {})."""
    c = Checker(units or "cm")
    if units is not None:
        if k.kind == "vec3":
            return {"items": {"minimum": -c.coord_limit(), "maximum": c.coord_limit()}}
        if k.kind == "number" and k.length:
            lo, hi = c.bounds(k)
            d = {}
            if lo is not None:
                d["exclusiveMinimum" if k.lo_open else "minimum"] = lo
            if hi is not None:
                d["exclusiveMaximum" if k.hi_open else "maximum"] = hi
            return d
        return {}
    d: dict[str, Any] = {"description": k.doc.replace("`", "")}
    if k.default not in (None, REQUIRED):
        d["default"] = k.default
    if k.kind == "const":
        d["const"] = FORMAT
    elif k.kind == "string":
        d.update(type="string", pattern=r"\S")
    elif k.kind == "choice":
        d.update(type="string", enum=list(k.options()))
    elif k.kind in ("number", "integer"):
        d["type"] = k.kind
        if not k.length:
            if k.lo is not None:
                d["exclusiveMinimum" if k.lo_open else "minimum"] = k.lo
            if k.hi is not None:
                d["exclusiveMaximum" if k.hi_open else "maximum"] = k.hi
    elif k.kind in ("vec3", "angles"):
        item: dict[str, Any] = {"type": "number"}
        if k.kind == "angles":
            item.update(minimum=-MAX_ANGLE_DEG, maximum=MAX_ANGLE_DEG)
        d.update(type="array", items=item, minItems=3, maxItems=3)
    elif k.kind == "numbers":
        d.update(type="array", minItems=k.count[0], maxItems=k.count[1],
                 items={"type": "number", "minimum": k.lo, "maximum": k.hi})  # fmt: skip
    elif k.kind == "strings":
        d.update(type="array", items={"type": "string"})
    elif k.kind == "scale":
        d["oneOf"] = [
            {"type": "number", "exclusiveMinimum": 0},
            {"type": "array", "minItems": 3, "maxItems": 3,
             "items": {"type": "number", "not": {"const": 0}}},
        ]  # fmt: skip
    return d


def _json_table(table: str, variant: str | None, units: str | None) -> dict:
    props: dict[str, Any] = {}
    for k in keys_of(table, variant):
        v = _json_value(k, units)
        if v or units is None:
            props[k.name] = v
    for t in TABLES:
        if t.path.rpartition(".")[0] == table and t.path != table and "." in t.path:
            props[t.path.rpartition(".")[2]] = _json_table(t.path, variant, units)
    out: dict[str, Any] = {"type": "object", "properties": props}
    if units is None:
        out["additionalProperties"] = False
        if table in TABLE_OF:
            out["description"] = TABLE_OF[table].doc.replace("`", "")
        req = [k.name for k in keys_of(table, variant) if k.default is REQUIRED]
        if req:
            out["required"] = req
    return out


def _json_document(units: str | None) -> dict:
    props = {k.name: _json_value(k, units) for k in keys_of("")}
    if units is not None:
        props = {n: v for n, v in props.items() if v}
    required = ["format"] + [t.path for t in TABLES if t.required]
    for t in TABLES:
        if "." in t.path:
            continue
        if t.array:
            box = _json_table(t.path, "box", units)
            mesh = _json_table(t.path, "mesh", units)
            if units is None:
                pairs = [["min", "center"], ["min", "size"], ["max", "center"], ["max", "size"]]
                box["not"] = {"anyOf": [{"required": p} for p in pairs]}  # one form, not both
                box["dependencies"] = {"min": ["max"], "max": ["min"], "center": ["size"],
                                       "size": ["center"]}  # fmt: skip
                props[t.path] = {
                    "type": "array",
                    "description": t.doc.replace("`", ""),
                    "maxItems": t.max_items,
                    "items": {"oneOf": [box, mesh]},
                }
            else:
                both = box["properties"] | mesh["properties"]
                props[t.path] = {"items": {"properties": both}}
        elif t.path == "arm":
            arm = _json_table("arm", None, units)
            if units is None:
                arm["not"] = {"required": ["preset", "urdf"]}
                arm["dependencies"] = {"urdf": ["base_link", "tip_link"]}
            props["arm"] = arm
        else:
            props[t.path] = _json_table(t.path, None, units)
    out: dict[str, Any] = {"type": "object", "properties": props}
    if units is None:
        out.update(additionalProperties=False, required=required)
    return out


def json_schema() -> dict:
    """The JSON Schema (draft-07, which taplo and other TOML language servers read) of a
    scenario file. Bounds of lengths follow `units` through one `if`/`then` per unit."""
    doc = _json_document(None)
    schema = {
        "$schema": "http://json-schema.org/draft-07/schema#",
        "title": f"ESACO scenario ({FORMAT})",
        "description": "Generated from core/schema.py by scripts/scenario_schema.py; "
        "`esaco check FILE` checks what a schema cannot (boxes, start and goal, the grid's size).",
        **doc,
        "allOf": [],
    }
    for units in UNITS:
        cond = {"properties": {"units": {"const": units}}}
        if units == "cm":  # the default: also when `units` is not given
            cond = {"anyOf": [{"not": {"required": ["units"]}}, cond]}
        schema["allOf"].append({"if": cond, "then": _json_document(units)})
    return schema
