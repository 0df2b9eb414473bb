"""A scenario being edited: a TOML-ready dict in the file's units, checked by `core.scenario.parse`.

The editor never re-implements validation: every edit goes into the dict (a value that is not a
number stays the string that was typed, so `parse` reports it exactly as `esaco check` would), and
the issues are mapped back to the fields by their keys.
"""

from __future__ import annotations

import copy
import math
import re
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from core import scenario as sc
from core import schema


# Fields of the editor, derived from the format's declaration (core.schema.KEYS): key path in
# the document, label, kind. Kinds: vec3, num, int, str, nums (a list of numbers), strs (a list
# of strings), scale (a number or three), choice:<options>; "?" marks an optional one (left out
# of the file when empty, so its default applies).
def _kind(k: schema.Key) -> str:
    if k.kind == "choice":
        return "choice:" + ",".join(k.options())
    base = {"vec3": "vec3", "angles": "vec3", "number": "num", "integer": "int",
            "string": "str", "numbers": "nums", "strings": "strs", "scale": "scale"}[k.kind]  # fmt: skip
    table = schema.TABLE_OF.get(k.table)
    # a key the file must give, in a table it must give (or in each [[obstacles]] table)
    required = k.default is schema.REQUIRED and (table is None or table.required or table.array)
    return base if required else base + "?"


FIELDS: tuple[tuple[str, str, str], ...] = tuple(
    (k.path, k.label, _kind(k)) for k in schema.KEYS if k.editor and k.table != "obstacles"
)
# The obstacle editor's fields, for a box and for a mesh: key in the [[obstacles]] table, label,
# kind. `center`/`size` boxes are shown as `min`/`max` (`_normalise_obstacles`).
OBSTACLE_FIELDS: dict[str, tuple[tuple[str, str, str], ...]] = {
    variant: tuple(
        (k.name, k.label, _kind(k))
        for k in schema.keys_of("obstacles", variant)
        if k.editor and k.variant == variant
    )
    for variant in ("box", "mesh")
}
FIELD_KEYS = tuple(k for k, _, _ in FIELDS)
KIND = {k: kind for k, _, kind in FIELDS}
GENERAL = "general"
_OBSTACLE = re.compile(r"^obstacles\[(\d+)\]")


def fmt_num(v: Any) -> str:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return str(v)
    if isinstance(v, float):
        return str(int(v)) if v.is_integer() and abs(v) < 1e15 else repr(v)
    return str(v)


def fmt_vec(v: Any) -> str:
    if isinstance(v, list):
        return ", ".join(fmt_num(c) for c in v)
    return "" if v is None else str(v)


def parse_num(text: str) -> Any:
    """'3' -> 3, '2.5' -> 2.5, anything else stays the text (parse names what is wrong)."""
    t = text.strip()
    try:
        return int(t)
    except ValueError:
        pass
    try:
        v = float(t)
    except ValueError:
        return t
    return v if math.isfinite(v) else t


def parse_vec(text: str) -> Any:
    """'1, 2, 3' (or '[1 2 3]') -> [1, 2, 3]; anything else stays the text."""
    t = text.strip().strip("[]()")
    parts = [p for p in re.split(r"[,\s]+", t) if p]
    vals = [parse_num(p) for p in parts]
    if len(vals) == 3 and all(isinstance(v, (int, float)) for v in vals):
        return vals
    return text


def parse_list(text: str) -> Any:
    """'1, 2, 3, 4' -> [1, 2, 3, 4] (any length); anything else stays the text."""
    t = text.strip().strip("[]()")
    vals = [parse_num(p) for p in re.split(r"[,\s]+", t) if p]
    if vals and all(isinstance(v, (int, float)) for v in vals):
        return vals
    return text


def parse_value(kind: str, text: str) -> Any:
    """What is typed in a field of `kind`, as the document holds it (parse names what is
    wrong with a value that is not of its kind: it stays the text)."""
    if kind.startswith("vec3"):
        return parse_vec(text)
    if kind.startswith("nums"):
        return parse_list(text)
    if kind.startswith("strs"):
        return [p.strip() for p in text.split(",") if p.strip()]
    if kind.startswith("scale"):
        v = parse_list(text)
        return parse_num(text) if not isinstance(v, list) or len(v) == 1 else v
    if kind.startswith(("num", "int")):
        return parse_num(text)
    return text


def format_value(v: Any) -> str:
    """A document value as shown in its field."""
    if v is None:
        return ""
    if isinstance(v, list):
        return fmt_vec(v)
    return fmt_num(v)


def issue_target(key: str) -> tuple[str, int | None]:
    """Where an issue is shown: ("field", None) for a field key, ("obstacle", i), or GENERAL."""
    m = _OBSTACLE.match(key)
    if m:
        return "obstacle", int(m.group(1))
    if key in KIND:
        return key, None
    if key == "workspace":
        return "workspace.max", None
    if key == "obstacles":
        return "obstacle", None
    return GENERAL, None


@dataclass(frozen=True)
class Check:
    """The outcome of checking the document: the scenario (None if invalid) and the issues."""

    scenario: sc.Scenario | None
    issues: tuple[sc.ScenarioIssue, ...]

    @property
    def ok(self) -> bool:
        return self.scenario is not None

    def for_field(self, key: str) -> list[str]:
        return [f"{i.key}: {i.message}" for i in self.issues if issue_target(i.key)[0] == key]

    def for_obstacle(self, index: int) -> list[str]:
        return [
            f"{i.key}: {i.message}"
            for i in self.issues
            if issue_target(i.key) == ("obstacle", index)
        ]

    def general(self) -> list[str]:
        return [
            f"{i.key}: {i.message}"
            for i in self.issues
            if issue_target(i.key)[0] == GENERAL or issue_target(i.key) == ("obstacle", None)
        ]


def _normalise_obstacles(doc: dict) -> None:
    """center/size boxes become min/max, so the table edits one shape (when the numbers are good)."""
    for o in doc.get("obstacles", []) if isinstance(doc.get("obstacles"), list) else []:
        if not isinstance(o, dict) or "min" in o or "max" in o:
            continue
        c, s = o.get("center"), o.get("size")
        if (
            isinstance(c, list)
            and isinstance(s, list)
            and len(c) == len(s) == 3
            and all(isinstance(v, (int, float)) for v in c + s)
        ):
            o.pop("center")
            o.pop("size")
            o["min"] = [a - b / 2 for a, b in zip(c, s)]
            o["max"] = [a + b / 2 for a, b in zip(c, s)]


def blank_document() -> dict:
    """A new, valid scenario: the paper's workspace with one box."""
    return {
        "format": sc.FORMAT,
        "name": "new-scenario",
        "units": "cm",
        "workspace": {"min": [0, 0, 0], "max": [25, 25, 25], "resolution": 1, "clearance": 0.5},
        "start": {"position": [1, 10, 1]},
        "goal": {"position": [21, 8, 12]},
        "obstacles": [{"name": "B1", "min": [9, 6, 4], "max": [13, 11, 9]}],
        "planner": {f.name: getattr(sc.PlannerConfig(), f.name) for f in fields(sc.PlannerConfig)},
    }


class ScenarioDocument:
    """One scenario in the editor: its dict, its file, and whether it differs from the file."""

    def __init__(self, doc: dict | None = None, path: Path | None = None) -> None:
        self.doc: dict = doc if doc is not None else blank_document()
        self.path = path
        self.saved: dict = copy.deepcopy(self.doc)
        self._check: Check | None = None

    # -- files ----------------------------------------------------------------------------------

    @classmethod
    def open(cls, path: str | Path) -> ScenarioDocument:
        """Open a file. A file that loads is normalised (`to_dict`); one with problems opens as
        written so they can be fixed in the editor. Raises ScenarioError only when the file
        cannot be read or is not TOML (there is nothing to edit)."""
        p = Path(path)
        try:
            s = sc.load(p)
        except sc.ScenarioError as e:
            if any(i.key in ("(file)", "(syntax)") for i in e.issues):
                raise
            doc = tomllib.loads(p.read_text(encoding="utf-8"))
            _normalise_obstacles(doc)
            d = cls(doc, p)
            d.saved = copy.deepcopy(doc)
            return d
        return cls(sc.to_dict(s), p)

    def save(self, path: str | Path | None = None) -> Path:
        """Save atomically with `core.scenario.save`. Raises ScenarioError when the document
        has problems (nothing is written) and OSError when the file cannot be written."""
        target = Path(path) if path is not None else self.path
        if target is None:
            raise ValueError("no file name: use save as")
        chk = self.check()
        if not chk.ok:
            raise sc.ScenarioError(target, list(chk.issues))
        sc.save(chk.scenario, target)
        self.doc = sc.to_dict(chk.scenario)
        self.saved = copy.deepcopy(self.doc)
        self.path = target
        self._check = None
        return target

    @property
    def dirty(self) -> bool:
        return self.doc != self.saved

    @property
    def title(self) -> str:
        name = self.doc.get("name")
        return name if isinstance(name, str) and name.strip() else "(unnamed)"

    # -- checking -------------------------------------------------------------------------------

    def check(self) -> Check:
        if self._check is None:
            try:
                s = sc.parse(copy.deepcopy(self.doc), self.path)
                self._check = Check(s, ())
            except sc.ScenarioError as e:
                self._check = Check(None, tuple(e.issues))
        return self._check

    # -- fields ---------------------------------------------------------------------------------

    def _get(self, key: str) -> Any:
        node: Any = self.doc
        for part in key.split("."):
            if not isinstance(node, dict) or part not in node:
                return None
            node = node[part]
        return node

    def text(self, key: str) -> str:
        """A field's value as shown in its input."""
        return format_value(self._get(key))

    def set_text(self, key: str, text: str) -> None:
        """Put what was typed into the document (the check runs on the next `check()`)."""
        kind = KIND[key]
        optional = kind.endswith("?")
        parts = key.split(".")
        table = self.doc
        for part in parts[:-1]:
            if not isinstance(table.get(part), dict):
                if optional and not text.strip():
                    return
                table[part] = {}
            table = table[part]
        leaf = parts[-1]
        if optional and not text.strip():
            table.pop(leaf, None)
            self._drop_empty_tables(parts[:-1])
        else:
            table[leaf] = parse_value(kind, text)
        self._check = None

    def _drop_empty_tables(self, parts: list[str]) -> None:
        """An optional table left empty goes (an empty [part] would be a part with no size)."""
        for depth in range(len(parts), 0, -1):
            path = parts[:depth]
            parent = self.doc
            for part in path[:-1]:
                parent = parent[part]
            t = schema.TABLE_OF.get(".".join(path))
            if parent.get(path[-1]) == {} and t is not None and not t.required:
                del parent[path[-1]]

    # -- obstacles ------------------------------------------------------------------------------

    @property
    def obstacles(self) -> list[dict]:
        obs = self.doc.setdefault("obstacles", [])
        if not isinstance(obs, list):
            obs = self.doc["obstacles"] = []
        return obs

    def obstacle_texts(self, i: int) -> tuple[str, str, str]:
        o = self.obstacles[i]
        return str(o.get("name", "")), fmt_vec(o.get("min")), fmt_vec(o.get("max"))

    def obstacle_variant(self, i: int) -> str:
        """ "mesh" for a mesh obstacle, else "box" (the fields of OBSTACLE_FIELDS it has)."""
        o = self.obstacles[i]
        return "mesh" if isinstance(o, dict) and "mesh" in o else "box"

    def obstacle_text(self, i: int, key: str) -> str:
        o = self.obstacles[i]
        return format_value(o.get(key)) if isinstance(o, dict) else ""

    def set_obstacle_text(self, i: int, key: str, text: str) -> None:
        """One field of an obstacle as typed; an optional one left empty is left out."""
        o = self.obstacles[i]
        kind = dict((k, kd) for k, _, kd in OBSTACLE_FIELDS[self.obstacle_variant(i)])[key]
        if kind.endswith("?") and not text.strip():
            o.pop(key, None)
        else:
            o[key] = parse_value(kind, text)
        self._check = None

    def set_obstacle(self, i: int, name: str, lo: str, hi: str) -> None:
        o = self.obstacles[i]
        o["name"] = name
        o["min"] = parse_vec(lo)
        o["max"] = parse_vec(hi)
        self._check = None

    def _free_name(self, base: str) -> str:
        names = {str(o.get("name")) for o in self.obstacles}
        stem = re.sub(r"[-_ ]?\d+$", "", base) or "B"
        n = 1
        while f"{stem}{n}" in names:
            n += 1
        return f"{stem}{n}"

    def add_obstacle(self) -> int:
        """A small box at the middle of the workspace (edit it to place it)."""
        wmin, wmax = self._get("workspace.min"), self._get("workspace.max")
        try:
            c = [(a + b) / 2 for a, b in zip(wmin, wmax)]
            h = [(b - a) / 10 for a, b in zip(wmin, wmax)]
        except TypeError:
            c, h = [0, 0, 0], [1, 1, 1]
        self.obstacles.append(
            {
                "name": self._free_name("B"),
                "min": [_tidy(a - d) for a, d in zip(c, h)],
                "max": [_tidy(a + d) for a, d in zip(c, h)],
            }
        )
        self._check = None
        return len(self.obstacles) - 1

    def duplicate_obstacle(self, i: int) -> int:
        o = copy.deepcopy(self.obstacles[i])
        o["name"] = self._free_name(str(o.get("name", "B")))
        self.obstacles.insert(i + 1, o)
        self._check = None
        return i + 1

    def delete_obstacle(self, i: int) -> None:
        del self.obstacles[i]
        self._check = None


def _tidy(v: float) -> float | int:
    r = round(v, 6)
    return int(r) if float(r).is_integer() else r
