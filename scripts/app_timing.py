"""Time ESACO in the terminal app against the CLI, for the same seeds in the same minutes.

    python scripts/app_timing.py [SCENARIO] [--seeds 1..10] [--rounds 2]

Each round runs `esaco plan SCENARIO --algorithm esaco --runs N --json` in a fresh process, then
the same seeds in `esaco-tui` driven headless (`App.run_test`, the real screen, ctrl+r), and
reads `runtime_s` from both. It also reports the time from the app's start (before it is
constructed) to the first row of Table 4, with ESACO and one run, caches warm. Prints medians and
the ratio app/CLI. A benchmark, never a test: wall-clock figures depend on the machine's load.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def cli_times(scenario: str, first: int, n: int) -> dict[int, float]:
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "esaco_tui.cli",
            "plan",
            scenario,
            "--algorithm",
            "esaco",
            "--seed",
            str(first),
            "--runs",
            str(n),
            "--json",
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    rows = [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]
    return {r["seed"]: r["runtime_s"] for r in rows}


async def app_times(scenario: str, first: int, n: int, at_once: bool) -> tuple[dict, dict]:
    """(runtime_s per seed, times): the times are from constructing the app to the planning
    process being warm ("ready"), and from ctrl+r to the first row of Table 4 ("keys_to_row").
    With `at_once`, ctrl+r is pressed as soon as the app is up, without waiting for the warm-up
    ("open_to_row": from constructing the app to the first row)."""
    t0 = time.perf_counter()
    from textual.widgets import DataTable, Input, SelectionList

    from esaco_tui.app import EsacoApp
    from esaco_tui.data.document import ScenarioDocument

    doc = ScenarioDocument.open(scenario)
    doc.set_text("planner.seed", str(first))
    app = EsacoApp(doc, record_dir="recordings")
    times: dict[str, float] = {}
    async with app.run_test(size=(120, 40)) as pilot:
        runs = app.runs_tab
        sl = app.query_one("#planners", SelectionList)
        sl.deselect_all()
        sl.select("esaco")
        app.query_one("#runs-per-planner", Input).value = str(n)
        if not at_once:
            while runs.planner_ready is None:
                await asyncio.sleep(0.005)
            times["ready"] = time.perf_counter() - t0
        k = time.perf_counter()
        await pilot.press("ctrl+r")
        table = app.query_one("#table4", DataTable)
        while table.row_count < 1:
            await asyncio.sleep(0.005)
        times["keys_to_row"] = time.perf_counter() - k
        times["open_to_row"] = time.perf_counter() - t0
        while table.row_count < n:
            await asyncio.sleep(0.02)
        runtimes = {r.result.seed: r.result.runtime_s for r in runs.runs}
    return runtimes, times


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scenario", nargs="?", default=str(REPO / "scenarios/paper-3-obstacles.toml"))
    ap.add_argument("--first", type=int, default=1)
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--rounds", type=int, default=2)
    args = ap.parse_args()
    cli_all, app_all, keys, ready, at_once = [], [], [], [], []
    for rnd in range(args.rounds):
        cli = cli_times(args.scenario, args.first, args.runs)
        app, t = asyncio.run(app_times(args.scenario, args.first, args.runs, at_once=False))
        _, t_once = asyncio.run(app_times(args.scenario, args.first, 1, at_once=True))
        keys.append(t["keys_to_row"])
        ready.append(t["ready"])
        at_once.append(t_once["open_to_row"])
        seeds = sorted(set(cli) & set(app))
        for s in seeds:
            cli_all.append(cli[s])
            app_all.append(app[s])
        print(
            f"round {rnd + 1}: CLI median {statistics.median(cli.values()):.4f} s, "
            f"app median {statistics.median(app.values()):.4f} s; app warm "
            f"{t['ready']:.2f} s after it was built, ctrl+r to the first row "
            f"{t['keys_to_row']:.2f} s; pressed at once: first row {t_once['open_to_row']:.2f} s"
        )
        print("  seed  cli_s   app_s")
        for s in seeds:
            print(f"  {s:4d}  {cli[s]:.4f}  {app[s]:.4f}")
    med = statistics.median
    print(
        f"median runtime_s over {len(cli_all)} pairs: CLI {med(cli_all):.4f} s, app "
        f"{med(app_all):.4f} s, ratio app/CLI {med(app_all) / med(cli_all):.2f}; "
        f"median of per-seed ratios {med(a / c for a, c in zip(app_all, cli_all)):.2f}"
    )
    print(
        f"first plan: ctrl+r to the first Table 4 row {med(keys):.2f} s (planner warm, "
        f"{med(ready):.2f} s after opening); ctrl+r at once: {med(at_once):.2f} s from opening; "
        f"load {os.getloadavg()[0]:.2f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
