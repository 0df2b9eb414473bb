"""Importing toppra without paying for matplotlib's pyplot, and scipy without numpy's f2py.

toppra imports `matplotlib.pyplot` at module level (toppra.algorithm.algorithm, for its plotting
helpers, which the arm stage never calls); that import alone costs about a third of a second,
more than all of toppra's own modules, and the matplotlib package under it a third of that again
(its rc settings, colour maps and font-pattern parser). `toppra()` first registers both as lazy
modules with the standard library's `importlib.util.LazyLoader`: the real matplotlib and pyplot,
each executed on the first attribute anyone reads from it (a plot in `esaco bench` still works
as before; `import matplotlib.pyplot as plt` reads the package's `pyplot`, which is let through
unloaded). Nothing is replaced or stubbed.

`lazy_numpy_extras()` does the same for numpy.f2py and numpy.testing. numpy itself loads its
submodules on first use, but scipy's vendored array-api-compat layer runs `from numpy import *`,
which reads every name of numpy's `__all__` and so imports both (f2py brings charset_normalizer,
importlib.metadata and a Fortran parser): about 0.1 s of the first scipy import, which numba makes
on its first kernel (scipy.linalg's BLAS). The `esaco` program calls it first thing.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import sys


class _SpecThrough(importlib.util._LazyModule):
    def __getattribute__(self, attr):
        if attr == "__spec__":
            return object.__getattribute__(self, "__dict__")["__spec__"]
        return super().__getattribute__(attr)


class _Matplotlib(_SpecThrough):
    """The lazy matplotlib package: its lazy `pyplot` is read without loading the package."""

    def __getattribute__(self, attr):
        if attr == "pyplot":
            d = object.__getattribute__(self, "__dict__")
            if attr in d:
                return d[attr]
        return super().__getattribute__(attr)


NUMPY_EXTRAS = ("numpy.f2py", "numpy.testing")


def lazy_numpy_extras() -> None:
    """Register numpy.f2py and numpy.testing to load on first use (see above)."""
    for name in NUMPY_EXTRAS:
        _lazy(name)


def lazy_pyplot() -> None:
    """Register matplotlib.pyplot, and matplotlib itself unless it is imported already, to load
    on first use (no-op if pyplot is imported already)."""
    if "matplotlib.pyplot" in sys.modules:
        return
    if "matplotlib" in sys.modules:
        _lazy("matplotlib.pyplot")
        return
    spec = importlib.util.find_spec("matplotlib")  # a top-level name: found, not imported
    if spec is None or spec.loader is None or spec.submodule_search_locations is None:
        return
    sub = importlib.machinery.PathFinder.find_spec(
        "matplotlib.pyplot", spec.submodule_search_locations
    )
    if sub is None or sub.loader is None:
        return
    package = _lazy_from_spec(spec, _Matplotlib)
    pyplot = _lazy_from_spec(sub, _SpecThrough)
    object.__setattr__(package, "pyplot", pyplot)


def _lazy(name: str) -> None:
    """Register module `name` (its package imported as usual) to execute on first attribute
    read; a no-op if it is imported already or cannot be found."""
    if name in sys.modules:
        return
    spec = importlib.util.find_spec(name)  # imports the package itself (numpy)
    if spec is None or spec.loader is None:
        return
    module = _lazy_from_spec(spec, _SpecThrough)
    # What a normal import would do: the package names its submodule.
    package, _, child = name.rpartition(".")
    setattr(sys.modules[package], child, module)


def _lazy_from_spec(spec, cls):
    """The module of `spec`, in sys.modules, to execute on its first attribute read."""
    loader = importlib.util.LazyLoader(spec.loader)
    spec.loader = loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    loader.exec_module(module)
    # Python 3.11's import statement reads `__spec__` of a module already in sys.modules, which
    # would load a LazyLoader module at once; let that one attribute through unloaded.
    module.__class__ = cls
    return module


def toppra():
    """The toppra package, imported with a lazy pyplot."""
    if "toppra" not in sys.modules:
        lazy_pyplot()
    import toppra as ta

    return ta
