#!/usr/bin/env python3
"""Where ESACO's `runtime_s` goes: the planner's CPU time per run split into its parts.

    .venv/bin/python scripts/bench_colony.py                  # seeds 1-9, point and arm, 1 cm
    .venv/bin/python scripts/bench_colony.py --fine           # and 0.25 cm (point and arm)
    .venv/bin/python scripts/bench_colony.py --json out.json  # the raw figures as well
    .venv/bin/python scripts/bench_colony.py --wall --reps 7  # the parts in wall time

In one warm process (kernels loaded, grids built before the first timed run), each seed's
`AntColonyPlanner.solve` on the paper scene (m = 30, N = 50) is timed in CPU time of the whole
process (`time.process_time`: every thread, so waiting on a busy machine does not count; with
`--reps R` each seed runs R times and its run of least CPU time counts, the one least disturbed by
other work sharing the caches and cores), and its parts are timed around their calls: the compiled loop (`colony.run_iterations`), the final path
(`smoothing.taut_final`), the exact check of it (`finish`); the rest is set-up and bookkeeping.
Also printed: wall time (`runtime_s`), the median path length and the successes. Medians over the
seeds. Run it from a checkout (PYTHONPATH) to compare two trees in the same minutes; nothing is
asserted. With --wall every part and the run are timed by the wall clock instead (the run of
least wall time per seed counts): on GNU OpenMP, numba's layer in such a process, the idle worker
spins through the serial parts, so their CPU time counts two threads where one works.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import sys
import time
from pathlib import Path

# ESACO_TREE: time another checkout's code (A/B in the same minutes) with this script.
ROOT = Path(os.environ.get("ESACO_TREE") or Path(__file__).resolve().parents[1])
sys.path.insert(0, str(ROOT))

from core import colony, planners, smoothing, taut  # noqa: E402
from core import scenario as sc  # noqa: E402

PARTS = ("loop", "final", "corridors", "check")


class Timer:
    """Time spent inside a wrapped function, summed per run: CPU time of the whole process
    (`time.process_time`), or wall time with --wall (`time.perf_counter`). On GNU OpenMP, whose
    idle worker spins, the CPU time of the serial parts after the loop counts that worker too."""

    def __init__(self, clock=time.process_time) -> None:
        self.clock = clock
        self.acc = dict.fromkeys(PARTS, 0.0)

    def wrap(self, part: str, fn):
        def inner(*a, **k):
            c0 = self.clock()
            try:
                return fn(*a, **k)
            finally:
                self.acc[part] += self.clock() - c0

        return inner


def scene(name: str, cm: float) -> sc.Scenario:
    s = sc.load(ROOT / "scenarios" / f"{name}.toml")
    if cm != 1.0:
        s = dataclasses.replace(s, workspace=dataclasses.replace(s.workspace, resolution=cm / 100))
    return s


def measure(s: sc.Scenario, arm: bool, seeds, timer: Timer, reps: int = 1) -> dict:
    problem = planners.make_problem(s, arm=arm)
    planner = planners.get_planner("esaco")
    planner.solve(problem, 0, s.planner)  # anything per problem is paid before the clock
    runs: dict[int, list[dict]] = {seed: [] for seed in seeds}
    for _ in range(reps):  # seeds in turn, so a burst of load hits every seed alike
        for seed in seeds:
            timer.acc = dict.fromkeys(PARTS, 0.0)
            c0 = timer.clock()
            r = planner.solve(problem, seed, s.planner)
            cpu = timer.clock() - c0
            row = {"cpu": cpu, "wall": r.runtime_s, "ok": r.success, "length": r.path_length * 100}
            row.update(timer.acc)
            row["rest"] = cpu - sum(timer.acc.values())
            runs[seed].append(row)
    # Per seed the run of least CPU time (the one least disturbed by other work on the machine),
    # then the median over seeds.
    rows = [min(rs, key=lambda r: r["cpu"]) for rs in runs.values()]
    med = {k: statistics.median(r[k] for r in rows) for k in ("cpu", "wall", *PARTS, "rest")}
    ok = [r["length"] for r in rows if r["ok"]]
    med["length"] = statistics.median(ok) if ok else float("nan")
    med["ok"] = f"{len(ok)}/{len(rows)}"
    med["cells"] = problem.grid.n_cells
    return med


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=9, help="seeds 1..N (default 9)")
    ap.add_argument("--scene", default="paper-3-obstacles")
    ap.add_argument("--fine", action="store_true", help="also at 0.25 cm")
    ap.add_argument("--no-arm", action="store_true", help="the gripper point only")
    ap.add_argument("--reps", type=int, default=1, help="runs per seed; the least CPU counts")
    ap.add_argument("--json", help="write the medians here too")
    ap.add_argument(
        "--wall", action="store_true", help="time the parts (and the run) in wall time, not CPU"
    )
    args = ap.parse_args()
    planners.warm_up()
    timer = Timer(time.perf_counter if args.wall else time.process_time)
    colony.run_iterations = timer.wrap("loop", colony.run_iterations)
    smoothing.taut_final = timer.wrap("final", smoothing.taut_final)
    planners.finish = timer.wrap("check", planners.finish)
    taut.Corridors.offer = timer.wrap("corridors", taut.Corridors.offer)
    seeds = range(1, args.seeds + 1)
    a = os.getloadavg()
    print(
        f"tree {ROOT}; load average {a[0]:.2f} {a[1]:.2f} {a[2]:.2f}; "
        f"threads {planners.default_threads()}; {time.strftime('%H:%M:%S')}"
    )
    clock = "wall" if args.wall else "cpu"
    print(
        f"| scene | res / cm | cells | {clock} / ms | runtime_s / ms | loop | final | corridors "
        "| check | rest | length / cm | ok |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    out = {}
    for cm in (1.0, 0.25) if args.fine else (1.0,):
        for arm in (False,) if args.no_arm else (False, True):
            m = measure(scene(args.scene, cm), arm, seeds, timer, args.reps)
            what = "arm" if arm else "point"
            out[f"{what}@{cm}"] = m
            print(
                f"| {args.scene} {what} | {cm:g} | {m['cells']:,} | {m['cpu'] * 1e3:.1f} | "
                f"{m['wall'] * 1e3:.1f} | {m['loop'] * 1e3:.1f} | {m['final'] * 1e3:.1f} | "
                f"{m['corridors'] * 1e3:.1f} | {m['check'] * 1e3:.1f} | {m['rest'] * 1e3:.1f} | {m['length']:.2f} | {m['ok']} |",
                flush=True,
            )
    a = os.getloadavg()
    print(f"load average at end {a[0]:.2f} {a[1]:.2f} {a[2]:.2f}; {time.strftime('%H:%M:%S')}")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
