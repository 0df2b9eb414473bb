"""`esaco serve`: keep a warm planning process, so `esaco plan` skips ~1.5 s of imports.

See esaco_tui/serve.py for how it works and docs/cli.md ("esaco serve") for when to use it.
"""

from __future__ import annotations

import argparse

from esaco_tui import serve


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "serve",
        help="keep a warm planning process so `esaco plan` answers in well under a second",
        description=(
            "Import and warm up the planner once, then run every `esaco plan` of this user "
            "(same sources, same interpreter) in a fork of this warm process: same output, "
            "same exit status, about 1.5 s less per command. Without a server `esaco plan` "
            "runs in its own process as before; ESACO_SERVER=off or `plan --no-server` never "
            "uses one."
        ),
    )
    p.add_argument(
        "--idle",
        type=float,
        default=serve.IDLE_EXIT_S,
        metavar="SECONDS",
        help=f"exit after this long without a request (default {serve.IDLE_EXIT_S:g})",
    )
    what = p.add_mutually_exclusive_group()
    what.add_argument(
        "--detach", action="store_true", help="run in the background; return once it answers"
    )
    what.add_argument("--status", action="store_true", help="say whether a server runs, and where")
    what.add_argument("--stop", action="store_true", help="stop the server for these sources")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from esaco_tui.cli_common import CliError

    if args.idle <= 0:
        raise CliError(f"esaco serve: --idle must be positive, got {args.idle:g}")
    if args.status or args.stop:
        info = serve.control("stop" if args.stop else "status")
        if info is None:
            print(f"esaco serve: no server for these sources ({serve.socket_path()})")
            return 1
        verb = "stopping" if args.stop else "running"
        print(
            f"esaco serve: {verb}, pid {info['pid']}, {info['served']} command(s) served, "
            f"at {info['path']}"
        )
        return 0
    try:
        if args.detach:
            pid = serve.detach(args.idle)
            print(f"esaco serve: ready, pid {pid}, at {serve.socket_path()}")
            return 0
        return serve.serve(args.idle)
    except serve.ServeError as e:
        raise CliError(str(e)) from None
