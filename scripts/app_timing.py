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


async def app_times(scenario: str, first: int, n: int) -> tuple[dict[int, float], float]:
    """(runtime_s per seed, seconds from constructing the app to the first Table 4 row)."""
    t0 = time.perf_counter()
    from textual.widgets import DataTable, Input, SelectionList

    from esaco_tui.app import EsacoApp
    from esaco_tui.data.document import ScenarioDocument

    doc = ScenarioDocument.open(scenario)
    doc.set_text("planner.seed", str(first))
    app = EsacoApp(doc, record_dir="recordings")
    first_row = float("nan")
    async with app.run_test(size=(120, 40)) as pilot:
        sl = app.query_one("#planners", SelectionList)
        sl.deselect_all()
        sl.select("esaco")
        app.query_one("#runs-per-planner", Input).value = str(n)
        await pilot.press("ctrl+r")
        table = app.query_one("#table4", DataTable)
        while table.row_count < 1:
            await asyncio.sleep(0.005)
        first_row = time.perf_counter() - t0
        while table.row_count < n:
            await asyncio.sleep(0.02)
        times = {r.seed: r.runtime_s for r in app.results}
    return times, first_row


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scenario", nargs="?", default=str(REPO / "scenarios/paper-3-obstacles.toml"))
    ap.add_argument("--first", type=int, default=1)
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--rounds", type=int, default=2)
    args = ap.parse_args()
    cli_all, app_all, firsts = [], [], []
    for rnd in range(args.rounds):
        cli = cli_times(args.scenario, args.first, args.runs)
        app, first_row = asyncio.run(app_times(args.scenario, args.first, args.runs))
        firsts.append(first_row)
        seeds = sorted(set(cli) & set(app))
        for s in seeds:
            cli_all.append(cli[s])
            app_all.append(app[s])
        print(
            f"round {rnd + 1}: CLI median {statistics.median(cli.values()):.4f} s, "
            f"app median {statistics.median(app.values()):.4f} s, "
            f"first row {first_row:.2f} s after the app was built"
        )
        print("  seed  cli_s   app_s")
        for s in seeds:
            print(f"  {s:4d}  {cli[s]:.4f}  {app[s]:.4f}")
    ratio = statistics.median(app_all) / statistics.median(cli_all)
    print(
        f"median runtime_s: CLI {statistics.median(cli_all):.4f} s, app "
        f"{statistics.median(app_all):.4f} s, ratio app/CLI {ratio:.2f}; first row "
        f"(later rounds, warm) {statistics.median(firsts[1:] or firsts):.2f} s; "
        f"load {os.getloadavg()[0]:.2f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
