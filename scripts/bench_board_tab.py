"""How responsive the board tab is during a send, on the simulated Uno (the real firmware).

`python scripts/bench_board_tab.py [--runs N]`: plans A* on the paper scene in the app (a pilot,
headless, 120x40), connects, arms, sends, and meanwhile measures the app thread's longest gap
between two ticks of a 10 ms timer (a frozen screen shows as a long gap); then F9: the time
until the panel says STOPPED, and until a STATUS from the board saying so is shown (from the
pilot's key press: the key's own way through the pilot is included). Prints the medians and
the worst of N sends. Figures depend on the machine's load: quote them with the load.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


async def one(paper: Path) -> tuple[float, float, float]:
    from textual.widgets import Input, SelectionList

    from esaco_tui.app import EsacoApp
    from esaco_tui.data.document import ScenarioDocument
    from tests.tui.conftest import wait_for

    app = EsacoApp(ScenarioDocument.open(paper), record_dir=tempfile.mkdtemp())
    async with app.run_test(size=(120, 40)) as pilot:
        sl = app.query_one("#planners", SelectionList)
        sl.deselect_all()
        sl.select("astar")
        app.query_one("#runs-per-planner", Input).value = "1"
        await pilot.press("ctrl+r")
        runs = app.runs_tab.runs
        await wait_for(pilot, lambda: runs and runs[0].motion is not None, 180, "a motion")
        board = app.board_tab
        await pilot.press("f7", "c")
        await wait_for(pilot, lambda: board.telemetry is not None, 30, "telemetry")
        await pilot.press("a")
        await wait_for(pilot, lambda: board.session.cell is not None, 10, "armed")
        await wait_for(pilot, lambda: board.telemetry.state == "IDLE", 10, "IDLE")
        ticks: list[float] = []
        timer = app.set_interval(0.01, lambda: ticks.append(time.perf_counter()))
        await pilot.press("s")
        await wait_for(pilot, lambda: board.telemetry.state == "MOVING", 20, "MOVING")
        await pilot.pause(1.5)
        timer.stop()
        gap = max(b - a for a, b in zip(ticks, ticks[1:]))
        marks: dict[str, float] = {}
        panel = board.panel
        real_stopped, real_telemetry = panel.show_stopped, panel.show_telemetry

        def show_stopped() -> None:
            real_stopped()
            marks.setdefault("shown", time.perf_counter())

        def show_telemetry(tm, *a) -> None:
            real_telemetry(tm, *a)
            if tm.state == "STOPPED":
                marks.setdefault("read", time.perf_counter())

        panel.show_stopped, panel.show_telemetry = show_stopped, show_telemetry
        t0 = time.perf_counter()
        await pilot.press("f9")  # the key goes in at t0; the marks are set as the panel changes
        await wait_for(pilot, lambda: "read" in marks, 5, "STATUS")
        shown, read = marks["shown"] - t0, marks["read"] - t0
    return gap, shown, read


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    n = ap.parse_args().runs
    d = Path(tempfile.mkdtemp())
    paper = d / "paper-3-obstacles.toml"
    shutil.copy(REPO / "scenarios" / "paper-3-obstacles.toml", paper)
    rows = [asyncio.run(one(paper)) for _ in range(n)]
    for i, name in enumerate(
        ("longest app-thread gap during a send", "F9 -> panel STOPPED", "F9 -> STATUS STOPPED")
    ):
        v = [r[i] * 1000 for r in rows]
        print(f"{name}: median {statistics.median(v):.0f} ms, worst {max(v):.0f} ms ({n} sends)")
    print(f"load average {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
