"""The scenario format's declaration (core/schema.py) and what is derived from it: the loader's
per-key checks, the committed JSON Schema and docs tables, the arm loader's bounds."""

from __future__ import annotations

import importlib.util
import json
import math
import tomllib
from dataclasses import fields
from pathlib import Path

import jsonschema
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core import scenario as sc
from core import schema

ROOT = Path(__file__).resolve().parents[2]
SCENES = sorted((ROOT / "scenarios").glob("*.toml"))
SCHEMA = json.loads((ROOT / "docs" / "esaco-scenario.schema.json").read_text())
VALIDATOR = jsonschema.Draft7Validator(SCHEMA)


def _script():
    spec = importlib.util.spec_from_file_location(
        "scenario_schema", ROOT / "scripts" / "scenario_schema.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_committed_json_schema_and_docs_tables_are_the_declarations():
    for path, text in _script().expected().items():
        assert path.read_text(encoding="utf-8") == text, (
            f"{path.relative_to(ROOT)} is stale: run python scripts/scenario_schema.py"
        )


def test_the_json_schema_is_a_valid_draft_7_schema():
    jsonschema.Draft7Validator.check_schema(SCHEMA)


@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_the_json_schema_validates_every_shipped_scenario(path):
    doc = tomllib.loads(path.read_text(encoding="utf-8"))
    errors = [f"{list(e.absolute_path)}: {e.message}" for e in VALIDATOR.iter_errors(doc)]
    assert not errors, errors
    sc.load(path)  # and the loader takes it too


PAPER = tomllib.loads((ROOT / "scenarios" / "paper-3-obstacles.toml").read_text())


def _with(path: str, value, units: str | None = None) -> dict:
    doc = json.loads(json.dumps(PAPER))
    if units is not None:
        doc["units"] = units
    *tables, name = path.split(".")
    t = doc
    for part in tables:
        t = t.setdefault(part, {})
    t[name] = value
    return doc


@pytest.mark.parametrize(
    "path,value,units",
    [
        ("colour", "red", None),  # an unknown key
        ("planner.rho", 1.5, None),
        ("planner.ants", 0, None),
        ("planner.algorithm", "dijkstra", None),
        ("workspace.resolution", 0, None),
        ("workspace.max", [25, 25], None),
        ("part.mass_kg", -2, None),
        ("workspace.max", [25, 25, 2e6], "m"),  # 2000 km: beyond ±1000 m in metres
        ("arm", {"preset": "paper-6dof", "urdf": "a.urdf"}, None),
        ("arm", {"urdf": "a.urdf"}, None),  # no base_link, tip_link
        ("obstacles", [{"min": [1, 1, 1], "max": [2, 2, 2], "size": [1, 1, 1]}], None),
        ("obstacles", [{"min": [1, 1, 1]}], None),
        ("obstacles", [{"mesh": "m.stl"}], None),  # no position
        ("obstacles", [{"mesh": "m.stl", "position": [1, 1, 1], "scale": 0}], None),
    ],
)
def test_the_json_schema_refuses_what_the_loader_refuses(path, value, units):
    doc = _with(path, value, units)
    assert not VALIDATOR.is_valid(doc)
    with pytest.raises(sc.ScenarioError):
        sc.parse(doc, "x.toml")


def test_the_example_of_the_format_reference_is_valid_for_both():
    text = (ROOT / "docs" / "scenario-format.md").read_text()
    example = text.split("```toml\n", 1)[1].split("```", 1)[0]
    doc = tomllib.loads(example)
    assert VALIDATOR.is_valid(doc), [e.message for e in VALIDATOR.iter_errors(doc)]
    sc.loads(example, ROOT / "docs" / "example.toml")


def test_the_json_schemas_length_bounds_follow_the_files_units():
    # 150,000 is beyond ±1000 m in cm (±100,000) but not in mm (±1,000,000)
    far = [0, 0, 150_000]
    assert not VALIDATOR.is_valid(_with("workspace.origin_in_base", far))
    assert not VALIDATOR.is_valid(_with("workspace.origin_in_base", far, "cm"))
    assert VALIDATOR.is_valid(_with("workspace.origin_in_base", far, "mm"))
    assert not VALIDATOR.is_valid(_with("workspace.resolution", 0.005, "mm"))  # 5 um < 10 um
    assert VALIDATOR.is_valid(_with("workspace.resolution", 0.005, "cm"))


BOUNDED = [k for k in schema.KEYS if k.kind in ("number", "integer") and k.lo is not None]


@settings(max_examples=300, deadline=None)
@given(
    key=st.sampled_from(BOUNDED),
    units=st.sampled_from(list(schema.UNITS)),
    value=st.one_of(
        st.floats(allow_nan=False, allow_infinity=False, min_value=-1e7, max_value=1e7),
        st.integers(-(2**64), 2**64),
        st.sampled_from([0, 0.0, 1, 1e-5, 0.01, 1e-6, 10, 1000, 1e5, 1e6, 2**63 - 1, 2**63]),
    ),
)
def test_the_json_schema_and_the_loader_agree_on_every_bounded_key(key, units, value):
    """A value inside a key's bounds for the JSON Schema is inside them for the loader, and the
    other way round, in every unit (integers as TOML integers: 30.0 is no count of ants)."""
    if key.kind == "integer" and not isinstance(value, int):
        value = int(value)
    c = schema.Checker(units)
    checked = c.value(key, {key.name: value}, key.table)
    loader_ok = checked is not schema.BAD
    doc_units = {"units": units}
    one = _json_of(key)
    for rule in SCHEMA["allOf"]:
        if jsonschema.Draft7Validator(rule["if"]).is_valid(doc_units):
            extra = rule["then"]
            for part in key.table.split("."):
                extra = extra.get("properties", {}).get(part, {})
            one = {"allOf": [one, extra.get("properties", {}).get(key.name, {})]}
    assert jsonschema.Draft7Validator(one).is_valid(value) == loader_ok, (key.path, value, c.issues)


def _json_of(key: schema.Key) -> dict:
    node = SCHEMA
    for part in key.table.split("."):
        node = node["properties"][part]
    return node["properties"][key.name]


def test_planner_config_has_one_field_per_declared_planner_key_with_its_default():
    declared = {k.name: k.default for k in schema.keys_of("planner")}
    defaults = sc.PlannerConfig()
    assert declared == {f.name: getattr(defaults, f.name) for f in fields(sc.PlannerConfig)}


def test_the_declared_arm_keys_and_bounds_are_those_the_urdf_loader_builds_from():
    """`[arm]`'s URDF keys are checked by the declaration, then the arm is built by
    core.arm.urdf.parse_table (shared with arm files): the two must not drift apart."""
    from core.arm import urdf

    declared = {k.name for k in schema.keys_of("arm", "urdf") if k.table == "arm"} | {"gripper"}
    assert declared == set(urdf.KEYS)
    assert {k.name for k in schema.keys_of("arm.gripper")} == set(urdf.GRIPPER_KEYS)
    by = schema.BY_PATH
    for name, (lo, hi) in urdf.LIMIT_BOUNDS.items():
        assert (by[f"arm.{name}"].lo, by[f"arm.{name}"].hi) == (lo, hi), name
    for name, (lo, hi) in urdf.GRIPPER_BOUNDS.items():
        assert (by[f"arm.gripper.{name}"].lo, by[f"arm.gripper.{name}"].hi) == (lo, hi), name
    body = by["arm.gripper.body_size"]
    assert (body.lo, body.hi) == urdf.GRIPPER_BOUNDS["length"]
    accel = by["arm.max_accel_deg_s2"]
    assert (accel.lo, accel.hi) == urdf.ACCEL_BOUNDS_DEG_S2
    assert accel.count == by["arm.home_deg"].count == (1, urdf.MAX_JOINTS)


def test_the_planner_choices_are_the_registrys():
    from core.registry import planner_names

    assert schema.BY_PATH["planner.algorithm"].options() == planner_names()
    assert SCHEMA["properties"]["planner"]["properties"]["algorithm"]["enum"] == list(
        planner_names()
    )


def test_each_declared_key_reports_its_own_bound_in_the_loaders_words():
    """The messages of docs/limits.md's generated table are the loader's: each one, put in a
    file, comes back from `core.scenario.load` under the key it names."""
    keys = [k for k in schema.KEYS if k.table in ("workspace", "start", "planner", "part")]
    checked = 0
    for k in keys:
        issues = schema.example_issues(k)
        if not issues:
            continue
        with pytest.raises(sc.ScenarioError) as e:
            sc.parse(_with(k.path, _beyond(k)), "x.toml")
        assert schema.ScenarioIssue(k.path, issues[0].message) in e.value.issues, k.path
        checked += 1
    assert checked >= 15


def _beyond(k: schema.Key):
    c = schema.Checker("cm")
    if k.kind == "vec3":
        return [0, 0, c.coord_limit() * 2]
    if k.kind == "angles":
        return [0, 0, schema.MAX_ANGLE_DEG * 2]
    hi = c.bounds(k)[1]
    return hi + 1 if k.kind == "integer" else float(hi * 2)


def test_no_declared_key_is_unbounded_where_the_loader_bounds_it():
    for k in schema.KEYS:
        if k.kind == "number" and k.path != "planner.clearance_weight":
            assert k.hi is not None and math.isfinite(k.hi), k.path


@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_what_saving_writes_is_valid_for_the_json_schema(path):
    """`core.scenario.to_dict` (what `save` and the app write) stays within the schema."""
    doc = json.loads(json.dumps(sc.to_dict(sc.load(path))))
    errors = [f"{list(e.absolute_path)}: {e.message}" for e in VALIDATOR.iter_errors(doc)]
    assert not errors, errors


def test_every_scenario_the_loader_takes_is_valid_for_the_json_schema():
    from tests.property.test_scenario_properties import valid_scenarios

    taken = []

    @settings(max_examples=150, deadline=None)
    @given(valid_scenarios())
    def check(doc):
        try:
            sc.parse(doc, "gen.toml")
        except sc.ScenarioError:
            return  # e.g. a start inside a random box: the loader's second pass
        taken.append(doc)
        assert VALIDATOR.is_valid(doc), [e.message for e in VALIDATOR.iter_errors(doc)]

    check()
    assert taken  # the strategy does make valid scenes


URDF_SCENE = ROOT / "scenarios" / "so100-desk.toml"
HOSTILE = st.one_of(
    st.sampled_from([None, "", "x", True, 0, -1, 1e308, -1e308, 5e-324, math.inf, math.nan,
                     2**63, -(2**63) - 1, [], [1, 2], [1, 2, 3], ["a", "b", "c"], [math.nan] * 3,
                     [1e308] * 7, [0] * 8, {}, {"a": 1}, [[1, 2, 3]]]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(),
    st.text(max_size=8),
    st.lists(st.floats(allow_nan=False, allow_infinity=False), max_size=8),
)  # fmt: skip


@settings(max_examples=300, deadline=None)
@given(key=st.sampled_from([k for k in schema.KEYS if k.kind != "const"]), value=HOSTILE)
def test_a_hostile_value_at_any_declared_key_gets_one_line_issues_never_a_crash(key, value):
    """Every key of the declaration (the URDF arm's and its gripper's in a scene with a URDF
    arm), given any value: a scenario, or ScenarioError issues of one line each under the keys of
    the file; nothing else is ever raised."""
    urdf = key.table.startswith("arm") and key.variant == "urdf"
    base = URDF_SCENE if urdf else ROOT / "scenarios" / "paper-3-obstacles.toml"
    doc = tomllib.loads(base.read_text())
    *tables, name = key.path.replace("obstacles[]", "obstacles").split(".")
    t = doc
    for part in tables:
        t = t.setdefault(part, {}) if part != "obstacles" else t[part][0]
    if key.table == "obstacles" and key.variant == "mesh":
        t.clear()
        t.update({"mesh": "meshes/fixture.stl", "position": [12, 12, 0]})
    if value is None:
        t.pop(name, None)
    else:
        t[name] = value
    try:
        sc.parse(doc, base)
    except sc.ScenarioError as e:
        assert e.issues
        for line in e.lines():
            assert "\n" not in line and line.startswith(f"{base}: ")
