"""Recording runs and board sessions to Rerun `.rrd` files, through `core.recording` when it
exists. Plain code: `recorder_status()` says whether recording is possible and, if not, why."""

from __future__ import annotations

import importlib
import importlib.util
from datetime import datetime
from pathlib import Path

NOT_AVAILABLE = (
    "recording not available: core/recording.py (the Rerun recorder) is not installed yet"
)


def _module():
    if importlib.util.find_spec("core.recording") is None:
        return None
    try:
        return importlib.import_module("core.recording")
    except Exception:
        return None


def recorder_status() -> str | None:
    """None when recording works, else a one-line reason."""
    mod = _module()
    if mod is None:
        return NOT_AVAILABLE
    if not hasattr(mod, "record_plan"):
        return "recording not available: core.recording has no record_plan()"
    return None


def next_file(folder: str | Path, kind: str, label: str) -> Path:
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S-%f")
    safe = "".join(ch if ch.isalnum() or ch in "-_" else "-" for ch in label)
    return Path(folder).expanduser() / f"{kind}-{safe}-{stamp}.rrd"


def record_run(folder: str | Path, scenario, result) -> Path:
    """Write one planning run to a new .rrd file in `folder`; returns its path."""
    mod = _module()
    if mod is None or not hasattr(mod, "record_plan"):
        raise RuntimeError(recorder_status() or NOT_AVAILABLE)
    path = next_file(folder, "run", f"{result.algorithm}-seed{result.seed}")
    path.parent.mkdir(parents=True, exist_ok=True)
    mod.record_plan(scenario, result, path)
    return path
