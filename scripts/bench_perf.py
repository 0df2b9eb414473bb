#!/usr/bin/env python3
"""Speed benchmark: every row of the speed targets (docs/benchmarks.md, "Speed targets"), each the
median of several runs, beside references measured in the same run, so that figures from two
machines can be compared through their references.

    .venv/bin/python scripts/bench_perf.py            # --runs 5 (process rows), --seeds 9
    .venv/bin/python scripts/bench_perf.py --quick    # fewer runs, no app rows

Rows and how each is measured:
- whole-process `esaco check` / `esaco plan` on the paper scene: wall time of the real command,
  one process each (subprocess), after one unmeasured run that fills the caches (arm mask,
  numba's disk cache): cold caches are excluded. The commands and their references run in turn,
  round after round (`paired_process_times`), so that a minute of load from another process on
  the machine falls on all of them alike. Beside them, the wall time of `python -c pass` and of
  `python -c "import numpy"` (what any Python tool pays) and, from a probe process that does what
  the command does with a clock between stages, the breakdown: interpreter start, imports (the
  command's modules, numba and its kernels loaded from disk, the arm stage's libraries), grid
  (the scenario's grid with the arm's cells, mask read from disk), planner (the planning half:
  ESACO's run and the checks of the arm's ends), the arm stage (IK, timing, whole-arm collision,
  energy) and the motion (the board's motion, verified).
- planner rows, in one warm process: ESACO's own `runtime_s` (median over seeds of each seed's
  least of REPS = 3 runs), beside A* on
  the same grid (scipy's Dijkstra, `astar`) and OMPL's RRTConnect with path simplification
  (`ompl-rrtconnect`, the same exact checker).
- grid rows: the grid build (free cells, moves, exact tests near the boxes) and the walk from the
  start that answers "is the goal reachable", median of several builds.
- ESACO at 0.25 cm against 1 cm: the same seeds 1-5 at both spacings, each seed's runs on the
  two grids in turn (`paired_times`), so that a minute of load falls on both; beside it the
  ratio against the point row (seeds 1-9, measured minutes earlier), as the row read before.
- the terminal app (skipped with --quick or when the app cannot be driven headless), started
  as a script file as `esaco-tui` is: from the key that starts a run (ctrl+r pressed as soon as
  the app is up) to the result row in Table 4, in a Textual pilot (the app's own worker), and the
  app's ESACO `runtime_s` over the CLI's for the same seeds 1-6, one run each, three sessions of
  each in turn (all their runs pooled; the first row and the open time are medians of the
  sessions): the CLI's
  as `esaco plan --algorithm esaco --seed 1 --runs 6 --json` reports them, in a fresh process as
  the app is; beside them the same seeds in this warm process (as the ESACO `runtime_s` row).
- the app's planning process without the app (`PlanningProcess`, even with --quick): its ESACO
  `runtime_s` over the CLI's for the same seeds 1-6, a fresh process of each, three rounds in
  turn; apart from the app's own screen, which shares the cores with it in the row above.
Nothing here is asserted (timing tests flake on shared machines); the load average before and
after is printed with the figures.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper-3-obstacles.toml"
LARGE = ROOT / "scenarios" / "large-cell.toml"
PY = sys.executable
REPS = 3  # runs of each seed in the planner rows; the least is kept
ESACO = [PY, "-m", "esaco_tui.cli"]


def load() -> str:
    a, b, c = os.getloadavg()
    return f"{a:.2f} {b:.2f} {c:.2f}"


def med(xs) -> float:
    return statistics.median(xs) if xs else float("nan")


# ------------------------------------------------------------------ whole processes


def bench_env(**extra: str) -> dict:
    """The environment of every measured process."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    # as on a person's machine: Python keeps the project's bytecode (a shell that says not to
    # would have each measured process compile the project's sources again)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    env.update(extra)
    return env


def _timed(cmd: list[str], env: dict) -> tuple[float, float]:
    """Wall and CPU (user + system of the child) of one run of `cmd`."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed: {p.stderr.strip()[-300:]}")
    return wall, r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime


def paired_process_times(cmds: dict[str, list[str]], runs: int) -> dict[str, dict]:
    """For each named command, the median wall and CPU of `runs` runs after one unmeasured run;
    the commands run in turn, round after round (a, b, c, a, b, c, ...)."""
    env = bench_env()
    for cmd in cmds.values():
        subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, check=False)
    got: dict[str, list[tuple[float, float]]] = {k: [] for k in cmds}
    for _ in range(runs):
        for k, cmd in cmds.items():
            got[k].append(_timed(cmd, env))
    return {
        k: {"wall": med([w for w, _ in v]), "cpu": med([c for _, c in v]), "runs": runs}
        for k, v in got.items()
    }


PROBE = r"""
import json, os, sys, time
t_main = time.monotonic()
what, path, spawned = sys.argv[1], sys.argv[2], float(sys.argv[3])
t_start = t_main - spawned  # from the parent's spawn to here (CLOCK_MONOTONIC is system-wide)
t0 = time.perf_counter()
from esaco_tui import cli  # noqa: F401  (what `esaco` imports before parsing)
from core.lazy import lazy_numpy_extras
lazy_numpy_extras()  # as `esaco` does first
from esaco_tui.cli_common import load_scenario
from core import pipeline, planners
from core.arm import kinematics, mask, pipeline as arm_pipeline  # noqa: F401 (check's too)
if what == "plan":
    from core import colony, smoothing  # noqa: F401
    planners.warm_up()  # numba and its kernels from disk
    arm_pipeline.preload()  # the arm stage's libraries
t1 = time.perf_counter()
s = load_scenario(path)
problem = planners.make_problem(s)
t2 = time.perf_counter()
out = {"start": t_start, "imports": t1 - t0, "grid": t2 - t1}
if what == "plan":
    planned = pipeline.plan_half(s)
    t3 = time.perf_counter()
    r = arm_pipeline.follow_result(planned.problem, planned.result, planned.scene)
    t4 = time.perf_counter()
    pr = pipeline.finish(planned.scene, r)
    t5 = time.perf_counter()
    out.update(planner=t3 - t2, runtime_s=planned.result.runtime_s, arm=t4 - t3, motion=t5 - t4)
    out["ok"] = bool(pr.result.success and pr.motion is not None)
else:
    problem.grid.connected(problem.start_cell, problem.goal_cell)
    t3 = time.perf_counter()
    out["grid"] = t3 - t1
out["total"] = time.monotonic() - spawned
print(json.dumps(out))
"""


def breakdown(what: str, scenario: Path, runs: int) -> dict:
    env = bench_env()

    def cmd():
        return [PY, "-c", PROBE, what, str(scenario), repr(time.monotonic())]

    subprocess.run(cmd(), cwd=ROOT, env=env, capture_output=True, check=False)
    rows = []
    for _ in range(runs):
        p = subprocess.run(cmd(), cwd=ROOT, env=env, capture_output=True, text=True, check=False)
        if p.returncode != 0:
            raise SystemExit(f"probe {what} failed: {p.stderr.strip()[-300:]}")
        rows.append(json.loads(p.stdout.splitlines()[-1]))
    if what == "plan" and not all(r["ok"] for r in rows):
        raise SystemExit("probe plan: a run found no path or no motion")
    return {k: med([r[k] for r in rows]) for k in rows[0] if k != "ok"}


# ------------------------------------------------------------------ in one process


def planner_times(s, algorithm: str, seeds, arm: bool, reps: int = REPS) -> dict:
    from core import planners

    problem = planners.make_problem(s, arm=arm)
    planner = planners.get_planner(algorithm)
    res, cpu, wall = [], [], []
    for seed in seeds:
        # each seed REPS times, its least time kept (as timeit does): this VM's steal time swings
        # single runs by up to 2x; the same seed gives the same path every time
        best_wall = best_cpu = float("inf")
        for _ in range(reps):
            c0 = time.process_time()  # all threads of this process: robust to a busy host
            r = planner.solve(problem, seed, s.planner)
            best_cpu = min(best_cpu, time.process_time() - c0)
            best_wall = min(best_wall, r.runtime_s)
        res.append(r)
        cpu.append(best_cpu)
        wall.append(best_wall)
    return _summary(res, cpu, wall)


def _summary(res, cpu, wall) -> dict:
    """A planner row's figures from each seed's last result and least CPU and wall times."""
    ok = [r for r in res if r.success]
    return {
        "time": med(wall),
        "cpu": med(cpu),
        "length": med([r.path_length * 100 for r in ok]) if ok else float("nan"),
        "ok": f"{len(ok)}/{len(res)}",
        "walls": wall,
    }


def paired_times(pair, algorithm: str, seeds, arm: bool, reps: int = REPS) -> tuple[dict, dict]:
    """`planner_times` of two scenes, measured in the same minutes: for each seed, its runs on
    the two scenes in turn (a, b, a, b, ...), each run's least time kept. A burst of load on
    this VM then falls on both scenes alike, which a ratio of the two needs; measured minutes
    apart, and over other seeds, the ratio swung with the load of each minute."""
    from core import planners

    problems = [planners.make_problem(s, arm=arm) for s in pair]
    planner = planners.get_planner(algorithm)
    for s, problem in zip(pair, problems):
        planner.solve(problem, 0, s.planner)  # the grid's per-problem tables, off the clock
    runs = [{"res": [], "cpu": [], "wall": []} for _ in pair]
    for seed in seeds:
        best = [[float("inf"), float("inf")] for _ in pair]
        last = [None] * len(pair)
        for _ in range(reps):
            for i, (s, problem) in enumerate(zip(pair, problems)):
                c0 = time.process_time()
                r = planner.solve(problem, seed, s.planner)
                best[i][0] = min(best[i][0], time.process_time() - c0)
                best[i][1] = min(best[i][1], r.runtime_s)
                last[i] = r
        for i in range(len(pair)):
            runs[i]["res"].append(last[i])
            runs[i]["cpu"].append(best[i][0])
            runs[i]["wall"].append(best[i][1])
    a, b = (_summary(run["res"], run["cpu"], run["wall"]) for run in runs)
    return a, b


def grid_times(s, runs: int, arm: bool = False) -> dict:
    """Median time of the grid build plus the walk from the start (a fresh grid each run)."""
    import numpy as np

    from core import planners
    from core.grid import build_grid

    problem = planners.make_problem(s, arm=arm)  # the checker (and mask) as the planners see them
    ws = s.workspace
    allowed = None
    if arm:
        from core.arm.mask import grid_mask
        from core.arm.scene import scene_of

        allowed, _ = grid_mask(scene_of(s), planners.BoxChecker.for_scenario(s))
    ts, cpu = [], []
    for _ in range(runs):
        t0, c0 = time.perf_counter(), time.process_time()
        g = build_grid(ws.min, ws.max, ws.resolution, problem.checker, allowed=allowed)
        g.reachable(g.attach(np.asarray(s.start.position), "start"), compiled=True)
        ts.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return {
        "time": med(ts),
        "cpu": med(cpu),
        "cells": problem.grid.n_cells,
        "free": int(problem.grid.free.sum()),
    }


def with_resolution(s, cm: float):
    import dataclasses

    return dataclasses.replace(s, workspace=dataclasses.replace(s.workspace, resolution=cm * 0.01))


# ------------------------------------------------------------------ the terminal app

# Run as a script file, as `.venv/bin/esaco-tui` is: its top imports the app, and
# multiprocessing's spawn would run it again in the app's planning child if the app let it
# (esaco_tui/data/planning.py); a `python -c` probe would never show that cost.
APP_PROBE = r"""
import asyncio, json, shutil, sys, tempfile, time
t_open = time.perf_counter()
from esaco_tui.app import EsacoApp  # the console script's top line
from pathlib import Path


def run():
    src = Path(sys.argv[1]); runs = int(sys.argv[2])
    tmp = Path(tempfile.mkdtemp()); path = tmp / src.name; shutil.copy(src, path)
    from textual.widgets import DataTable, Input, SelectionList
    from esaco_tui.data.document import ScenarioDocument
    out = {}

    async def go():
        app = EsacoApp(ScenarioDocument.open(path), record_dir=str(tmp / "rec"))
        async with app.run_test(size=(120, 40)) as pilot:
            await pilot.pause()
            out["open"] = time.perf_counter() - t_open
            sl = app.query_one("#planners", SelectionList)
            sl.deselect_all(); sl.select("esaco")
            app.query_one("#runs-per-planner", Input).value = str(runs)
            table = app.query_one("#table4", DataTable)
            t0 = time.perf_counter()
            await pilot.press("ctrl+r")
            while table.row_count < 1:
                await pilot.pause(0.005)
            out["first_row"] = time.perf_counter() - t0
            while table.row_count < runs or app.query_one("#run").disabled:
                await pilot.pause(0.25)
            out["runtime_s"] = [r.result.runtime_s for r in app.runs_tab.runs]
            out["seeds"] = [r.result.seed for r in app.runs_tab.runs]
    asyncio.run(go())
    print(json.dumps(out))


if __name__ == "__main__":
    run()
"""


# The app against `esaco plan`: rounds of both in turn, seeds 1..APP_SEEDS in each.
APP_ROUNDS = 3
APP_SEEDS = 6


def cli_runtimes(env: dict, runs: int = APP_SEEDS, warm: bool = True) -> list[float] | str:
    """`runtime_s` of seeds 1..runs as `esaco plan --json` reports them, in one fresh process
    (after one unmeasured run with `warm`, as every process row), ESACO on the paper scene."""
    cmd = [*ESACO, "plan", str(PAPER), "--algorithm", "esaco", "--seed", "1", "--runs", str(runs)]
    cmd.append("--json")
    if warm:
        subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, check=False, timeout=600)
    p = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    rows = [json.loads(line) for line in p.stdout.splitlines() if line.startswith("{")]
    if p.returncode != 0 or len(rows) != runs:
        return (p.stderr.strip().splitlines() or ["failed"])[-1][:160]
    return [r["runtime_s"] for r in rows]


@functools.cache
def _app_probe() -> Path:
    """APP_PROBE as a script file, written once a run."""
    probe = Path(tempfile.mkdtemp(prefix="esaco-bench-")) / "esaco_tui_probe.py"
    probe.write_text(APP_PROBE)
    return probe


def app_rows(runs: int, env: dict | None = None, warm: bool = True) -> dict | str:
    """One app session (after one unmeasured one, with `warm`): its open time, ctrl+r to the
    first row, and the `runtime_s` of seeds 1..runs."""
    env = env or bench_env()
    cmd = [PY, str(_app_probe()), str(PAPER), str(runs)]
    if warm:
        subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, check=False, timeout=600)
    p = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    if p.returncode != 0:
        return (p.stderr.strip().splitlines() or ["failed"])[-1][:160]
    return json.loads(p.stdout.splitlines()[-1])


PROCESS_PROBE = r"""
import json, sys
from core import scenario
from esaco_tui.data.planning import PlanningProcess
s = scenario.load(sys.argv[1])
pp = PlanningProcess()
pp.start(s)
out = [pp.plan(s, "esaco", seed).result.runtime_s for seed in range(1, int(sys.argv[2]) + 1)]
pp.close()
print(json.dumps(out))
"""


def process_and_cli(env: dict, rounds: int = APP_ROUNDS, runs: int = APP_SEEDS):
    """The app's planning process driven without the app (`PlanningProcess`, a fresh one each
    round) and `esaco plan --json` in turn, seeds 1..runs each: (every `runtime_s` of the one,
    of the other), or a line saying what failed."""
    proc_t, cli_t = [], []
    for r in range(rounds):
        p = subprocess.run(
            [PY, "-c", PROCESS_PROBE, str(PAPER), str(runs)],
            cwd=ROOT,
            env=env,
            capture_output=True,
            text=True,
            timeout=600,
        )
        if p.returncode != 0:
            return (p.stderr.strip().splitlines() or ["failed"])[-1][:160]
        proc_t += json.loads(p.stdout.splitlines()[-1])
        cli = cli_runtimes(env, runs, warm=r == 0)
        if not isinstance(cli, list):
            return cli
        cli_t += cli
    return proc_t, cli_t


def app_and_cli(env: dict, rounds: int = APP_ROUNDS, runs: int = APP_SEEDS):
    """The app and `esaco plan --json` in turn, `rounds` times, seeds 1..runs each (one
    process each): (the app's open and first-row times, medians over the rounds, and every
    `runtime_s`; the CLI's every `runtime_s`), or a line saying what failed in place of
    either. In turn, so that a slow minute falls on both."""
    opens, firsts, app_t, cli_t = [], [], [], []
    for r in range(rounds):
        app = app_rows(runs, env, warm=r == 0)
        if not isinstance(app, dict):
            return app, None
        opens.append(app["open"])
        firsts.append(app["first_row"])
        app_t += app["runtime_s"]
        pooled = {"open": med(opens), "first_row": med(firsts), "runtime_s": app_t}
        cli = cli_runtimes(env, runs, warm=r == 0)
        if not isinstance(cli, list):
            return pooled, cli
        cli_t += cli
    return pooled, cli_t


# ------------------------------------------------------------------ main


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5, help="runs per whole-process row (default 5)")
    ap.add_argument("--seeds", type=int, default=9, help="seeds per planner row (default 9)")
    ap.add_argument("--quick", action="store_true", help="3 runs, 3 seeds, no app rows")
    args = ap.parse_args()
    if args.quick:
        args.runs, args.seeds = 3, 3
    sys.path.insert(0, str(ROOT))
    os.chdir(ROOT)

    import numba

    from core import planners
    from core import scenario as sc

    start_load = load()
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    print(
        f"machine: {platform.machine()} {platform.processor() or ''} {cores} cores, Python "
        f"{platform.python_version()}, numba {numba.__version__}, "
        f"ants on {planners.default_threads()} thread(s); {time.strftime('%Y-%m-%d %H:%M')} UTC"
    )
    print(f"load average (1, 5, 15 min) at start: {start_load}\n")

    rows: list[tuple[str, str, str, str]] = []  # what, figure, target, references

    # whole processes
    procs = paired_process_times(
        {
            "pass": [PY, "-c", "pass"],
            "numpy": [PY, "-c", "import numpy"],
            "check": [*ESACO, "check", str(PAPER)],
            "plan": [*ESACO, "plan", str(PAPER)],
        },
        args.runs,
    )
    pass_, numpy_, check, plan = (procs[k] for k in ("pass", "numpy", "check", "plan"))
    ref_proc = f"python -c pass {pass_['wall']:.3f} s; import numpy {numpy_['wall']:.3f} s"
    bc = breakdown("check", PAPER, args.runs)
    bp = breakdown("plan", PAPER, args.runs)
    rows.append(
        (
            "`esaco plan` paper scene, whole process (one process), wall",
            f"{plan['wall']:.2f} s (cpu {plan['cpu']:.2f} s)",
            "≤ 1.0 s",
            f"{ref_proc}; {args.runs} runs in turn with the others",
        )
    )
    rows.append(
        (
            "`esaco check`, whole process, wall",
            f"{check['wall']:.2f} s (cpu {check['cpu']:.2f} s)",
            "≤ 0.3 s",
            ref_proc,
        )
    )

    # the terminal app
    app, cli_cold = (None, None) if args.quick else app_and_cli(bench_env())
    alone = process_and_cli(bench_env())  # the planning process without the app's screen
    paper = sc.load(PAPER)
    # one run per seed, as the app makes them: like with like (the least of 3 would favour the CLI)
    cli_esaco = planner_times(paper, "esaco", range(1, APP_SEEDS + 1), arm=True, reps=1)
    if isinstance(app, dict):
        rows.append(
            (
                "first plan after `esaco-tui` opens (key to row in Table 4)",
                f"{app['first_row']:.2f} s",
                "≤ 1.0 s",
                f"app open {app['open']:.2f} s; medians of {APP_ROUNDS} sessions",
            )
        )
    ratio_what = (
        f"app's ESACO time / CLI's ESACO time, same seeds 1-{APP_SEEDS}, {APP_ROUNDS} rounds in"
        " turn (`esaco plan --json`; fresh processes both)"
    )
    if isinstance(app, dict) and isinstance(cli_cold, list):
        a_med, c_med = med(app["runtime_s"]), med(cli_cold)
        refs = ["medians of runtime_s"]
        refs.append(
            f"over the same seeds in one warm process {a_med / cli_esaco['time']:.2f}"
            f" ({a_med:.4f} / {cli_esaco['time']:.4f} s)"
        )
        rows.append(
            (
                ratio_what,
                f"{a_med / c_med:.2f} ({a_med:.4f} / {c_med:.4f} s)",
                "≤ 1.1",
                "; ".join(refs),
            )
        )
    elif isinstance(app, dict):
        rows.append((ratio_what, f"not measured: esaco plan: {cli_cold}", "≤ 1.1", ""))
    if not isinstance(app, dict):
        why = "skipped (--quick)" if args.quick else f"not measured: {app}"
        rows.append(
            ("first plan after `esaco-tui` opens (key to row in Table 4)", why, "≤ 1.0 s", "")
        )
        rows.append((ratio_what, why, "≤ 1.1", ""))

    alone_what = (
        f"the app's planning process alone (`PlanningProcess`) / CLI, ESACO `runtime_s`, same"
        f" seeds 1-{APP_SEEDS}, {APP_ROUNDS} rounds in turn"
    )
    if isinstance(alone, tuple):
        p_med, c_med = med(alone[0]), med(alone[1])
        rows.append((alone_what, f"{p_med / c_med:.2f} ({p_med:.4f} / {c_med:.4f} s)", "≤ 1.1", ""))
    else:
        rows.append((alone_what, f"not measured: {alone}", "≤ 1.1", ""))

    # planners on the paper scene
    seeds = range(1, args.seeds + 1)
    es_point = planner_times(paper, "esaco", seeds, arm=False)
    es_arm = planner_times(paper, "esaco", seeds, arm=True)
    a_point = planner_times(paper, "astar", [1], arm=False)
    a_arm = planner_times(paper, "astar", [1], arm=True)
    ompl_point = planner_times(paper, "ompl-rrtconnect", range(1, 4), arm=False)
    rows.append(
        (
            "ESACO `runtime_s`, paper scene, m=30 N=50, point / arm",
            f"{es_point['time']:.4f} / {es_arm['time']:.4f} s "
            f"(cpu {es_point['cpu']:.4f} / {es_arm['cpu']:.4f} s)",
            "≤ 0.010 / 0.015 s",
            f"A* {a_point['time']:.4f} / {a_arm['time']:.4f} s; RRTConnect+simplify (point) {ompl_point['time']:.4f} s",
        )
    )

    # grids
    fine = with_resolution(paper, 0.25)
    g_fine = grid_times(fine, args.runs)
    g_one = grid_times(paper, args.runs)
    a_fine = planner_times(fine, "astar", [1], arm=False)
    rows.append(
        (
            f"grid build at 0.25 cm ({g_fine['cells'] / 1e6:.2f} M cells)",
            f"{g_fine['time']:.3f} s (cpu {g_fine['cpu']:.3f} s)",
            "≤ 0.5 s",
            f"at 1 cm {g_one['time']:.3f} s; A* on the 0.25 cm grid {a_fine['time']:.3f} s",
        )
    )
    fine_seeds = range(1, min(args.seeds, 5) + 1)
    # the same seeds at the two spacings, their runs in turn (`paired_times`)
    es_one, es_fine = paired_times((paper, fine), "esaco", fine_seeds, arm=False)
    per_seed = med([f / c for f, c in zip(es_fine["walls"], es_one["walls"])])
    # the paper's beta at every spacing (beta_scale = "none"): the 1/h^2 walk, for reference
    fixed = fine.with_planner(beta_scale="none")
    es_fixed = planner_times(fixed, "esaco", fine_seeds, arm=False)
    rows.append(
        (
            f"ESACO at 0.25 cm / at 1 cm (point, seeds 1-{len(fine_seeds)}, run in turn)",
            f"{es_fine['time'] / es_one['time']:.1f}x ({es_fine['time']:.3f} / {es_one['time']:.4f} s;"
            f" cpu {es_fine['cpu'] / es_one['cpu']:.1f}x; per seed {per_seed:.1f}x)",
            "≤ 8x",
            f"against the point row's {es_point['time']:.4f} s {es_fine['time'] / es_point['time']:.1f}x; "
            f"A* {a_fine['time'] / a_point['time']:.1f}x; path {es_fine['length']:.2f} / {es_one['length']:.2f} cm;"
            f' with beta_scale = "none" {es_fixed["time"] / es_one["time"]:.1f}x ({es_fixed["time"]:.3f} s,'
            f" {es_fixed['length']:.2f} cm)",
        )
    )

    # the large cell
    large = sc.load(LARGE)
    g_large = grid_times(large, args.runs)
    es_large = planner_times(large, "esaco", range(1, min(args.seeds, 5) + 1), arm=False)
    a_large = planner_times(large, "astar", [1], arm=False)
    o_large = planner_times(large, "ompl-rrtconnect", range(1, 4), arm=False)
    rows.append(
        (
            f"1 m x 1 m x 0.6 m cell at 1 cm ({g_large['cells']:,} cells), 40 boxes: grid + ESACO",
            f"{g_large['time'] + es_large['time']:.2f} s ({g_large['time']:.2f} + {es_large['time']:.2f};"
            f" cpu {g_large['cpu'] + es_large['cpu']:.2f} s)",
            "≤ 1.0 s",
            f"A* {a_large['time']:.2f} s ({a_large['length']:.1f} cm, ESACO {es_large['length']:.1f} cm); "
            f"RRTConnect+simplify {o_large['time']:.3f} s ({o_large['length']:.1f} cm)",
        )
    )

    print(
        "cpu: user + system time of the run, all its threads (what it costs when nothing waits).\n"
    )
    print("| what | measured (median) | target | references, same run |")
    print("|---|---:|---:|---|")
    for what, fig, target, ref in rows:
        print(f"| {what} | {fig} | {target} | {ref} |")
    print()
    print(f"Whole-process breakdown (median of {args.runs} probe runs, s; caches warm):\n")
    print("| command | interpreter start | imports | grid | planner | arm stage | motion | total |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    print(
        f"| `esaco check` | {bc['start']:.3f} | {bc['imports']:.3f} | {bc['grid']:.3f} | - | - |"
        f" - | {bc['total']:.3f} |"
    )
    print(
        f"| `esaco plan` | {bp['start']:.3f} | {bp['imports']:.3f} | {bp['grid']:.3f} |"
        f" {bp['planner']:.3f} (ESACO {bp['runtime_s']:.3f}) | {bp['arm']:.3f} |"
        f" {bp['motion']:.3f} | {bp['total']:.3f} |"
    )
    print()
    print(
        f"Successes: ESACO point {es_point['ok']}, arm {es_arm['ok']}, 0.25 cm {es_fine['ok']}, "
        f"large cell {es_large['ok']}; RRTConnect paper {ompl_point['ok']}, large {o_large['ok']}."
    )
    print(f"load average (1, 5, 15 min) at end: {load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
