"""Mesh files bounded before they are read, and solid only when their inside is defined (issue
33): size and triangle count per file and per scenario, scale within the coordinate bound, finite
vertices (checked before trimesh's processing drops them), volumes with shells that do not
overlap. Through `esaco check` on scenario files on disk."""

from __future__ import annotations

import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from core import mesh

ROOT = Path(__file__).resolve().parents[2]

SCENE = """format = "esaco-scenario/1"
units = "cm"
[workspace]
min = [0, 0, 0]
max = [25, 25, 20]
resolution = 1.0
[start]
position = [1, 1, 1]
[goal]
position = [24, 24, 1]
[arm]
preset = "none"
"""


def obstacle(file: str, scale="1.0", name="m", position="[12, 12, 5]") -> str:
    return (
        f'[[obstacles]]\nname = "{name}"\nmesh = "{file}"\nposition = {position}\nscale = {scale}\n'
    )


def check(tmp_path: Path, *obstacles: str) -> subprocess.CompletedProcess:
    scene = tmp_path / "scene.toml"
    scene.write_text(SCENE + "".join(obstacles))
    return subprocess.run(
        [sys.executable, "-m", "esaco_tui.cli", "check", str(scene)],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )


def one_line(p: subprocess.CompletedProcess, *words: str) -> str:
    assert p.returncode == 2, (p.stdout, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("esaco: "), p.stderr
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


def box(tmp_path: Path, name="box.stl", extents=(4, 4, 4)) -> str:
    trimesh.creation.box(extents=extents).export(tmp_path / name)
    return name


def test_a_closed_box_mesh_is_accepted(tmp_path):
    p = check(tmp_path, obstacle(box(tmp_path)))
    assert p.returncode == 0, p.stderr


def test_a_binary_stl_declaring_too_many_triangles_is_refused_before_it_is_read(tmp_path):
    n = mesh.MAX_MESH_TRIANGLES + 1
    with open(tmp_path / "big.stl", "wb") as f:
        f.write(b"\0" * 80 + struct.pack("<I", n))
        f.truncate(84 + 50 * n)  # sparse: the size the header claims, nothing parsed
    one_line(check(tmp_path, obstacle("big.stl")), "triangles; at most 500,000")


def test_a_mesh_file_over_the_size_bound_is_refused(tmp_path):
    with open(tmp_path / "huge.obj", "wb") as f:
        f.truncate(mesh.MAX_MESH_BYTES + 1)
    one_line(check(tmp_path, obstacle("huge.obj")), "larger than 33,554,432")


def test_the_scenarios_meshes_together_are_bounded(tmp_path, monkeypatch):
    sphere = trimesh.creation.icosphere(subdivisions=6)  # 81,920 triangles
    sphere.export(tmp_path / "s.stl")
    per = len(sphere.faces)
    k = mesh.MAX_SCENE_TRIANGLES // per + 1
    obs = [
        obstacle("s.stl", name=f"s{i}", scale="0.5", position=f"[3, 3, {1 + i}]") for i in range(k)
    ]
    p = check(tmp_path, *obs)
    one_line(p, "triangles; at most 1,000,000", f"obstacles[{k - 1}]")


@pytest.mark.parametrize("scale", ["1e300", "[1e300, 1, 1]", "1e-300", "1e9"])
def test_a_mesh_scale_beyond_the_coordinate_bound_or_vanishing_is_refused(tmp_path, scale):
    one_line(check(tmp_path, obstacle(box(tmp_path), scale=scale)), "scaled by")


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_an_obstacle_mesh_with_a_vertex_that_is_not_finite_is_named_as_such(tmp_path, bad):
    m = trimesh.creation.box(extents=(4, 4, 4))
    v = np.asarray(m.vertices).copy()
    v[3, 1] = bad
    trimesh.Trimesh(v, m.faces, process=False).export(tmp_path / "nan.stl")
    one_line(check(tmp_path, obstacle("nan.stl")), "not finite")


def test_a_mesh_with_nested_shells_is_refused_as_ambiguous(tmp_path):
    outer = trimesh.creation.box(extents=(6, 6, 6))
    inner = trimesh.creation.box(extents=(2, 2, 2))
    trimesh.util.concatenate([outer, inner]).export(tmp_path / "nested.stl")
    one_line(check(tmp_path, obstacle("nested.stl")), "shells whose bounds overlap")


def test_two_separate_shells_are_one_obstacle(tmp_path):
    a = trimesh.creation.box(extents=(2, 2, 2))
    b = trimesh.creation.box(extents=(2, 2, 2))
    b.apply_translation((5, 0, 0))
    trimesh.util.concatenate([a, b]).export(tmp_path / "two.stl")
    p = check(tmp_path, obstacle("two.stl"))
    assert p.returncode == 0, p.stderr


def test_a_mesh_wound_inconsistently_is_not_a_volume(tmp_path):
    m = trimesh.creation.box(extents=(4, 4, 4))
    f = np.asarray(m.faces).copy()
    f[0] = f[0][::-1]  # one triangle turned inside out: still watertight, no longer a volume
    trimesh.Trimesh(m.vertices, f, process=False).export(tmp_path / "flip.stl")
    one_line(check(tmp_path, obstacle("flip.stl")), "does not enclose a volume")


@pytest.mark.parametrize("kind", ["fifo", "directory", "symlink loop"])
def test_a_special_file_as_an_obstacle_mesh_is_named_as_such(tmp_path, kind):
    import os

    p = tmp_path / "x.stl"
    if kind == "fifo":
        os.mkfifo(p)
    elif kind == "directory":
        p.mkdir()
    else:
        os.symlink(p, p)
    word = {"fifo": "a FIFO", "directory": "a directory", "symlink loop": "symbolic link loop"}
    one_line(check(tmp_path, obstacle("x.stl")), word[kind])
