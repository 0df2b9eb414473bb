"""Helpers shared by the CLI subcommands: loading a scenario with one-line errors, and Ctrl-C
that is not lost."""

from __future__ import annotations

import signal
import sys
import threading
from contextlib import contextmanager

from core.scenario import Scenario, ScenarioError, load

# -- Ctrl-C that is not lost -------------------------------------------------------------------
#
# Ctrl-C raises KeyboardInterrupt wherever Python happens to be. When that is inside a callback
# a C extension calls (python-fcl's distance callback, during the arm stage), the extension
# prints "Exception ignored" and carries on: the interrupt is lost, and `esaco plan --runs 1000`
# went on to its end. So the handler also remembers it, and the long loops look (`interrupted`,
# `check_interrupted`): the colony between its blocks of iterations, `esaco plan` after every run.

_interrupted = False


def _on_sigint(signum, frame) -> None:
    global _interrupted
    _interrupted = True
    raise KeyboardInterrupt


def interrupted() -> bool:
    """Whether Ctrl-C came during this command (even if its KeyboardInterrupt was swallowed)."""
    return _interrupted


def check_interrupted() -> None:
    """Raise KeyboardInterrupt if Ctrl-C came during this command."""
    if _interrupted:
        raise KeyboardInterrupt


@contextmanager
def interrupts_kept():
    """For one command: Ctrl-C raises KeyboardInterrupt and is remembered. A process that
    ignores SIGINT (started from a background shell) keeps ignoring it; off the main thread nothing
    changes (signals are the main thread's)."""
    global _interrupted
    _interrupted = False
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.getsignal(signal.SIGINT)
    if old is signal.SIG_IGN:
        yield
        return
    signal.signal(signal.SIGINT, _on_sigint)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


# -- the collector held off while a command starts (esaco_tui/cli.py, `entry`) ----------------

_COLLECTOR_HELD = False


def hold_collector() -> None:
    """Turn the cyclic garbage collector off for the command's start (`release_collector` ends
    it); the `esaco` program's alone."""
    global _COLLECTOR_HELD
    import gc

    if gc.isenabled():
        gc.disable()
        _COLLECTOR_HELD = True


def release_collector() -> None:
    """Turn the collector back on if `hold_collector` turned it off, what exists by then frozen
    (kept out of later collections: the libraries' objects live as long as the process)."""
    global _COLLECTOR_HELD
    if _COLLECTOR_HELD:
        import gc

        _COLLECTOR_HELD = False
        gc.freeze()
        gc.enable()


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
