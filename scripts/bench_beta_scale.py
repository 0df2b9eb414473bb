"""ESACO at finer grids, with beta scaled to the spacing (`beta_scale = "grid"`, the default) and
with the paper's beta at every spacing (`"none"`): time and path length per scene and spacing.

    python scripts/bench_beta_scale.py [SCENARIO ...] [--cm 1,0.5,0.25] [--seeds 5] [--point]

For each scene, spacing and setting: the median over the seeds of ESACO's `runtime_s` (each seed
run twice, the lesser kept: this VM's single timings swing) and the median, least and largest
path length. A benchmark, never a test. docs/algorithm.md ("Beta and the grid spacing") quotes it.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", default=["scenarios/paper-3-obstacles.toml"])
    ap.add_argument("--cm", default="1,0.5,0.25", help="grid spacings in cm (default 1,0.5,0.25)")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--point", action="store_true", help="the gripper point (no arm mask)")
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    os.chdir(ROOT)
    from core import planners
    from core import scenario as sc

    print(
        f"{time.strftime('%Y-%m-%d %H:%M')} UTC, load {os.getloadavg()[0]:.2f}; "
        f"{'point' if args.point else 'arm'}; seeds 1-{args.seeds}\n"
    )
    print(
        "| scene | spacing | beta_scale | beta used | ESACO time | length median [least, largest] | successes |"
    )
    print("|---|---:|---|---:|---:|---|---:|")
    for path in args.scenarios:
        s0 = sc.load(path)
        for cm in (float(c) for c in args.cm.split(",")):
            ws = dataclasses.replace(s0.workspace, resolution=cm * 0.01)
            problem = planners.make_problem(
                dataclasses.replace(s0, workspace=ws), arm=not args.point
            )
            for scale in ("grid", "none"):
                cfg = dataclasses.replace(s0.planner, beta_scale=scale)
                p = planners.get_planner("esaco")
                times, lengths, ok = [], [], 0
                for seed in range(1, args.seeds + 1):
                    runs = [p.solve(problem, seed, cfg) for _ in range(2)]
                    times.append(min(r.runtime_s for r in runs))
                    r = runs[-1]
                    ok += bool(r.success)
                    if r.success:
                        lengths.append(r.path_length * 100)
                beta = planners.effective_beta(cfg, problem.grid.resolution)
                length = (
                    f"{statistics.median(lengths):.2f} [{min(lengths):.2f}, {max(lengths):.2f}] cm"
                    if lengths
                    else "-"
                )
                print(
                    f"| {Path(path).stem} | {cm:g} cm | {scale} | {beta:g} | "
                    f"{statistics.median(times):.3f} s | {length} | {ok}/{args.seeds} |",
                    flush=True,
                )
    return 0


if __name__ == "__main__":
    sys.exit(main())
