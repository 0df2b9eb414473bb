"""The paper's experiments and the peer comparisons behind `esaco bench` (issue 7).

- `registry`: the names of the baseline and peer planners, registered lazily in
  `core.planners.PLANNERS` (their libraries are imported only when one is made);
- `metaheuristics`: GA, PSO, GWO and WOA from mealpy on a K-waypoint encoding of a path;
- `ompl_peers`: OMPL's RRTConnect, RRT* and BIT* with exact motion checking and simplification;
- `runner`: the sweep (tasks, process pool or Dask, progress), `tables`, `plots`, `paper` (the
  published numbers), `bench` (the whole run: tables, plots and report in one directory).

Nothing here is imported by `import core`; heavy libraries are imported inside functions.
"""
