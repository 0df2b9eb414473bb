"""`esaco hil ...`: talk to a board (the simulated Uno by default, or a serial port)."""

from __future__ import annotations

import argparse
import sys


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("hil", help="talk to a board: the simulated Uno (--port sim) or a serial port")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    print("esaco hil: not built yet", file=sys.stderr)
    return 2
