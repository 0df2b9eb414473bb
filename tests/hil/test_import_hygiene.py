"""hil/ is the host side of the board: it never imports the terminal UI (docs/architecture.md)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import hil

HIL_DIR = Path(hil.__file__).parent


def test_hil_modules_import_neither_textual_nor_esaco_tui():
    code = (
        "import sys, hil.protocol, hil.link, hil.board, hil.proxy, hil.sim, hil.measure, "
        "hil.rig, hil.selftest\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('textual', 'esaco_tui'))\n"
        "print(bad); sys.exit(1 if bad else 0)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def test_no_hil_source_file_names_textual():
    for f in HIL_DIR.rglob("*.py"):
        for line in f.read_text().splitlines():
            assert not line.lstrip().startswith(("import textual", "from textual")), f
