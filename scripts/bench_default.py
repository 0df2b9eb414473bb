#!/usr/bin/env python3
"""The default planner's median time over A*'s, in the same run, on the three paper scenes at
1 cm and 0.25 cm (point planning, `arm=False`; `--arm`: with the arm's allowed cells and tool
boxes, the product's default), idle and with one core kept busy by a spinning child process
(started and ended by this script).

    .venv/bin/python scripts/bench_default.py [--runs 7] [--arm] [--grids 1,0.25]

Each seed runs A* then the default in turn, so a burst of load falls on both; medians of the
planners' own runtime_s. Nothing is asserted: the machine is shared and noisy.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from core import anyangle, planners  # noqa: E402
from core import scenario as sc  # noqa: E402

SCENES = ("paper-3-obstacles", "paper-scenario-1", "paper-scenario-2")


def ratios(runs: int, arm: bool, grids: list[float]) -> list[tuple]:
    rows = []
    for name in SCENES:
        base = sc.load(ROOT / "scenarios" / f"{name}.toml")
        for res_cm in grids:
            s = replace(base, workspace=replace(base.workspace, resolution=res_cm / 100))
            p = planners.make_problem(s, arm=arm)
            a, f = planners.get_planner("astar"), planners.get_planner(sc.DEFAULT_ALGORITHM)
            ta, tf, lf = [], [], []
            for seed in range(1, runs + 1):
                ta.append(a.solve(p, seed, s.planner).runtime_s)
                r = f.solve(p, seed, s.planner)
                tf.append(r.runtime_s)
                lf.append(r.path_length * 100)
            ma, mf = statistics.median(ta), statistics.median(tf)
            rows.append((name, res_cm, ma, mf, mf / ma, statistics.median(lf)))
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--arm", action="store_true", help="the arm's cells and tool boxes")
    ap.add_argument("--grids", default="1,0.25", help="grid spacings in cm (default 1,0.25)")
    args = ap.parse_args()
    grids = [float(g) for g in args.grids.split(",")]
    anyangle.warm_up()
    for busy in (False, True):
        spin = None
        if busy:
            spin = subprocess.Popen([sys.executable, "-c", "while 1: pass"])
        try:
            rows = ratios(args.runs, args.arm, grids)
        finally:
            if spin is not None:
                spin.kill()
                spin.wait()
        what = "the arm's cells and tool boxes" if args.arm else "gripper point"
        print(f"\n{'one core busy' if busy else 'idle'}, {what} ({args.runs} seeds)\n")
        print("| scene | grid/cm | A* median/ms | default median/ms | default / A* | length/cm |")
        print("|---|---:|---:|---:|---:|---:|")
        for name, res, ma, mf, ratio, length in rows:
            print(
                f"| {name} | {res:g} | {ma * 1000:.2f} | {mf * 1000:.2f} | {ratio:.2f} | {length:.3f} |"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
