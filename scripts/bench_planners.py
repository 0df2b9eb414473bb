#!/usr/bin/env python3
"""Planner benchmark: median time and length of each planner on the three paper scenes, and how
ESACO's time grows with the grid (1, 0.5, 0.25 cm on the paper scene).

    ./dev.sh bench                 # or: .venv/bin/python scripts/bench_planners.py [--runs 15]

Prints Markdown tables (the ones in docs/benchmarks.md). Times are wall-clock medians of the
planner's own `runtime_s` in a warm process (the compiled kernels loaded and the grid built
before the first timed run); the grid build is reported on its own and the arm stage, which runs
after the planner, is not timed here (scripts/bench_arm.py). Planning uses the arm's allowed
cells and tool boxes (the product's default) and, for comparison with the paper's problem, the
gripper point alone. Nothing here is asserted: these machines are shared and noisy.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from core import planners  # noqa: E402
from core import scenario as sc  # noqa: E402

SCENES = ["paper-3-obstacles", "paper-scenario-1", "paper-scenario-2"]
ALGORITHMS = ["astar", "aco", "eaco", "esaco"]


def measure(s: sc.Scenario, algorithm: str, runs: int, arm: bool) -> dict:
    problem = planners.make_problem(s, arm=arm)
    planner = planners.get_planner(algorithm)
    results = [planner.solve(problem, seed, s.planner) for seed in range(1, runs + 1)]
    ok = [r for r in results if r.success]
    return {
        "time": statistics.median(r.runtime_s for r in results),
        "length": statistics.median(r.path_length * 100 for r in ok) if ok else float("nan"),
        "ok": len(ok),
        "n": len(results),
        "grid_s": problem.grid_s,
        "cells": problem.grid.n_cells,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=15, help="seeds per planner and scene (default 15)")
    ap.add_argument("--grid-runs", type=int, default=5, help="seeds per grid size (default 5)")
    args = ap.parse_args()
    planners.warm_up()
    print(
        f"machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}; "
        f"{args.runs} seeds per cell; {time.strftime('%Y-%m-%d')}\n"
    )
    for heuristic, arm in (("goal", True), ("goal", False), ("paper", False)):
        what = "the arm's cells and tool boxes" if arm else "the gripper point only (`arm=False`)"
        print(f'### heuristic = "{heuristic}", {what}\n')
        print("| scene | planner | median time / s | median length / cm | successes |")
        print("|---|---|---:|---:|---:|")
        for name in SCENES:
            s = sc.load(ROOT / "scenarios" / f"{name}.toml").with_planner(heuristic=heuristic)
            for alg in ALGORITHMS:
                if alg == "astar" and heuristic == "paper":
                    continue
                m = measure(s, alg, 1 if alg == "astar" else args.runs, arm)
                print(
                    f"| {name} | {alg} | {m['time']:.4f} | {m['length']:.2f} | {m['ok']}/{m['n']} |",
                    flush=True,
                )
        print()
    print("### ESACO and the grid size (paper scene, heuristic goal, gripper point only)\n")
    print(
        "| resolution / cm | cells | grid build / s | median ESACO time / s | median length / cm | successes |"
    )
    print("|---:|---:|---:|---:|---:|---:|")
    base = sc.load(ROOT / "scenarios" / "paper-3-obstacles.toml")
    for res_cm in (1.0, 0.5, 0.25):
        from dataclasses import replace

        s = replace(base, workspace=replace(base.workspace, resolution=res_cm / 100))
        m = measure(s, "esaco", args.grid_runs, arm=False)
        print(
            f"| {res_cm:g} | {m['cells']:,} | {m['grid_s']:.2f} | {m['time']:.3f} | {m['length']:.2f} | "
            f"{m['ok']}/{m['n']} |",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
