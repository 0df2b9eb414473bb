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

MODULES = ("core.geometry_jit", "core.grid_jit", "core.colony", "core.smoothing")

# Called with one line when `core.planners.warm_up` is about to compile kernels (a new machine,
# or changed sources); the `esaco` command sets it to print on stderr. None: say nothing.
notify: Callable[[str], None] | None = None


def _dispatchers(module):
    from numba.core.registry import CPUDispatcher

    for name, obj in vars(module).items():
        if isinstance(obj, CPUDispatcher) and getattr(obj, "__module__", None) == module.__name__:
            yield name, obj


def missing() -> list[str]:
    """The kernels (module.function) with no compiled code on disk for their current source.

    Reads numba's cache index the way numba does (its `_load_index`, an internal but long-stable
    method: an index written for another version of the source counts as missing). A kernel
    whose index cannot be read counts as missing too."""
    out = []
    for mod_name in MODULES:
        module = importlib.import_module(mod_name)
        for name, disp in _dispatchers(module):
            try:
                index = disp._cache._cache_file._load_index()
            except Exception:  # noqa: BLE001 - any failure to read means "will compile"
                index = {}
            if not index:
                out.append(f"{mod_name}.{name}")
    return out


def main() -> int:
    """Compile (or load) every kernel now: `python -m core.kernels` (run by `./dev.sh setup`)."""
    import time

    todo = missing()
    t0 = time.perf_counter()
    if todo:
        print(f"compiling {len(todo)} numba kernels (once per machine)...", file=sys.stderr)
    from core import planners

    planners.warm_up()
    left = missing()
    print(
        f"numba kernels ready in {time.perf_counter() - t0:.1f} s"
        + (f"; still not cached: {', '.join(left)}" if left else ""),
        file=sys.stderr,
    )
    return 1 if left else 0


if __name__ == "__main__":
    sys.exit(main())
