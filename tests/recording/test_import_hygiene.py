"""rerun is imported by core/recording.py alone: `import core`, the planners, the CLI and an
`esaco plan` without `--record` never load it (nor Textual, in core/recording.py)."""

from __future__ import annotations

import subprocess
import sys

from tests.recording.conftest import REPO

PROBE = """
import sys
from esaco_tui.cli import main
import core, core.planners, core.scenario
rc = main(["plan", sys.argv[1], "--iterations", "2", "--json"])
assert rc == 0, rc
bad = sorted(m for m in sys.modules if m.split(".")[0] in ("rerun", "rerun_bindings"))
print("loaded:", bad)
sys.exit(1 if bad else 0)
"""


def test_a_plan_without_record_never_imports_rerun(point_only_scenario):
    done = subprocess.run(
        [sys.executable, "-c", PROBE, str(point_only_scenario)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stdout[-500:] + done.stderr[-2000:]


def test_the_recorder_imports_no_textual():
    done = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys, core.recording; "
            "sys.exit(any(m.split('.')[0] == 'textual' for m in sys.modules))",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr[-2000:]
