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


def load() -> bool:
    """Load every kernel of ENTRY from numba's cache, each signature this machine has compiled
    code for, without running any; whether all of them had some (False: a kernel must be
    compiled first, which only a call does: `core.planners.warm_up` then runs its tiny plans).

    This is what numba does at a kernel's first call (its dispatcher's `compile(signature)`,
    which reads the cache first), done ahead so that a plan's clock does not include it, and
    without the two tiny plans that load them otherwise (about 0.1 s of a cold `esaco plan`,
    docs/benchmarks.md). A signature cached for another CPU or another version of the source is
    not loaded (numba's own index key says so)."""
    loaded = []
    for full in ENTRY:
        mod_name, name = full.rsplit(".", 1)
        disp = getattr(importlib.import_module(mod_name), name, None)
        if disp is None:
            continue
        try:
            cache = disp._cache
            index = cache._cache_file._load_index()
            codegen = disp.targetctx.codegen()
            sigs = [k[0] for k in index if k[1:] == cache._index_key(k[0], codegen)[1:]]
        except Exception:  # noqa: BLE001 - numba internals moved: the warm-up plans do it
            return False
        if not sigs:
            return False
        loaded.append((disp, sigs))
    for disp, sigs in loaded:
        for sig in sigs:
            disp.compile(sig)
    return True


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
