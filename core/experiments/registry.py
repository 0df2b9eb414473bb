"""Lazy factories for the baseline and peer planners (registered into `core.planners.PLANNERS`).

Each factory imports its module only when a planner is made, so `import core.planners` stays
light (no mealpy, no OMPL).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

METAHEURISTICS = ("ga", "pso", "gwo", "woa")
OMPL_PLANNERS = ("ompl-rrtconnect", "ompl-rrtstar", "ompl-bitstar")


def _lazy(module: str, cls: str, *args) -> Callable[[], object]:
    def make():
        return getattr(importlib.import_module(module), cls)(*args)

    return make


FACTORIES: dict[str, Callable[[], object]] = {
    **{
        n: _lazy("core.experiments.metaheuristics", "MetaheuristicPlanner", n)
        for n in METAHEURISTICS
    },
    **{n: _lazy("core.experiments.ompl_peers", "OmplPlanner", n) for n in OMPL_PLANNERS},
}


def register_all(register: Callable[[str, Callable[[], object]], None]) -> None:
    """Register every planner of this package with `core.registry.register` (passed in, so
    this package does not import the registry that imports it)."""
    for name, factory in FACTORIES.items():
        register(name, factory)
