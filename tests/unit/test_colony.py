"""The colony's random streams and its threading: independent streams, same result on any threads."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from core import colony, planners
from core import scenario as sc

ROOT = Path(__file__).resolve().parents[2]


def test_ant_streams_are_uniform_and_unrelated():
    draws = np.array([colony.stream_draws(7, k, 64) for k in range(1, 401)])
    assert np.all((draws >= 0) & (draws < 1))
    assert abs(draws.mean() - 0.5) < 0.01
    # Neighbouring streams must not be shifted copies of each other (a bug seen once: streams
    # seeded linearly in the ant index replayed each other's draws one step later).
    for lag in (1, 2, 3):
        assert not np.any(draws[lag:, :-lag] == draws[:-lag, lag:])
    assert len(np.unique(draws)) == draws.size
    corr = np.corrcoef(draws[:-1].ravel(), draws[1:].ravel())[0, 1]
    assert abs(corr) < 0.02
    assert not np.array_equal(colony.stream_draws(1, 5, 8), colony.stream_draws(2, 5, 8))


def test_the_path_does_not_depend_on_the_number_of_threads():
    s = sc.load(ROOT / "scenarios" / "paper-scenario-1.toml")
    problem = planners.make_problem(s)
    for name in ("aco", "esaco"):
        one = planners.AntColonyPlanner(name, threads=1).solve(problem, 11)
        two = planners.AntColonyPlanner(name, threads=2).solve(problem, 11)
        three = planners.AntColonyPlanner(name, threads=3).solve(problem, 11)
        assert one.waypoints.tobytes() == two.waypoints.tobytes() == three.waypoints.tobytes()
        assert one.convergence.tobytes() == two.convergence.tobytes()
