"""A planner that fails inside the planning process, as a buggy new planner would. Imported as a
plugin (`EsacoApp(plugins=...)`): it registers itself in the app's process and in the planning
process."""

from __future__ import annotations

from core import planners


class ExplodingPlanner:
    def solve(self, problem, seed, config=None, progress=None, cancel=None):
        if progress:
            progress(1, 10, float("inf"))
        raise RuntimeError("the pheromone matrix caught fire")


planners.PLANNERS["exploding"] = ExplodingPlanner
