"""`esaco check SCENARIO`: validate a scenario and print what it contains, or its errors."""

from __future__ import annotations

import argparse

import numpy as np

from esaco_tui.cli_common import fmt_cm, fmt_point, load_scenario


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("check", help="validate a scenario file and print what it contains")
    p.add_argument("scenario", help="scenario file (TOML, esaco-scenario/1)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from core.collision import BoxChecker
    from core.grid import NoPathError
    from core.planners import make_problem

    s = load_scenario(args.scenario)
    ws = s.workspace
    u = s.units
    k = 1.0 / s.scale
    print(f"{args.scenario}: ok — scenario {s.name!r} ({u})")
    print(
        f"  workspace  {fmt_point(ws.min, k)} .. {fmt_point(ws.max, k)} {u}, "
        f"grid {ws.resolution * k:g} {u}, clearance {ws.clearance * k:g} {u}"
    )
    print(f"  start      {fmt_point(s.start.position, k)} {u}")
    print(f"  goal       {fmt_point(s.goal.position, k)} {u}")
    print(f"  obstacles  {len(s.obstacles) + len(s.meshes)}")
    for b in s.obstacles:
        size = np.array(b.max) - np.array(b.min)
        print(
            f"    {b.name:<10} min {fmt_point(b.min, k)} max {fmt_point(b.max, k)}"
            f"  size {' x '.join(f'{v * k:g}' for v in size)} {u}"
        )
    for mo in s.meshes:  # core.mesh
        lo, hi = mo.bounds
        print(
            f"    {mo.name:<10} mesh {mo.file}, bounds {fmt_point(lo, k)} .. {fmt_point(hi, k)} {u}"
            "; closed around a volume (whether a shell crosses itself is not tested)"
        )
    p = s.planner
    print(
        f"  planner    {p.algorithm}: m={p.ants} N={p.iterations} alpha={p.alpha:g} beta={p.beta:g} rho={p.rho:g} "
        f"Q={p.q:g} omega={p.omega:g} theta={p.theta:g} heuristic={p.heuristic} seed={p.seed} dead_end={p.dead_end}"
    )
    if s.arm is not None:
        u_ = s.arm.urdf
        arm = f"preset {s.arm.preset}"
        if u_ is not None:  # a URDF arm (core.arm.urdf)
            arm = f"urdf {u_.urdf.name}, {u_.base_link} -> {u_.tip_link}"
        print(f"  arm        {arm}")
    if s.part is not None:
        print(f"  part       size {s.part.size * k:g} {u}, mass {s.part.mass_kg:g} kg")
    checker = BoxChecker.for_scenario(s)
    hit = checker.first_collision(np.array([s.start.position, s.goal.position]))
    ends = np.array([s.start.position, s.goal.position])
    blocked = [
        n
        for n, box in zip(checker.names, checker.boxes)
        if not BoxChecker(box[None, :], (n,)).segments_free(ends[:1], ends[1:])[0]
    ]
    line = np.linalg.norm(np.subtract(s.goal.position, s.start.position))
    print(
        f"  straight start-goal segment {fmt_cm(line)} cm: "
        + (f"blocked by {', '.join(blocked)}" if hit else "clear (no obstacle in the way)")
    )
    try:
        prob = make_problem(s)
    except NoPathError as e:
        print(f"  grid       {e}")
        return 1
    g = prob.grid
    reach = g.connected(prob.start_cell, prob.goal_cell)
    print(
        f"  grid       {g.shape[0]}x{g.shape[1]}x{g.shape[2]} = {g.n_cells:,} cells, {int(g.free.sum()):,} free, "
        f"{g.n_edges:,} moves; goal {'reachable' if reach else 'NOT reachable'} from the start"
    )
    return 0 if reach else 1
