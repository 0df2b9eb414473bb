"""The import contracts of pyproject.toml (import-linter): they hold on this tree, and a
deliberate core -> hil import breaks them (run on a copy of the packages with one line added)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
LINT = Path(sys.executable).with_name("lint-imports")


def lint_imports(tree: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    return subprocess.run(
        [str(LINT), "--no-cache"], cwd=tree, env=env, capture_output=True, text=True, timeout=300
    )


def copy_tree(dst: Path) -> Path:
    for pkg in ("core", "hil", "esaco_tui"):
        shutil.copytree(
            ROOT / pkg, dst / pkg, ignore=shutil.ignore_patterns("__pycache__", "build")
        )
    shutil.copy(ROOT / "pyproject.toml", dst / "pyproject.toml")
    return dst


def test_the_import_contracts_hold():
    r = lint_imports(ROOT)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "0 broken" in r.stdout


def test_a_core_module_that_imports_hil_breaks_the_layers_contract(tmp_path):
    tree = copy_tree(tmp_path)
    geometry = tree / "core" / "geometry.py"
    geometry.write_text(geometry.read_text() + "\nimport hil.protocol  # a deliberate breach\n")
    r = lint_imports(tree)
    assert r.returncode != 0
    assert "Layers: esaco_tui above hil above core BROKEN" in r.stdout, r.stdout[-2000:]
    assert "core.geometry -> hil.protocol" in r.stdout


def test_an_experiment_that_imports_the_app_breaks_its_contract(tmp_path):
    tree = copy_tree(tmp_path)
    tables = tree / "core" / "experiments" / "tables.py"
    tables.write_text(tables.read_text() + "\nimport esaco_tui.cli_common  # a deliberate breach\n")
    r = lint_imports(tree)
    assert r.returncode != 0
    assert "core.experiments uses core only BROKEN" in r.stdout, r.stdout[-2000:]
