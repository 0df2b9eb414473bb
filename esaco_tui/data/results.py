"""Run results in the shape of the paper's Tables 4 and 5 (plain data, centimetres and seconds).

Table 4 lists every run: path length, running time, iterations to the best, collision, success;
then, when the arm model gives them, whether the whole arm stays clear and its least clearance.
Table 5 sums each planner up: minimum, mean and standard deviation of the length (over the runs
that succeeded), mean and standard deviation of the time (over all runs). The standard deviation
is the sample one, as `esaco plan` prints it.

Both tables belong to a cell: each row names the cell (scenario) its run was planned in, and
Table 5 sums up each (cell, planner) on its own, so runs of different cells are never pooled.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass


@dataclass(frozen=True)
class RunRow:
    planner: str
    seed: int
    length_cm: float | None
    time_s: float
    iterations_to_best: int
    collision: bool | None  # None: no path to judge
    success: bool
    message: str
    arm_free: bool | None = None  # the whole arm along the trajectory (arm model), if known
    min_clearance_cm: float | None = None
    cell: str = ""  # the cell's label (esaco_tui.data.runs.Cell.label), "" when unknown
    stale: bool = False  # planned in another cell than the one shown now


def row_of(result, cell: str = "", stale: bool = False) -> RunRow:
    length = result.path_length * 100 if math.isfinite(result.path_length) else None
    collision = None if len(result.path) == 0 else (not result.collision_free)
    extra = result.extra or {}
    arm_free = extra.get("arm_collision_free")
    clearance = extra.get("min_clearance_cm")
    return RunRow(
        result.algorithm,
        result.seed,
        length,
        result.runtime_s,
        result.iterations_to_best,
        collision,
        result.success,
        result.message,
        None if arm_free is None else bool(arm_free),
        None if clearance is None else float(clearance),
        cell,
        stale,
    )


def table4_cells(r: RunRow) -> tuple[str, ...]:
    return (
        "STALE" if r.stale else "",
        r.planner,
        str(r.seed),
        "-" if r.length_cm is None else f"{r.length_cm:.3f}",
        f"{r.time_s:.3f}",
        str(r.iterations_to_best),
        "-" if r.collision is None else ("1" if r.collision else "0"),
        "yes" if r.success else "no",
        "-" if r.arm_free is None else ("ok" if r.arm_free else "HIT"),
        "-" if r.min_clearance_cm is None else f"{r.min_clearance_cm:.2f}",
        r.cell,
    )


TABLE4_COLUMNS = (
    "",  # STALE: planned in another cell than the one shown now
    "planner",
    "seed",
    "len/cm",
    "time/s",
    "iter",  # iterations to the best
    "coll",  # 1: the final path touches a box
    "success",
    "arm",  # the whole arm clear along the trajectory (arm model)
    "clear/cm",
    "cell",  # the scenario it was planned in: name [digest]
)
TABLE5_COLUMNS = (
    "planner",
    "runs",
    "success",
    "min len/cm",
    "mean len/cm",
    "std len",
    "mean time/s",
    "std time",
    "mean iter",
    "cell",
)


@dataclass(frozen=True)
class Summary:
    cell: str
    planner: str
    runs: int
    successes: int
    min_length_cm: float | None
    mean_length_cm: float | None
    std_length_cm: float | None
    mean_time_s: float
    std_time_s: float
    mean_iterations: float


def _sd(v: list[float]) -> float:
    return statistics.stdev(v) if len(v) > 1 else 0.0


def summarise(rows: list[RunRow]) -> list[Summary]:
    """One Table 5 line per (cell, planner), in the order they first appear."""
    out = []
    for cell, name in dict.fromkeys((r.cell, r.planner) for r in rows):
        mine = [r for r in rows if r.planner == name and r.cell == cell]
        ok = [r.length_cm for r in mine if r.success and r.length_cm is not None]
        times = [r.time_s for r in mine]
        out.append(
            Summary(
                cell,
                name,
                len(mine),
                sum(r.success for r in mine),
                min(ok) if ok else None,
                statistics.fmean(ok) if ok else None,
                _sd(ok) if ok else None,
                statistics.fmean(times),
                _sd(times),
                statistics.fmean(r.iterations_to_best for r in mine),
            )
        )
    return out


def table5_cells(s: Summary) -> tuple[str, ...]:
    def f(v: float | None) -> str:
        return "-" if v is None else f"{v:.3f}"

    return (
        s.planner,
        str(s.runs),
        f"{s.successes}/{s.runs}",
        f(s.min_length_cm),
        f(s.mean_length_cm),
        f(s.std_length_cm),
        f"{s.mean_time_s:.3f}",
        f"{s.std_time_s:.3f}",
        f"{s.mean_iterations:.1f}",
        s.cell,
    )
