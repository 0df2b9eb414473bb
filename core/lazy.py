"""Importing toppra without paying for matplotlib's pyplot.

toppra imports `matplotlib.pyplot` at module level (toppra.algorithm.algorithm, for its plotting
helpers, which the arm stage never calls); that import alone costs about a third of a second,
more than all of toppra's own modules. `toppra()` first registers pyplot as a lazy module with
the standard library's `importlib.util.LazyLoader`: the real pyplot, executed on the first
attribute anyone reads from it (a plot in `esaco bench` still works as before). Nothing is
replaced or stubbed.
"""

from __future__ import annotations

import importlib.util
import sys


class _SpecThrough(importlib.util._LazyModule):
    def __getattribute__(self, attr):
        if attr == "__spec__":
            return object.__getattribute__(self, "__dict__")["__spec__"]
        return super().__getattribute__(attr)


def lazy_pyplot() -> None:
    """Register matplotlib.pyplot to load on first use (no-op if it is already imported)."""
    name = "matplotlib.pyplot"
    if name in sys.modules:
        return
    spec = importlib.util.find_spec(name)  # imports the matplotlib package itself (light)
    if spec is None or spec.loader is None:
        return
    loader = importlib.util.LazyLoader(spec.loader)
    spec.loader = loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    loader.exec_module(module)
    # Python 3.11's import statement reads `__spec__` of a module already in sys.modules, which
    # would load a LazyLoader module at once; let that one attribute through unloaded.
    module.__class__ = _SpecThrough
    # What a normal import would do: the package names its submodule.
    sys.modules["matplotlib"].pyplot = module


def toppra():
    """The toppra package, imported with a lazy pyplot."""
    if "toppra" not in sys.modules:
        lazy_pyplot()
    import toppra as ta

    return ta
