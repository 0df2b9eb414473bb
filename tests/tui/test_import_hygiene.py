"""The domain stays out of the interface (docs/architecture.md; as harlequin's test):
core/ and hil/ import nothing from Textual, the `esaco` CLI does not load Textual, and the app's
plain-data layer (esaco_tui/data) is free of it too. Each import runs in a fresh interpreter."""

from __future__ import annotations

import pkgutil
import subprocess
import sys
from pathlib import Path

import core
import hil

REPO = Path(__file__).resolve().parents[2]


def modules_of(package) -> list[str]:
    names = [package.__name__]
    for info in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
        names.append(info.name)
    return names


def loaded_ui_modules(imports: list[str]) -> list[str]:
    code = (
        "import importlib, sys\n"
        f"for name in {imports!r}:\n"
        "    importlib.import_module(name)\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in "
        "('textual', 'textual_plotext', 'plotext', 'esaco_tui.app')))\n"
    )
    r = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=120
    )
    assert r.returncode == 0, r.stderr
    return eval(r.stdout.strip().splitlines()[-1])


def test_every_core_and_hil_module_imports_without_textual():
    names = [n for n in modules_of(core) + modules_of(hil) if not n.endswith("__main__")]
    assert "core.planners" in names and "hil.board" in names
    assert loaded_ui_modules(names) == []


def test_the_esaco_cli_and_the_apps_data_layer_do_not_load_textual():
    names = [
        "esaco_tui.cli",
        "esaco_tui.data.document",
        "esaco_tui.data.projection",
        "esaco_tui.data.results",
        "esaco_tui.data.runs",
        "esaco_tui.data.planning",
        "esaco_tui.data.board_session",
        "esaco_tui.data.recording",
    ]
    assert loaded_ui_modules(names) == []


def test_the_check_sees_textual_when_it_is_imported():
    """The probe itself works: importing the app does load Textual."""
    assert "textual" in loaded_ui_modules(["esaco_tui.app"])


def test_no_core_or_hil_source_names_textual():
    for folder in (REPO / "core", REPO / "hil"):
        for f in folder.rglob("*.py"):
            for line in f.read_text().splitlines():
                assert not line.lstrip().startswith(("import textual", "from textual")), f
