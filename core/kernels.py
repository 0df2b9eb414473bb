"""The compiled kernels (numba, `cache=True`): whether this machine has them compiled on disk.

numba compiles each kernel the first time it is called and keeps the machine code next to the
source (`core/__pycache__/`); a later process loads it in a fraction of a second. The compile
itself takes a minute or more on a small machine, which is why `./dev.sh setup` does it once
(`python -m core.kernels`), and why `esaco` says so when it must compile anyway.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable

# The kernels called from Python (the others are compiled into these): what `warm_up` loads.
ENTRY = (
    "core.colony.run_iterations",
    "core.colony.heuristic_rows",
    "core.colony.cells_of",
    "core.grid_jit.reachable",
    "core.geometry_jit.segment_free",
    "core.geometry_jit.polyline_free",
    "core.smoothing._prune",
    "core.smoothing._subdivide",
    "core.smoothing._tighten",
    "core.taut._solve_bends",
    "core.taut._segment_distances",
    "core.taut._nearest_edges",
    "core.taut._nearest_edge_nb",
    "core.taut._side_codes",
    "core.taut._first_hit_nb",
    "core.taut.ant_signatures",
)

# Called with one line when `core.planners.warm_up` is about to compile kernels (a new machine,
# or changed sources); the `esaco` command sets it to print on stderr. None: say nothing.
notify: Callable[[str], None] | None = None


def missing() -> list[str]:
    """The kernels of ENTRY with no compiled code on disk for their current source.

    Reads numba's cache index the way numba does (its `_load_index`, an internal but long-stable
    method: an index written for another version of the source counts as missing). A kernel
    whose index cannot be read counts as missing too."""
    out = []
    for full in ENTRY:
        mod_name, name = full.rsplit(".", 1)
        disp = getattr(importlib.import_module(mod_name), name, None)
        if disp is None:
            continue  # renamed: not this list's business to fail
        try:
            index = disp._cache._cache_file._load_index()
        except Exception:  # noqa: BLE001 - any failure to read means "will compile"
            index = {}
        if not index:
            out.append(full)
    return out


def main(argv: list[str] | None = None) -> int:
    """Compile (or load) every kernel now: `python -m core.kernels` (`./dev.sh setup` runs it
    with --if-missing, which only loads numba to find that nothing is missing)."""
    import time

    argv = sys.argv[1:] if argv is None else argv
    todo = missing()
    if not todo and "--if-missing" in argv:
        return 0
    t0 = time.perf_counter()
    if todo:
        print(f"compiling {len(todo)} numba kernels (once per machine)...", file=sys.stderr)
    from core import planners

    planners.warm_up()
    from core import colony

    # The loop's one-thread twin, for forks of a process that ran GNU OpenMP (core.jit): the
    # same signatures as the loop's, so that such a fork loads it instead of compiling it.
    serial = colony.run_iterations_serial()
    for sig in colony.run_iterations.signatures:
        serial.compile(sig)
    left = missing()
    print(
        f"numba kernels ready in {time.perf_counter() - t0:.1f} s"
        + (f"; still not cached: {', '.join(left)}" if left else ""),
        file=sys.stderr,
    )
    return 1 if left else 0


if __name__ == "__main__":
    sys.exit(main())
