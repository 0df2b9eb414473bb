"""The planner registry: name -> factory. Every list of planner names is derived from it (the CLI's
`--algorithm`, the scenario file's `[planner] algorithm`, `esaco bench`, the app's runs panel).

Light on purpose (no numpy, no compiled kernels): a factory imports its planner's module only when
a planner is made, so validating a scenario does not load the colony. `core.planners` re-exports
these names; `core.experiments.registry` registers the baselines and the OMPL peers here.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

PLANNERS: dict[str, Callable[[], object]] = {}


def register(name: str, factory: Callable[[], object]) -> None:
    """Make a planner known by name. `factory()` returns a fresh object with the members of
    `core.interfaces.Planner` (`name`, `solve`)."""
    if not isinstance(name, str) or not name or name != name.strip().lower():
        raise ValueError(f"planner name {name!r} must be a lower-case name")
    PLANNERS[name] = factory


def planner_names() -> tuple[str, ...]:
    """Every registered planner's name, in registration order (the paper's four first)."""
    return tuple(PLANNERS)


def get_planner(name: str):
    try:
        factory = PLANNERS[name]
    except KeyError:
        raise ValueError(
            f"unknown algorithm {name!r}; known: {', '.join(planner_names())}"
        ) from None
    return factory()


def lazy(module: str, attr: str, *args) -> Callable[[], object]:
    """A factory that imports `module` when it is called and returns `module.attr(*args)`."""

    def make():
        return getattr(importlib.import_module(module), attr)(*args)

    make.__qualname__ = f"lazy({module}.{attr}{args!r})"
    return make


for _n in ("aco", "eaco", "esaco"):
    register(_n, lazy("core.planners", "AntColonyPlanner", _n))
register("astar", lazy("core.planners", "GridOptimumPlanner"))
# The any-angle planners (core.anyangle): the default, and the two peers of every comparison.
register("esaco-fast", lazy("core.anyangle", "FastPlanner"))
register("astar-taut", lazy("core.anyangle", "AStarTautPlanner"))
register("lazy-theta", lazy("core.anyangle", "LazyThetaPlanner"))


def _register_experiments() -> None:
    from core.experiments import registry as experiments

    experiments.register_all(register)


_register_experiments()
