"""`esaco bench`: the paper's experiments (Tables 4-8) and the peer comparisons, in one run."""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from pathlib import Path

from esaco_tui.cli_common import CliError, check_interrupted, load_scenario

DEFAULT_SCENES = ("paper-3-obstacles", "paper-scenario-1", "paper-scenario-2")


def _default_scenarios() -> list[str]:
    here = Path(__file__).resolve().parents[1] / "scenarios"
    return [str(here / f"{n}.toml") for n in DEFAULT_SCENES]


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "bench",
        help="reproduce the paper's tables and compare every planner",
        description=(
            "Run ACO, EACO, ESACO (both heuristics), GA/PSO/GWO/WOA, A* and OMPL on the same "
            "scenes with the same collision checker and length metric; write Markdown and CSV "
            "tables, PNG plots and report.md to --out. The first scene is the paper scene "
            "(Tables 4-6, sensitivity), the others are its scenarios 1 and 2 (Tables 7, 8)."
        ),
    )
    p.add_argument(
        "--scenarios",
        nargs="+",
        metavar="FILE",
        help="scenario files (default: the paper scene, scenario 1, scenario 2)",
    )
    p.add_argument("--runs", type=int, help="seeds per row (default 15; 2 with --quick)")
    p.add_argument(
        "--out", default="bench-results", help="output directory (default bench-results)"
    )
    p.add_argument("--quick", action="store_true", help="a small sweep (CI smoke test, ~1 min)")
    p.add_argument(
        "--workers",
        type=int,
        help="worker processes (default: the CPU count; 0 runs everything in this process)",
    )
    p.add_argument("--dask", metavar="ADDRESS", help="run the sweep on this Dask scheduler")
    p.add_argument("--seed", type=int, default=1, help="first seed (default 1)")
    p.add_argument("--no-plots", action="store_true", help="tables only")
    p.add_argument(
        "--planners",
        metavar="A,B,...",
        help="only these planners' runs (e.g. astar,astar-taut,lazy-theta,esaco-fast,esaco)",
    )
    p.add_argument(
        "--from-runs",
        metavar="FILE",
        help="remake tables, plots and report from an earlier run's runs.jsonl (same options)",
    )
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if args.runs is not None and args.runs < 1:
        raise CliError(f"esaco bench: --runs must be >= 1, got {args.runs}")
    if args.workers is not None and args.workers < 0:
        raise CliError(f"esaco bench: --workers must be >= 0, got {args.workers}")
    if args.seed < 0:
        raise CliError(f"esaco bench: --seed must be >= 0, got {args.seed}")
    if args.workers is not None and args.dask:
        raise CliError("esaco bench: give --workers or --dask, not both")
    files = args.scenarios or _default_scenarios()
    scenarios = [load_scenario(f) for f in files]
    names = [s.name for s in scenarios]
    if len(set(names)) != len(names):
        raise CliError(f"esaco bench: two scenarios share a name ({', '.join(names)})")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise CliError(f"esaco bench: --out {out}: exists and is not a directory")
    from core.experiments.bench import BenchConfig, build_tasks, run_bench
    from core.experiments.runner import ProgressBar

    cfg = BenchConfig.make(scenarios, runs=args.runs, seed=args.seed, quick=args.quick)
    if args.planners:
        from core.planners import planner_names

        chosen = tuple(a.strip() for a in args.planners.split(",") if a.strip())
        unknown = [a for a in chosen if a not in planner_names()]
        if unknown or not chosen:
            raise CliError(f"esaco bench: --planners: unknown planner {(unknown or [''])[0]!r}")
        cfg.algorithms = chosen
    command = "esaco bench " + " ".join(shlex.quote(a) for a in sys.argv[2:])
    n_tasks = len(build_tasks(cfg))
    shown = ProgressBar(n_tasks)

    def bar(done, total, task) -> None:
        shown(done, total, task)
        check_interrupted()  # a Ctrl-C an fcl callback swallowed in a run here (--workers 0)

    records = _read_runs(args.from_runs, n_tasks) if args.from_runs else None
    try:
        outcome = run_bench(
            cfg,
            out,
            workers=args.workers if args.workers is not None else (os.cpu_count() or 1),
            dask=args.dask,
            progress=bar,
            command=command.strip(),
            plots=not args.no_plots,
            records=records,
        )
    except (OSError, TimeoutError) as e:
        where = (
            f"--dask {args.dask}"
            if args.dask and not getattr(e, "filename", None)
            else (getattr(e, "filename", None) or out)
        )
        raise CliError(f"esaco bench: {where}: {getattr(e, 'strerror', None) or e}") from None
    what = (
        f"tables and plots remade from {args.from_runs} ({len(outcome.records)} runs)"
        if args.from_runs
        else f"{len(outcome.records)} runs in {outcome.seconds:.0f} s"
    )
    print(f"esaco bench: {what}; wrote {len(outcome.files)} files to {out}/ (see {out}/report.md)")
    for n in outcome.notes:
        print(f"note: {n}")
    return 0


def _read_runs(path: str, expected: int) -> list[dict]:
    import json

    try:
        lines = Path(path).read_text().splitlines()
    except OSError as e:
        raise CliError(f"esaco bench: --from-runs {path}: {e.strerror}") from None
    records = []
    for i, line in enumerate(lines, 1):
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError as e:
            raise CliError(f"esaco bench: {path}:{i}: not a JSON record ({e.msg})") from None
    if len(records) != expected:
        raise CliError(
            f"esaco bench: {path}: {len(records)} runs, but these options make {expected}"
            " (give the options of the run that wrote it)"
        )
    return records
