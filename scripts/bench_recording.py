#!/usr/bin/env python3
"""Recording overhead: what `--record` adds to a plan of the paper scene (docs/benchmarks.md).

    .venv/bin/python scripts/bench_recording.py [--runs 15] [--samples 500]

In a warm process (kernels compiled, rerun imported): the median wall time of one ESACO plan, of
recording it (`Recorder.plan`, flushed to the file), of recording a timed trajectory of
`--samples` samples with the arm's links (FK included), and of opening and closing a file
(blueprint, footer); the file sizes. Then the whole `esaco plan` command, cold, with and without
`--record`. Medians of wall-clock times on a shared machine: nothing here is asserted.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from core import planners  # noqa: E402
from core import scenario as sc  # noqa: E402
from core.recording import Recorder, arm_link_points  # noqa: E402

PAPER = ROOT / "scenarios" / "paper-3-obstacles.toml"


def ms(xs) -> str:
    return f"{statistics.median(xs) * 1000:.1f}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=15)
    ap.add_argument("--samples", type=int, default=500)
    ap.add_argument("--cli-runs", type=int, default=5)
    args = ap.parse_args()
    s = sc.load(PAPER)
    planners.plan(s, "esaco", seed=0)  # warm: compile, build the grid
    tmp = Path(tempfile.mkdtemp(prefix="bench-rec-"))
    plan_t, rec_t, traj_t, open_t, close_t, sizes, traj_sizes = [], [], [], [], [], [], []
    n = args.samples
    t = np.linspace(0.0, 10.0, n)
    q = np.column_stack([20 * np.sin(0.3 * t + j) for j in range(6)])
    for seed in range(1, args.runs + 1):
        t0 = time.perf_counter()
        r = planners.plan(s, "esaco", seed=seed)
        plan_t.append(time.perf_counter() - t0)
        path = tmp / f"plan-{seed}.rrd"
        t0 = time.perf_counter()
        rec = Recorder(path)
        open_t.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        run = rec.plan(r, s)
        rec_t.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        rec.close()
        close_t.append(time.perf_counter() - t0)
        sizes.append(path.stat().st_size)
        tpath = tmp / f"traj-{seed}.rrd"
        with Recorder(tpath) as rec:
            t0 = time.perf_counter()
            rec.trajectory(run, t, q, links_cm=arm_link_points(s, q))
            traj_t.append(time.perf_counter() - t0)
        traj_sizes.append(tpath.stat().st_size)

    load = os.getloadavg()[0]
    print(f"warm process, {args.runs} seeds of ESACO on paper-3-obstacles (medians)")
    print(f"{os.cpu_count()} cores, load average {load:.1f} while measuring\n")
    print("| step | median time / ms |")
    print("|---|---:|")
    print(f"| plan (ESACO, m=30, N=50) | {ms(plan_t)} |")
    print(f"| open a recording (`Recorder(path)`) | {ms(open_t)} |")
    print(
        "| record the plan (cell, paths, convergence, and the joints and arm of its "
        f"{len(r.extra.get('joint_trajectory', {}).get('t_s', []))}-sample trajectory; "
        f"flushed) | {ms(rec_t)} |"
    )
    print(f"| close (final blueprint, flush, footer) | {ms(close_t)} |")
    print(f"| record a {n}-sample trajectory with the arm's links (FK) | {ms(traj_t)} |")
    print()
    print(
        f"file size: plan {statistics.median(sizes) / 1024:.0f} KiB; "
        f"{n}-sample trajectory with links {statistics.median(traj_sizes) / 1024:.0f} KiB"
    )

    esaco = str(Path(sys.executable).parent / "esaco")
    cold = {False: [], True: []}
    for i in range(args.cli_runs):
        for record in (False, True):
            cmd = [esaco, "plan", str(PAPER), "--json"]
            if record:
                cmd += ["--record", str(tmp / f"cli-{i}.rrd")]
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
            cold[record].append(time.perf_counter() - t0)
    print()
    print(f"whole command, cold, {args.cli_runs} times each (medians)\n")
    print("| command | median wall time / s |")
    print("|---|---:|")
    print(
        f"| `esaco plan scenarios/paper-3-obstacles.toml` | {statistics.median(cold[False]):.2f} |"
    )
    print(
        f"| `esaco plan scenarios/paper-3-obstacles.toml --record out.rrd` | "
        f"{statistics.median(cold[True]):.2f} |"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
