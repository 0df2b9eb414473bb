"""`esaco plan SCENARIO`: plan one or more runs and print a table or JSON (docs/cli.md).

Exit status: 0 every run found a path; 1 a run found no path (with the reason); 2 bad input.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys

from core.registry import planner_names
from esaco_tui.cli_common import CliError, check_run_bounds, load_scenario


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "plan", help="plan a path for a scenario and print the result table (or JSON)"
    )
    p.add_argument("scenario", help="scenario file (TOML, esaco-scenario/1)")
    p.add_argument(
        "--algorithm",
        "-a",
        metavar="NAME",
        help=f"planner: {', '.join(planner_names())} (default: the scenario's)",
    )
    p.add_argument("--seed", type=int, help="first seed (default: the scenario's)")
    p.add_argument("--runs", type=int, default=1, help="runs with seeds seed..seed+N-1 (default 1)")
    p.add_argument(
        "--heuristic", choices=("goal", "paper"), help="override the scenario's heuristic"
    )
    p.add_argument("--ants", type=int, help="override the number of ants m")
    p.add_argument("--iterations", type=int, help="override the number of iterations N")
    p.add_argument(
        "--budget",
        type=float,
        metavar="SECONDS",
        help="anytime colony (esaco, esaco-fast): search until SECONDS, keep the best verified path",
    )
    p.add_argument(
        "--json", action="store_true", help="print one JSON object per run, one per line"
    )
    p.add_argument(
        "--record",
        metavar="FILE.rrd",
        help="record every run into a Rerun file (open it with `rerun FILE.rrd`)",
    )
    p.set_defaults(run=run)


def _positive(name: str, v: int | None) -> None:
    if v is not None and v < 1:
        raise CliError(f"esaco plan: --{name} must be at least 1, got {v}")


def run(args: argparse.Namespace) -> int:
    for name in ("runs", "ants", "iterations"):
        _positive(name, getattr(args, name))
    if args.seed is not None and args.seed < 0:
        raise CliError(f"esaco plan: --seed must be >= 0, got {args.seed}")
    if args.algorithm is not None and args.algorithm not in planner_names():
        known = ", ".join(planner_names())
        raise CliError(f"esaco plan: unknown algorithm {args.algorithm!r}; known: {known}")
    s = load_scenario(args.scenario)
    overrides = {
        k: getattr(args, k)
        for k in ("heuristic", "ants", "iterations")
        if getattr(args, k) is not None
    }
    if args.algorithm:
        overrides["algorithm"] = args.algorithm
    if args.budget is not None:
        if not (0 < args.budget <= 3600):
            raise CliError(
                f"esaco plan: --budget must be in (0, 3600] seconds, got {args.budget:g}"
            )
        overrides["budget_s"] = float(args.budget)
    if overrides:
        s = s.with_planner(**overrides)
    first = s.planner.seed if args.seed is None else args.seed
    check_run_bounds(args, s, first)  # the resource bounds with the flags applied (exit 2)
    show_progress = sys.stderr.isatty() and not args.json
    results = []
    recorder = _recorder(args.record, s)
    try:
        _plan_runs(args, s, first, show_progress, results, recorder)
    finally:
        if recorder is not None:
            recorder.close()
    failed = [r for r in results if not r.success]
    for r in failed[:3]:
        print(f"esaco: {args.scenario}: seed {r.seed}: {r.message}", file=sys.stderr)
    return 1 if failed else 0


def _recorder(path: str | None, s):
    """The `--record` file, opened (one-line error if it cannot be written), or None."""
    if path is None:
        return None
    from core.recording import Recorder, RecordingError

    try:
        recorder = Recorder(path, name=f"esaco plan {s.name}")
    except RecordingError as e:
        raise CliError(f"esaco plan: --record {e}") from None
    recorder.cell(s)
    return recorder


def _plan_runs(args, s, first, show_progress, results, recorder) -> None:
    from core import pipeline
    from core.planners import Cancelled
    from esaco_tui.cli_common import check_interrupted, interrupted, release_collector

    if not args.json:
        _header(s)
    for i in range(args.runs):
        seed = first + i
        if show_progress:
            print(
                f"\r  run {i + 1}/{args.runs} (seed {seed}) ...",
                end="",
                file=sys.stderr,
                flush=True,
            )
        try:  # Ctrl-C stops the colony at its next block even if fcl swallowed it
            pr = pipeline.run(s, seed=seed, cancel=interrupted)
        except Cancelled:
            raise KeyboardInterrupt from None
        check_interrupted()  # and the runs after this one, whichever stage it came in
        release_collector()  # the libraries are loaded: the later runs collect as usual
        r = pr.result
        results.append(r)
        if recorder is not None:
            recorder.plan(r, s)
        if show_progress:
            print("\r\033[K", end="", file=sys.stderr, flush=True)
        if args.json:
            d = pr.to_json()
            d["scenario"] = s.name
            d["scenario_file"] = str(args.scenario)
            print(json.dumps(d, separators=(",", ":")), flush=True)
        else:
            _row(i + 1, r)
    if not args.json:
        _summary(results)


def _header(s) -> None:
    ws = s.workspace
    p = s.planner
    print(
        f"scenario {s.name}: {len(s.obstacles)} obstacles, grid {ws.resolution * 100:g} cm, clearance "
        f"{ws.clearance * 100:g} cm; {p.algorithm} m={p.ants} N={p.iterations} heuristic={p.heuristic}"
    )
    print(
        f"{'run':>4} {'seed':>5}  {'success':<8}{'length/cm':>10} {'time/s':>8} {'iter-to-best':>13}  collision"
        f"  {'arm':<5}{'clear/cm':>9} {'dur/s':>6} {'energy/J':>9} {'arm/s':>6}"
    )


def _row(i: int, r) -> None:
    length = f"{r.path_length * 100:10.3f}" if math.isfinite(r.path_length) else f"{'-':>10}"
    collision = "no" if r.collision_free else ("-" if len(r.path) == 0 else "YES")
    print(
        f"{i:>4} {r.seed:>5}  {'yes' if r.success else 'no':<8}{length} {r.runtime_s:8.3f} "
        f"{r.iterations_to_best:>13}  {collision:<9}{_arm_columns(r)}"
    )


def _arm_columns(r) -> str:
    """The arm stage's columns (core.arm): whole-arm collision, clearance, duration, energy."""
    e = r.extra
    if "arm_collision_free" not in e:
        return ""
    free = e["arm_collision_free"]
    arm = "-" if free is None else ("clear" if free else "HIT")

    def num(key: str, width: int, fmt: str) -> str:
        v = e.get(key)
        return f"{'-':>{width}}" if v is None else f"{v:{width}{fmt}}"

    return (
        f"{arm:<5}{num('min_clearance_cm', 9, '.3f')} {num('duration_s', 6, '.3f')} "
        f"{num('energy_j', 9, '.2f')} {num('arm_s', 6, '.2f')}"
    )


def _summary(results) -> None:
    ok = [r for r in results if r.success]
    print(f"successes {len(ok)}/{len(results)}", end="")
    if ok:
        lengths = [r.path_length * 100 for r in ok]
        times = [r.runtime_s for r in results]
        sd = statistics.stdev(lengths) if len(lengths) > 1 else 0.0
        tsd = statistics.stdev(times) if len(times) > 1 else 0.0
        print(
            f"; length/cm min {min(lengths):.3f} mean {statistics.fmean(lengths):.3f} "
            f"median {statistics.median(lengths):.3f} std {sd:.3f}; time/s mean {statistics.fmean(times):.3f} "
            f"median {statistics.median(times):.3f} std {tsd:.3f}"
        )
    else:
        print()
