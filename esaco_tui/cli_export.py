"""`esaco export RUN.json --to FILE`: a plan's joint motion for RobotStudio, a spreadsheet or ROS.

The format follows FILE's extension: `.mod` (ABB RAPID module), `.csv`, `.json` (ROS
`trajectory_msgs/JointTrajectory`); core/export.py writes them. RUN.json is what
`esaco plan --json` prints (one run a line); `--seed` picks a run when it holds several.
Exit status: 0 written; 2 bad input (a failed or point-only plan, an unknown extension, ...).
"""

from __future__ import annotations

import argparse

from esaco_tui.cli_common import CliError


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "export",
        help="export a plan's joint motion: .mod (ABB RAPID), .csv, .json (ROS JointTrajectory)",
    )
    p.add_argument("run_file", metavar="RUN.json", help="the output of `esaco plan --json`")
    p.add_argument("--to", required=True, metavar="FILE", help="FILE.mod, FILE.csv or FILE.json")
    p.add_argument("--seed", type=int, help="the run with this seed (default: the first run)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from core import export

    try:
        runs = export.read_runs(args.run_file)
        if args.seed is None:
            chosen = runs[0]
        else:
            chosen = next((r for r in runs if r.get("seed") == args.seed), None)
            if chosen is None:
                seeds = ", ".join(str(r.get("seed")) for r in runs)
                raise export.ExportError(
                    f"{args.run_file}: no run with seed {args.seed} (seeds: {seeds})"
                )
        traj = export.from_run(chosen, args.run_file)
        comment = (
            f"scenario {chosen.get('scenario', '?')}, {chosen.get('algorithm', '?')} seed "
            f"{chosen.get('seed', '?')}, path {chosen.get('path_length_cm', '?')} cm, "
            f"duration {chosen.get('duration_s', '?')} s"
        )
        try:
            out = export.write(
                traj, args.to, module=export.rapid_module_name(args.to), comment=comment
            )
        except export.ExportError as e:  # about the target: named, where the message does not
            lines = str(e).splitlines()
            raise export.ExportError(
                "\n".join(ln if ln.startswith(str(args.to)) else f"{args.to}: {ln}" for ln in lines)
            ) from None
    except export.ExportError as e:  # one `esaco: FILE: ...` line per problem
        raise CliError("\n".join(f"esaco: {ln}" for ln in str(e).splitlines())) from None
    print(f"esaco export: wrote {out} ({len(traj.t)} samples, {traj.q.shape[1]} joints)")
    return 0
