"""The `esaco` command line (DESIGN section 5).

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

    Before it ends, the heap is frozen (`gc.freeze`): interpreter shutdown runs several full
    collections, and after a plan they walk every object numba, scipy, toppra and pinocchio
    made, about 0.2 s of a 1.4 s command (docs/benchmarks.md). Frozen, those objects are not
    walked; the memory goes back to the system with the process, and every atexit handler and
    every finaliser that reference counting triggers still runs. Only the program does this:
    `main` called in a longer-lived process (the tests) leaves its collector alone."""
    code = main()
    import gc

    gc.freeze()
    return code


def main(argv: list[str] | None = None) -> int:
    """Run `esaco ARGV` in this process; it starts nothing that outlives it."""
    argv = sys.argv[1:] if argv is None else list(argv)
    from core.lazy import lazy_numpy_extras

    lazy_numpy_extras()  # before anything imports scipy (core/lazy.py)
    from esaco_tui.cli_common import CliError, interrupts_kept

    parser = build_parser()
    args = parser.parse_args(argv)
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
