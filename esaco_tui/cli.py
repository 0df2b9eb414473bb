"""The `esaco` command line (docs/cli.md; its contracts in docs/architecture.md).

Each subcommand lives in its own module with `add_parser(subparsers)` and `run(args) -> int`, so a
new one is one new module. Exit status: 0 success, 1 no path / check failed, 2 bad input.
"""

from __future__ import annotations

import argparse
import os
import sys


def build_parser() -> argparse.ArgumentParser:
    from esaco_tui import cli_bench, cli_check, cli_export, cli_hil, cli_plan

    parser = argparse.ArgumentParser(
        prog="esaco",
        description="Plan collision-free paths for a 6-DOF grasping arm with ESACO and drive it through an Uno.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in (cli_plan, cli_check, cli_hil, cli_bench, cli_export):
        module.add_parser(sub)
    return parser


def _say_compiling(line: str) -> None:
    print(f"esaco: {line}", file=sys.stderr, flush=True)


def entry() -> int:
    """The `esaco` program: `main`, then the process ends.

    The cyclic garbage collector is held off while the command starts (`hold_collector`):
    importing numba, scipy, toppra and pinocchio makes hundreds of thousands of objects, and
    each few hundred of them set off a collection that walks all the others again, about 15 %
    of a cold `esaco plan`'s CPU (docs/benchmarks.md). Reference counting frees everything as
    before; only cycles wait. `esaco plan` turns the collector back on after its first run
    (`release_collector`: what is there by then is frozen, kept out of later collections), the
    long-running commands (`hil`, `bench`, `export`) as soon as they start; `check` is short.
    Before the process ends, the heap is frozen too (`gc.freeze`): interpreter shutdown runs
    several full collections, which would walk every object those libraries made, about 0.2 s
    of a 1.4 s command. Only the program does this: `main` called in a longer-lived process
    (the tests) leaves its collector alone."""
    import gc

    from esaco_tui.cli_common import hold_collector

    hold_collector()
    code = main()
    gc.freeze()
    return code


def main(argv: list[str] | None = None) -> int:
    """Run `esaco ARGV` in this process; it starts nothing that outlives it."""
    argv = sys.argv[1:] if argv is None else list(argv)
    from core.lazy import lazy_numpy_extras

    lazy_numpy_extras()  # before anything imports scipy (core/lazy.py)
    from esaco_tui.cli_common import CliError, interrupts_kept, release_collector

    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command not in ("plan", "check"):
        release_collector()  # a command that may run for long (see `entry`)
    from core import kernels  # light: says on stderr when the planner must compile first

    kernels.notify = _say_compiling
    try:
        with interrupts_kept():
            return int(args.run(args))
    except CliError as e:
        if str(e):
            print(str(e), file=sys.stderr)
        return e.code
    except BrokenPipeError:
        return 0
    except KeyboardInterrupt:
        print("esaco: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # a bug, not bad input: one line for the user, the trace on request
        if os.environ.get("ESACO_DEBUG"):
            raise
        print(
            f"esaco: internal error: {type(e).__name__}: {e} (run with ESACO_DEBUG=1 for the traceback)",
            file=sys.stderr,
        )
        return 70


if __name__ == "__main__":
    sys.exit(entry())
