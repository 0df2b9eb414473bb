#!/usr/bin/env python3
"""Arm benchmark: the cost of the arm's allowed-cell mask (once per scenario geometry, then read
from the disk cache) and of a full plan (planner + arm stage) on the three paper scenes.

    nice -n 10 .venv/bin/python scripts/bench_arm.py [--runs 15] [--algorithm esaco]
    nice -n 10 .venv/bin/python scripts/bench_arm.py --arm [--runs 10]
    nice -n 10 .venv/bin/python scripts/bench_arm.py --urdf [--runs 5]

Prints Markdown tables (the ones in docs/benchmarks.md, "The arm"). Nothing is asserted: the
machines are shared and noisy. The mask is measured in a fresh temporary cache folder.

`--arm` times the arm stage alone in a warm process: everything `core.pipeline.run` does after
the planner returns (`core.arm.pipeline.follow_result`, then `core.pipeline.finish`: IK, timing,
the whole-arm check, energy, grasp, then the board's motion with its approach, return and
check), each scene planned once and warmed once, then `--runs` times, as the median of
`time.process_time()` and of the wall clock, beside the planner's `runtime_s`.

`--urdf` times the arm stage of the URDF arms' scenes (UR5, Panda, SO-100) the same way, with
the whole-arm check as it runs (exact mesh distances only where their box lower bounds leave the
answer open, `core.arm.urdf.UrdfCollision.sweep`) and with every sample measured exactly
(`core.arm.urdf.BOUND_PAYS = inf`), run alternately; the path, the hit and the least clearance must be the
same both ways (the script says so, or stops).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

SCENES = ["paper-3-obstacles", "paper-scenario-1", "paper-scenario-2"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=15, help="seeds per scene (default 15)")
    ap.add_argument("--algorithm", default="esaco")
    ap.add_argument("--arm", action="store_true", help="time the arm stage alone (warm)")
    ap.add_argument("--urdf", action="store_true", help="the URDF arms' arm stage, A/B")
    args = ap.parse_args()
    if args.arm:
        return arm_stage(args.runs, args.algorithm)
    if args.urdf:
        return urdf_stage_ab(args.runs)
    os.environ["ESACO_CACHE"] = tempfile.mkdtemp(prefix="esaco-bench-arm-")

    from core import planners
    from core import scenario as sc
    from core.arm import mask
    from core.arm.scene import scene_of

    planners.warm_up()
    t0 = time.perf_counter()
    import fcl  # noqa: F401
    import pinocchio  # noqa: F401
    import pymunk  # noqa: F401
    import toppra  # noqa: F401

    imports = time.perf_counter() - t0
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}; {args.runs} seeds; {time.strftime('%Y-%m-%d')}; "
        f"importing fcl, toppra, pinocchio, pymunk: {imports:.2f} s\n"
    )
    print("| scene | free cells | allowed | mask, first / s | mask, from disk / s |")
    print("|---|---:|---:|---:|---:|")
    rows = []
    for name in SCENES:
        s = sc.load(ROOT / "scenarios" / f"{name}.toml")
        p = planners.make_problem(s)  # computes the mask (fresh cache) and the grid
        first = p.arm_mask_s
        mask._MEMORY.clear()
        t1 = time.perf_counter()
        allowed, _ = mask.grid_mask(scene_of(s), p.checker)
        disk = time.perf_counter() - t1
        point = planners.make_problem(s, arm=False)
        print(
            f"| {name} | {int(point.grid.free.sum()):,} | {int(allowed.sum()):,} | {first:.2f} | {disk:.3f} |"
        )
        rows.append((name, s))
    print()
    print(
        f"| scene | {args.algorithm} time / s | arm stage / s | successes | length / cm | "
        "duration / s | energy / J | min clearance / cm |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for name, s in rows:
        rs = [planners.plan(s, args.algorithm, seed=k) for k in range(1, args.runs + 1)]
        ok = [r for r in rs if r.success]

        def med(f, pool=ok):
            vals = [f(r) for r in pool]
            return statistics.median(vals) if vals else float("nan")

        print(
            f"| {name} | {med(lambda r: r.runtime_s, rs):.3f} | {med(lambda r: r.extra['arm_s'], rs):.3f} | "
            f"{len(ok)}/{len(rs)} | {med(lambda r: r.path_length * 100):.2f} | "
            f"{med(lambda r: r.extra['duration_s']):.3f} | {med(lambda r: r.extra['energy_j']):.2f} | "
            f"{min((r.extra['min_clearance_cm'] for r in ok), default=float('nan')):.3f} |"
        )
        for r in rs:
            if not r.success:
                print(f"  seed {r.seed}: {r.message}", file=sys.stderr)
    return 0


def arm_stage(runs: int, algorithm: str) -> int:
    """The warm arm stage on each paper scene: median CPU and wall seconds of `runs` runs."""
    from core import pipeline, planners
    from core import scenario as sc
    from core.arm import pipeline as arm_pipeline
    from core.arm.scene import scene_of

    load = os.getloadavg()
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}; {time.strftime('%Y-%m-%d %H:%M')}; load average "
        f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; {runs} warm runs per scene\n"
    )
    print(
        f"| scene | {algorithm} runtime_s | arm stage CPU / s | arm stage wall / s | "
        "of which the motion / s | motion |"
    )
    print("|---|---:|---:|---:|---:|---|")
    for name in SCENES:
        s = sc.load(ROOT / "scenarios" / f"{name}.toml")
        scene = scene_of(s)
        problem = planners.make_problem(s, scene=scene)
        result = planners.get_planner(algorithm).solve(problem, s.planner.seed, s.planner)
        pipeline.finish(scene, arm_pipeline.follow_result(problem, result, scene))  # warm
        cpu, wall, motion = [], [], []
        for _ in range(runs):
            c0, w0 = time.process_time(), time.perf_counter()
            pr = pipeline.finish(scene, arm_pipeline.follow_result(problem, result, scene))
            cpu.append(time.process_time() - c0)
            wall.append(time.perf_counter() - w0)
            motion.append(pr.motion_s)
        print(
            f"| {name} | {result.runtime_s:.3f} | {statistics.median(cpu):.3f} | "
            f"{statistics.median(wall):.3f} | {statistics.median(motion):.3f} | "
            f"{'verified' if pr.motion is not None else pr.why_no_motion} |"
        )
    return 0


URDF_SCENES = ["ur5-pick-place", "ur5-mesh-cell", "panda-shelf", "so100-desk"]


def urdf_stage_ab(runs: int) -> int:
    """The warm arm stage of each URDF scene, its whole-arm check with lower bounds (as it runs)
    and measured all exactly, alternately: median wall seconds of `runs` runs each."""
    import math

    from core import pipeline
    from core import scenario as sc
    from core.arm import urdf as urdf_collision

    load = os.getloadavg()
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}; {time.strftime('%Y-%m-%d %H:%M')}; load average "
        f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; {runs} warm runs per scene and way\n"
    )
    print("| scene | arm stage, all exact / s | as it runs / s | ratio | same answer |")
    print("|---|---:|---:|---:|---|")
    pays = urdf_collision.BOUND_PAYS
    for name in URDF_SCENES:
        s = sc.load(ROOT / "scenarios" / f"{name}.toml")
        pipeline.run(s, seed=1)  # warm
        times: dict[str, list[float]] = {"exact": [], "bounds": []}
        keys: dict[str, set] = {"exact": set(), "bounds": set()}
        for _ in range(runs):
            for way, value in (("exact", math.inf), ("bounds", pays)):
                urdf_collision.BOUND_PAYS = value
                pr = pipeline.run(s, seed=1)
                x = pr.result.extra
                times[way].append(x["arm_s"])
                keys[way].add(
                    (x.get("arm_collision_free"), x.get("min_clearance_cm"), x.get("duration_s"))
                )
        urdf_collision.BOUND_PAYS = pays
        same = keys["exact"] == keys["bounds"] and len(keys["exact"]) == 1
        a, b = statistics.median(times["exact"]), statistics.median(times["bounds"])
        print(f"| {name} | {a:.3f} | {b:.3f} | {b / a:.2f} | {'yes' if same else 'NO'} |")
        if not same:
            print(f"{name}: the answers differ: {keys}", file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
