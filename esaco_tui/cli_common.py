"""Helpers shared by the CLI subcommands: loading a scenario with one-line errors."""

from __future__ import annotations

import sys

from core.scenario import Scenario, ScenarioError, load


class CliError(Exception):
    """An error already formatted for the user; `code` is the exit status."""

    def __init__(self, message: str, code: int = 2):
        super().__init__(message)
        self.code = code


def load_scenario(path: str) -> Scenario:
    try:
        return load(path)
    except ScenarioError as e:
        for line in e.lines():
            print(f"esaco: {line}", file=sys.stderr)
        raise CliError("", 2) from None


MAX_RUNS = 100_000  # esaco plan --runs


def check_run_bounds(args, s: Scenario, first_seed: int, command: str = "esaco plan") -> None:
    """The resource bounds (core.scenario, docs/limits.md) once the command line's flags are
    applied: --ants, --iterations, --runs and the seeds first..first+runs-1, and the grid's and
    the colony's estimated memory with them. One line per problem, exit 2."""
    from core import scenario as sc

    lines = []
    for flag, hi in (("ants", sc.MAX_ANTS), ("iterations", sc.MAX_ITERATIONS), ("runs", MAX_RUNS)):
        v = getattr(args, flag, None)
        if v is not None and v > hi:
            lines.append(f"--{flag}: must be <= {hi:,}, got {v}")
    runs = min(getattr(args, "runs", 1) or 1, MAX_RUNS)
    last = first_seed + runs - 1
    if last > sc.MAX_SEED:
        where = "--seed" if getattr(args, "seed", None) is not None else "planner.seed"
        span = f"{first_seed}" if runs == 1 else f"{first_seed}..{last}"
        lines.append(f"{where}: the seeds ({span}) must be <= {sc.MAX_SEED} (2^63 - 1)")
    if not lines:
        names = {k: f"--{k}" for k in ("ants", "iterations") if getattr(args, k, None) is not None}
        for i in sc.bound_issues(s.workspace, s.planner, sc.uses_arm(s.arm), names):
            lines.append(f"{i.key}: {i.message}")
    if lines:
        for line in lines:
            print(f"{command}: {args.scenario}: {line}", file=sys.stderr)
        raise CliError("", 2)


def fmt_cm(v: float) -> str:
    """Metres -> centimetres, short."""
    return f"{v * 100:g}"


def fmt_point(p, per_metre: float = 100.0) -> str:
    """A point in metres, shown in the unit with `per_metre` units to the metre (default cm)."""
    return "(" + ", ".join(f"{c * per_metre:g}" for c in p) + ")"
