"""Scenario files: the paper's scenes load, malformed files give one-line errors, saving is atomic."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from core import scenario as sc

ROOT = Path(__file__).resolve().parents[2]
SCENES = sorted((ROOT / "scenarios").glob("*.toml"))

VALID = """\
format = "esaco-scenario/1"
name = "t"
units = "cm"
[workspace]
min = [0, 0, 0]
max = [10, 10, 10]
resolution = 1.0
clearance = 0.5
[start]
position = [1, 1, 1]
[goal]
position = [9, 9, 9]
[[obstacles]]
name = "A"
min = [4, 4, 0]
max = [6, 6, 8]
"""


def test_paper_scenes_load_with_published_sizes():
    s = sc.load(ROOT / "scenarios" / "paper-3-obstacles.toml")
    sizes = [tuple(round((hi - lo) * 100, 6) for lo, hi in zip(b.min, b.max)) for b in s.obstacles]
    assert sizes == [(4, 4, 8), (4.5, 4.5, 5.5), (6, 6, 6)]
    assert s.start.position == pytest.approx((0.01, 0.10, 0.01))
    assert s.goal.position == pytest.approx((0.21, 0.08, 0.12))
    assert s.workspace.clearance == pytest.approx(0.005)
    # the paper's section 4.1 defaults; the paper scene names its planner (esaco)
    assert s.planner == sc.PlannerConfig(algorithm="esaco")


@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_every_shipped_scene_is_valid(path):
    s = sc.load(path)
    assert s.obstacles or s.meshes  # a cell may hold only meshes (ur5-mesh-cell)


def test_units_are_converted_once_to_si():
    mm = VALID.replace('units = "cm"', 'units = "mm"')
    s = sc.loads(mm, "mm.toml")
    assert s.workspace.max == pytest.approx((0.010, 0.010, 0.010))
    assert s.scale == 0.001


def test_center_size_boxes_are_accepted():
    text = VALID.replace("min = [4, 4, 0]\nmax = [6, 6, 8]", "center = [5, 5, 4]\nsize = [2, 2, 8]")
    s = sc.loads(text, "cs.toml")
    assert s.obstacles[0].min == pytest.approx((0.04, 0.04, 0.0))
    assert s.obstacles[0].max == pytest.approx((0.06, 0.06, 0.08))


def test_clearance_defaults_to_half_the_resolution():
    s = sc.loads(VALID.replace("clearance = 0.5\n", ""), "c.toml")
    assert s.workspace.clearance == pytest.approx(0.005)


MALFORMED = [
    ("unknown top key", 'colour = "red"\n' + VALID, "colour", "unknown key"),
    ("unknown obstacle key", VALID + 'colour = "red"\n', "obstacles[0].colour", "unknown key"),
    (
        "wrong type",
        VALID.replace("resolution = 1.0", 'resolution = "fine"'),
        "workspace.resolution",
        "must be a number",
    ),
    (
        "bool is not a number",
        VALID.replace("resolution = 1.0", "resolution = true"),
        "workspace.resolution",
        "must be a number",
    ),
    (
        "box min >= max",
        VALID.replace("max = [6, 6, 8]", "max = [6, 3, 8]"),
        "obstacles[0] (A)",
        "must be below max",
    ),
    (
        "start in obstacle",
        VALID.replace("position = [1, 1, 1]", "position = [5, 5, 2]"),
        "start.position",
        "inside obstacle A",
    ),
    (
        "goal in clearance",
        VALID.replace("position = [9, 9, 9]", "position = [6.3, 5, 2]"),
        "goal.position",
        "within the clearance of obstacle A",
    ),
    (
        "start outside",
        VALID.replace("position = [1, 1, 1]", "position = [1, 1, 11]"),
        "start.position",
        "outside the workspace",
    ),
    (
        "goal outside",
        VALID.replace("position = [9, 9, 9]", "position = [-1, 9, 9]"),
        "goal.position",
        "outside the workspace",
    ),
    (
        "missing workspace",
        VALID.replace("[workspace]", "[workspace_]"),
        "workspace",
        "missing table",
    ),
    ("bad format", VALID.replace("esaco-scenario/1", "esaco-scenario/9"), "format", "must be"),
    ("not toml", VALID + "[[obstacles]\n", "(syntax)", "not valid TOML"),
    (
        "vector of two",
        VALID.replace("min = [0, 0, 0]", "min = [0, 0]"),
        "workspace.min",
        "three numbers",
    ),
    ("bad units", VALID.replace('units = "cm"', 'units = "inch"'), "units", "must be one of"),
    (
        "bad algorithm",
        VALID + '[planner]\nalgorithm = "dijkstra"\n',
        "planner.algorithm",
        "must be one of",
    ),
    ("rho out of range", VALID + "[planner]\nrho = 1.5\n", "planner.rho", "must be <"),
    ("ants zero", VALID + "[planner]\nants = 0\n", "planner.ants", "must be >= 1"),
    ("negative deposit", VALID + "[planner]\ntheta = 9.0\n", "planner.theta", "Eq. 15"),
    ("unknown planner key", VALID + "[planner]\nant = 3\n", "planner.ant", "unknown key"),
    (
        "both box forms",
        VALID.replace("max = [6, 6, 8]", "max = [6, 6, 8]\ncenter = [1, 1, 1]"),
        "obstacles[0] (A)",
        "not both",
    ),
    (
        "duplicate names",
        VALID + '[[obstacles]]\nname = "A"\nmin = [1, 6, 0]\nmax = [2, 7, 1]\n',
        "obstacles[1] (A).name",
        "duplicate",
    ),
    (
        "zero resolution",
        VALID.replace("resolution = 1.0", "resolution = 0"),
        "workspace.resolution",
        "must be >",
    ),
    (
        "start is goal",
        VALID.replace("position = [9, 9, 9]", "position = [1, 1, 1]"),
        "goal.position",
        "same point",
    ),
    ("part mass", VALID + "[part]\nsize = 1.0\nmass_kg = -2\n", "part.mass_kg", "must be >"),
]


@pytest.mark.parametrize("label,text,key,fragment", MALFORMED, ids=[m[0] for m in MALFORMED])
def test_malformed_scenario_names_file_key_and_problem(tmp_path, label, text, key, fragment):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(sc.ScenarioError) as e:
        sc.load(f)
    lines = e.value.lines()
    assert any(line.startswith(f"{f}: {key}: ") and fragment in line for line in lines), lines
    assert all("\n" not in line for line in lines)


def test_missing_and_undecodable_files_are_clear(tmp_path):
    with pytest.raises(sc.ScenarioError, match=r"nope.toml: \(file\): no such file"):
        sc.load(tmp_path / "nope.toml")
    f = tmp_path / "bin.toml"
    f.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(sc.ScenarioError, match="not UTF-8"):
        sc.load(f)


def test_save_then_load_gives_back_the_same_scenario(tmp_path):
    for path in SCENES:
        s = sc.load(path)
        out = sc.save(s, tmp_path / path.name)
        assert sc.load(out) == s


def test_save_is_atomic_and_leaves_no_temporary_file(tmp_path, monkeypatch):
    s = sc.load(ROOT / "scenarios" / "paper-3-obstacles.toml")
    target = tmp_path / "scene.toml"
    target.write_text("original")

    def boom(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError):
        sc.save(s, target)
    assert target.read_text() == "original"
    assert [p.name for p in tmp_path.iterdir()] == ["scene.toml"]


def test_saving_over_a_file_keeps_its_comments_where_values_did_not_change(tmp_path):
    src = ROOT / "scenarios" / "paper-scenario-1.toml"
    target = tmp_path / "s1.toml"
    target.write_text(src.read_text())
    s = sc.load(target)
    moved = sc.Box("P1", (0.14, 0.12, 0.0), (0.175, 0.17, 0.25))  # P1 widened by 5 mm
    edited = sc.replace(s, obstacles=tuple(moved if b.name == "P1" else b for b in s.obstacles))
    sc.save(edited, target)
    text = target.read_text()
    assert "# Section 5.3, scenario 1: four obstacles" in text  # the design notes survive
    assert "# thin wall across the way" in text  # and so do comments on unchanged boxes
    assert "max = [17.5, 17, 25]" in text
    back = sc.load(target)
    assert back == edited
    sc.save(back, target)  # saving again changes nothing
    assert target.read_text() == text


def test_saving_over_a_file_that_is_not_toml_replaces_it(tmp_path):
    s = sc.load(ROOT / "scenarios" / "paper-3-obstacles.toml")
    target = tmp_path / "junk.toml"
    target.write_text("this is [not toml")
    sc.save(s, target)
    assert sc.load(target) == s
