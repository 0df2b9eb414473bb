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


def fmt_cm(v: float) -> str:
    """Metres -> centimetres, short."""
    return f"{v * 100:g}"


def fmt_point(p, per_metre: float = 100.0) -> str:
    """A point in metres, shown in the unit with `per_metre` units to the metre (default cm)."""
    return "(" + ", ".join(f"{c * per_metre:g}" for c in p) + ")"
