"""The whole `esaco bench` run: which runs make each table, the tables, the plots, the report.

Roles of the scenes: the first is the paper scene (Tables 4-6 and the sensitivity sweep); the
others are the paper's scenarios 1 and 2 (Tables 7 and 8). Every scene gets the comparison of all
planners (A*, OMPL, the metaheuristics and the colony). Run i of a row uses seed `seed + i - 1`,
for every planner, so the same seed gives the same tables (except times, and except the lengths
of the anytime OMPL planners RRT* and BIT*, which depend on how far they get in their budget).
"""

from __future__ import annotations

import json
import math
import os
import platform
import statistics
import time
from dataclasses import dataclass, field
from pathlib import Path

from core.experiments import paper
from core.experiments.runner import Task, execute
from core.experiments.tables import Table, markdown, write
from core.scenario import Scenario

COLONY = ("aco", "eaco", "esaco")
METAHEURISTICS = ("ga", "pso", "gwo", "woa")
OMPL = ("ompl-rrtconnect", "ompl-rrtstar", "ompl-bitstar")
LABELS = {
    "aco": "ACO",
    "eaco": "EACO",
    "esaco": "ESACO",
    "astar": "A*",
    "astar-taut": "A* + taut",
    "lazy-theta": "Lazy Theta*",
    "esaco-fast": "esaco-fast (default)",
    "ga": "GA",
    "pso": "PSO",
    "gwo": "GWO",
    "woa": "WOA",
    "ompl-rrtconnect": "RRTConnect",
    "ompl-rrtstar": "RRT*",
    "ompl-bitstar": "BIT*",
}
HEURISTICS = ("goal", "paper")
# The any-angle comparison (docs/results.md, "Distance to the limit"): every seed of each, beside
# ESACO (heuristic goal) and A*, with the exact optimum (core.experiments.optimum).
ANYANGLE = ("astar", "astar-taut", "lazy-theta", "esaco-fast")
# The sensitivity sweep (paper scene, ESACO, heuristic "goal"): PlannerConfig field -> values.
SWEEP_FULL = {
    "omega": (0.0, 0.1, 0.3, 0.5, 0.7, 0.9),
    "theta": (0.0, 2.0, 4.0, 6.0, 8.0),
    "rho": (0.1, 0.3, 0.5, 0.7),
    "ants": (5, 10, 20, 30, 50),
}
SWEEP_QUICK = {"omega": (0.1, 0.5), "theta": (2.0, 6.0), "rho": (0.3, 0.6), "ants": (10, 30)}
# Eq. 2, the clearance objective (paper scene, ESACO, heuristic goal): the weights of the curve
# length against least clearance (planner.clearance_weight; 0 is length alone).
CLEARANCE_FULL = (0.0, 1.0, 2.0, 2.5, 3.0, 3.5, 4.0, 6.0)
CLEARANCE_QUICK = (0.0, 3.0, 6.0)
SWEEP_ALGORITHMS = ("eaco", "esaco")  # EACO: the colony's own response; ESACO: after smoothing
SWEEP_SYMBOL = {"omega": "ω", "theta": "θ", "rho": "ρ", "ants": "m"}


@dataclass
class BenchConfig:
    scenarios: list[Scenario]
    runs: int = 15
    seed: int = 1
    quick: bool = False
    budgets: tuple[float, ...] = (0.5, 1.0)
    ompl_runs: int = 15
    sweep: dict = field(default_factory=lambda: dict(SWEEP_FULL))
    sweep_runs: int = 15
    peer_scenes: int | None = None  # how many scenes get the all-planner comparison (None: all)
    other_heuristics: tuple[str, ...] = HEURISTICS  # heuristics of the colony on scenes 1 and 2
    algorithms: tuple[str, ...] | None = None  # restrict the planners (tests)
    clearance_weights: tuple[float, ...] = CLEARANCE_FULL
    clearance_runs: int = 15

    @classmethod
    def make(
        cls, scenarios: list[Scenario], runs: int | None = None, seed: int = 1, quick: bool = False
    ) -> BenchConfig:
        if quick:
            r = runs or 2
            return cls(
                scenarios,
                r,
                seed,
                True,
                (0.5, 1.0),
                1,
                dict(SWEEP_QUICK),
                1,
                peer_scenes=1,
                other_heuristics=("goal",),
                clearance_weights=CLEARANCE_QUICK,
                clearance_runs=r,
            )
        r = runs or 15
        return cls(scenarios, r, seed, False, (0.5, 1.0), r, dict(SWEEP_FULL), r, clearance_runs=r)

    @property
    def paper_scene(self) -> Scenario:
        return self.scenarios[0]

    @property
    def other_scenes(self) -> list[Scenario]:
        return self.scenarios[1:] or self.scenarios[:1]

    def wants(self, algorithm: str) -> bool:
        return self.algorithms is None or algorithm in self.algorithms


def build_tasks(cfg: BenchConfig) -> list[Task]:
    tasks: list[Task] = []
    seeds = [cfg.seed + i for i in range(cfg.runs)]

    def colony(group: str, s: Scenario, heuristics: tuple[str, ...]) -> None:
        for h in heuristics:
            for alg in COLONY:
                if not cfg.wants(alg):
                    continue
                for i, seed in enumerate(seeds, 1):
                    tasks.append(
                        Task(group, s.name, s, alg, LABELS[alg], seed, i, h, (("heuristic", h),))
                    )

    colony("paper", cfg.paper_scene, HEURISTICS)
    for s in cfg.other_scenes:
        if s is not cfg.paper_scene:
            colony("scenes", s, cfg.other_heuristics)
    peer = cfg.scenarios[: cfg.peer_scenes] if cfg.peer_scenes else cfg.scenarios
    for s in cfg.scenarios:
        if s not in peer and s not in cfg.other_scenes:
            continue
        for alg in METAHEURISTICS:
            if cfg.wants(alg):
                for i, seed in enumerate(seeds, 1):
                    tasks.append(Task("table8", s.name, s, alg, LABELS[alg], seed, i))
    for s in cfg.scenarios:
        for alg in ANYANGLE:
            if cfg.wants(alg):
                for i, seed in enumerate(seeds, 1):
                    tasks.append(Task("anyangle", s.name, s, alg, LABELS[alg], seed, i))
    for s in peer:
        if cfg.wants("astar"):
            tasks.append(Task("peers", s.name, s, "astar", "A*", cfg.seed, 1))
        for alg in OMPL:
            if not cfg.wants(alg):
                continue
            for b in cfg.budgets:
                for i in range(cfg.ompl_runs):
                    tasks.append(
                        Task(
                            "peers",
                            s.name,
                            s,
                            alg,
                            f"{LABELS[alg]} {b:g} s",
                            cfg.seed + i,
                            i + 1,
                            budget_s=b,
                        )
                    )
    s = cfg.paper_scene
    if cfg.wants("esaco"):
        for w in cfg.clearance_weights:
            for i in range(cfg.clearance_runs):
                tasks.append(
                    Task(
                        "clearance",
                        s.name,
                        s,
                        "esaco",
                        "ESACO",
                        cfg.seed + i,
                        i + 1,
                        "goal",
                        (("heuristic", "goal"), ("clearance_weight", w)),
                        param="clearance_weight",
                        value=float(w),
                    )
                )
    for alg in SWEEP_ALGORITHMS:
        if not cfg.wants(alg):
            continue
        for param, values in cfg.sweep.items():
            for v in values:
                for i in range(cfg.sweep_runs):
                    tasks.append(
                        Task(
                            "sensitivity",
                            s.name,
                            s,
                            alg,
                            LABELS[alg],
                            cfg.seed + i,
                            i + 1,
                            "goal",
                            (("heuristic", "goal"), (param, v)),
                            param=param,
                            value=float(v),
                        )
                    )
    return tasks


# ------------------------------------------------------------------------------------------
# Statistics


def _ok(recs: list[dict]) -> list[dict]:
    return [r for r in recs if r["success"]]


def _min(xs: list[float]) -> float:
    return min(xs) if xs else math.nan


def _mean(xs: list[float]) -> float:
    return statistics.fmean(xs) if xs else math.nan


def _std(xs: list[float]) -> float:
    # The sample standard deviation (n - 1), as a spreadsheet's STDEV gives.
    return statistics.stdev(xs) if len(xs) > 1 else (0.0 if xs else math.nan)


def _energy(recs: list[dict]):
    e = [r["energy_j"] for r in _ok(recs) if r.get("energy_j") is not None]
    return _mean(e) if e else None


def _median(xs: list[float]) -> float:
    return statistics.median(xs) if xs else math.nan


def within_1pct(rec: dict) -> int:
    """The run's iteration at which the best length first came within 1 % of its final best
    (core.planners.within_1pct on the record's convergence; 0 without one)."""
    from core.planners import within_1pct as first_within

    conv = [math.inf if v is None else v for v in rec.get("convergence_cm") or []]
    return first_within(conv) if conv else 0


def least_clearance_cm(rec: dict, scenario: Scenario) -> float:
    """The smallest distance (cm) from the run's final path to the scene's boxes as given (not
    inflated), on the path resampled every 0.05 mm."""
    import numpy as np

    from core.geometry import point_box_distance
    from core.smoothing import densify

    if not rec.get("path_cm"):
        return math.nan
    pts = densify(np.asarray(rec["path_cm"], dtype=np.float64) / 100, 5e-5)
    boxes = np.array([list(b.min) + list(b.max) for b in scenario.obstacles]).reshape(-1, 6)
    return float(point_box_distance(pts, boxes).min()) * 100


def _select(records: list[dict], **kw) -> list[dict]:
    return [r for r in records if all(r.get(k) == v for k, v in kw.items())]


def _scene_number(cfg: BenchConfig, name: str) -> int | None:
    for i, s in enumerate(cfg.scenarios[1:], 1):
        if s.name == name:
            return i
    return None


def make_tables(cfg: BenchConfig, records: list[dict]) -> list[Table]:
    tables: list[Table] = []
    ps = cfg.paper_scene.name
    # Table 4: every run.
    rows = []
    for h in HEURISTICS:
        for alg in COLONY:
            lab = LABELS[alg]
            for r in _select(records, group="paper", algorithm=alg, heuristic=h):
                pub = paper.TABLE4[lab][r["run"] - 1] if r["run"] <= 15 else (None, None, None)
                rows.append(
                    [
                        h,
                        lab,
                        r["run"],
                        r["seed"],
                        r["length_cm"],
                        r["runtime_s"],
                        0 if r["collision_free"] else 1,
                        r["iterations_to_best"],
                        within_1pct(r),
                        pub[0],
                        pub[1],
                        pub[2],
                        paper.ITERATIONS_TO_BEST.get(lab),
                    ]
                )
    tables.append(
        Table(
            "table4_runs",
            f"Table 4: every run of ACO, EACO and ESACO on {ps}",
            [
                "heuristic",
                "method",
                "run",
                "seed",
                "length/cm",
                "time/s",
                "collision",
                "iter. to best",
                "iter. to 1 %",
                "paper length/cm",
                "paper time/s",
                "paper collision",
                "paper iter. to best",
            ],
            rows,
            "collision: 1 when the final path touches an inflated box (then the run is not a "
            "success). iter. to best: the iteration of the last improvement of the best length; "
            "iter. to 1 %: the first iteration within 1 % of the final best. Paper columns: its "
            "Table 4, same run number (its own scene, literal heuristic); its iterations to the "
            "best fitness are one figure per method, read off its Table 6 curves (section 4.2).",
            ("time/s", "paper time/s"),
        )
    )
    # Table 5: summary.
    rows = []
    for h in HEURISTICS:
        for alg in COLONY:
            lab = LABELS[alg]
            recs = _select(records, group="paper", algorithm=alg, heuristic=h)
            if not recs:
                continue
            ok = _ok(recs)
            L = [r["length_cm"] for r in ok]
            T = [r["runtime_s"] for r in recs]
            pub = paper.TABLE5[lab]
            rows.append(
                [
                    h,
                    lab,
                    f"{len(ok)}/{len(recs)}",
                    _min(L),
                    _mean(L),
                    _std(L),
                    _mean(T),
                    _std(T),
                    _mean([r["iterations_to_best"] for r in ok]),
                    _mean([within_1pct(r) for r in ok]),
                    *pub,
                    paper.ITERATIONS_TO_BEST.get(lab),
                ]
            )
    tables.append(
        Table(
            "table5_summary",
            f"Table 5: ACO, EACO and ESACO on {ps} (length over successful runs)",
            [
                "heuristic",
                "method",
                "successes",
                "min length/cm",
                "mean length/cm",
                "std length/cm",
                "mean time/s",
                "std time/s",
                "mean iter. to best",
                "mean iter. to 1 %",
                "paper min/cm",
                "paper mean/cm",
                "paper std/cm",
                "paper mean time/s",
                "paper std time/s",
                "paper iter. to best",
            ],
            rows,
            "iterations over the successful runs: to the last improvement of the best length, and "
            "to the first iteration within 1 % of the final best; the paper's: section 4.2.",
            time_columns=("mean time/s", "std time/s", "paper mean time/s", "paper std time/s"),
        )
    )
    # Table 7: the other scenes.
    rows = []
    for s in cfg.other_scenes:
        n = _scene_number(cfg, s.name)
        for h in HEURISTICS:
            for alg in COLONY:
                lab = LABELS[alg]
                group = "paper" if s is cfg.paper_scene else "scenes"
                recs = _select(records, group=group, scene=s.name, algorithm=alg, heuristic=h)
                if not recs:
                    continue
                ok = _ok(recs)
                pub = paper.TABLE7.get(n, {}).get(lab, (None, None, None, None))
                rows.append(
                    [
                        s.name,
                        h,
                        lab,
                        _min([r["length_cm"] for r in ok]),
                        _mean([r["runtime_s"] for r in recs]),
                        f"{len(ok)}/{len(recs)}",
                        _energy(recs),
                        pub[0],
                        pub[1],
                        pub[2],
                        pub[3],
                    ]
                )
    tables.append(
        Table(
            "table7_scenes",
            "Table 7: scenarios 1 and 2",
            [
                "scene",
                "heuristic",
                "method",
                "min length/cm",
                "mean time/s",
                "successes",
                "mean energy/J",
                "paper min/cm",
                "paper mean time/s",
                "paper successes (of 15)",
                "paper energy/J",
            ],
            rows,
            "energy: the arm's mean total motor energy over the successful runs (core.arm: "
            "RNEA torques along the timed trajectory); every run includes the arm stage, so a "
            "success means the whole arm follows the path.",
            ("mean time/s", "paper mean time/s"),
        )
    )
    # Table 8: Em and Ef.
    rows = []
    best = {}
    for s in cfg.scenarios:
        ls = [r["length_cm"] for r in _ok(_select(records, scene=s.name))]
        best[s.name] = _min(ls)
    for s in cfg.other_scenes:
        n = _scene_number(cfg, s.name)
        for alg in (*METAHEURISTICS, "eaco", "esaco"):
            lab = LABELS[alg]
            if alg in METAHEURISTICS:
                recs = _select(records, group="table8", scene=s.name, algorithm=alg)
            else:
                group = "paper" if s is cfg.paper_scene else "scenes"
                recs = _select(records, group=group, scene=s.name, algorithm=alg, heuristic="goal")
            if not recs:
                continue
            ok = _ok(recs)
            la = _mean([r["length_cm"] for r in ok])
            em = (la - best[s.name]) / la if ok else math.nan
            ef = _mean(
                [r["iterations_to_best"] * r["runtime_s"] / max(r["iterations"], 1) for r in recs]
            )
            pub = paper.TABLE8.get(lab) if n in (1, 2) else None
            pem, pef = (pub[2 * (n - 1)], pub[2 * (n - 1) + 1]) if pub else (None, None)
            rows.append([s.name, lab, f"{len(ok)}/{len(recs)}", la, best[s.name], em, ef, pem, pef])
    tables.append(
        Table(
            "table8_em_ef",
            "Table 8: optimisation performance Em (Eq. 20) and robustness Ef (Eq. 21)",
            [
                "scene",
                "method",
                "successes",
                "mean length/cm",
                "L_min/cm",
                "Em",
                "Ef",
                "paper Em",
                "paper Ef",
            ],
            rows,
            "Em = (L_a - L_min)/L_a with L_a the mean length of the successful runs and L_min the "
            "shortest path any planner of this run found on the scene; Ef = mean over runs of "
            "N_e * T / N_max (iteration of the best, run time in s, iterations). EACO and ESACO "
            "with heuristic goal. Both as fractions, as the paper prints them.",
            ("Ef", "paper Ef"),
        )
    )
    # All planners on every scene.
    rows = []
    for s in cfg.scenarios:
        group_c = "paper" if s is cfg.paper_scene else "scenes"
        entries = [("astar", "peers", None, "-")]
        entries += [(a, "anyangle", None, "-") for a in ANYANGLE[1:]]
        entries += [(a, group_c, "goal", "goal") for a in COLONY]
        entries += [(a, group_c, "paper", "paper") for a in COLONY]
        entries += [(a, "table8", None, "-") for a in METAHEURISTICS]
        for alg, group, h, hl in entries:
            kw = dict(group=group, scene=s.name, algorithm=alg)
            if h:
                kw["heuristic"] = h
            recs = _select(records, **kw)
            if recs:
                rows.append(_peer_row(s.name, LABELS[alg], hl, "-", recs))
        for alg in OMPL:
            for b in cfg.budgets:
                recs = _select(records, group="peers", scene=s.name, algorithm=alg, budget_s=b)
                if recs:
                    rows.append(_peer_row(s.name, LABELS[alg], "-", b, recs))
    tables.append(
        Table(
            "peers",
            "Every planner on every scene (same checker, same length metric)",
            [
                "scene",
                "planner",
                "heuristic",
                "budget/s",
                "successes",
                "min length/cm",
                "mean length/cm",
                "std length/cm",
                "mean time/s",
            ],
            rows,
            "OMPL: exact motion validator, then PathSimplifier.simplifyMax; time includes it. "
            "RRT* and BIT* use their whole budget, so their lengths vary with machine load.",
            ("mean time/s",),
        )
    )
    tables.append(anyangle_table(cfg, records))
    # Eq. 2: length against least clearance.
    rows = []
    for w in cfg.clearance_weights:
        recs = _select(records, group="clearance", value=float(w))
        if not recs:
            continue
        ok = _ok(recs)
        clear = [least_clearance_cm(r, cfg.paper_scene) for r in ok]
        rows.append(
            [
                f"{w:g}",
                f"{len(ok)}/{len(recs)}",
                _median([r["length_cm"] for r in ok]),
                _median(clear),
                _min(clear),
                _median([r["runtime_s"] for r in recs]),
            ]
        )
    tables.append(
        Table(
            "clearance_curve",
            f"Eq. 2: ESACO's length against least clearance on {ps} (planner.clearance_weight)",
            [
                "weight",
                "successes",
                "median length/cm",
                "median least clearance/cm",
                "min least clearance/cm",
                "median time/s",
            ],
            rows,
            "The final path minimises length - weight x margin over the corridors the ants "
            "found and margins beyond the workspace clearance (docs/algorithm.md, Eq. 2); least "
            f"clearance: from the gripper point's path to the boxes as given (the workspace "
            f"clearance is {cfg.paper_scene.workspace.clearance * 100:g} cm). Arm stage on.",
            ("median time/s",),
        )
    )
    # Sensitivity.
    rows = []
    for alg, param, v in (
        (a, p, v) for a in SWEEP_ALGORITHMS for p, vs in cfg.sweep.items() for v in vs
    ):
        recs = _select(records, group="sensitivity", algorithm=alg, param=param, value=float(v))
        if not recs:
            continue
        ok = _ok(recs)
        L = [r["length_cm"] for r in ok]
        search = [r["convergence_cm"][-1] for r in ok if r["convergence_cm"]]
        rows.append(
            [
                LABELS[alg],
                SWEEP_SYMBOL.get(param, param),
                f"{v:g}",
                f"{len(ok)}/{len(recs)}",
                _min(L),
                _mean(L),
                _std(L),
                _mean([s for s in search if s is not None]),
                _mean([r["iterations_to_best"] for r in recs]),
                _mean([r["runtime_s"] for r in recs]),
            ]
        )
    tables.append(
        Table(
            "sensitivity",
            f"Sensitivity of EACO and ESACO (heuristic goal) on {ps}: one parameter varied, the others at "
            "the paper's values (m=30, N=50, α=1, β=3, ρ=0.3, Q=100, ω=0.3, θ=6)",
            [
                "method",
                "parameter",
                "value",
                "successes",
                "min length/cm",
                "mean length/cm",
                "std length/cm",
                "mean search length/cm",
                "mean iterations to best",
                "mean time/s",
            ],
            rows,
            "length: the final path (smoothed for ESACO); search length: the best length the colony "
            "scored in its search (for ESACO each walk pruned of loops and fold points), before "
            "the final smoothing.",
            time_columns=("mean time/s",),
        )
    )
    return tables


def anyangle_table(cfg: BenchConfig, records: list[dict]) -> Table:
    """The any-angle planners, A* and ESACO on every scene: median length, its ratio to the exact
    optimum of the problem they solve (the inflated boxes and the arm's tool boxes), median time
    and its ratio to A*'s in the same run."""
    from core.experiments.optimum import exact_optimum
    from core.planners import make_problem

    rows = []
    for s in cfg.scenarios:
        group_c = "paper" if s is cfg.paper_scene else "scenes"
        entries = [(a, "anyangle", None) for a in ANYANGLE]
        entries.insert(3, ("esaco", group_c, "goal"))
        found = []
        for alg, group, h in entries:
            kw = dict(group=group, scene=s.name, algorithm=alg)
            if h:
                kw["heuristic"] = h
            recs = _select(records, **kw)
            if recs:
                found.append((alg, recs))
        if not found:
            continue
        checker = make_problem(s).checker
        best = min((r["length_cm"] for _, recs in found for r in _ok(recs)), default=math.inf)
        opt = math.nan
        if hasattr(checker, "boxes") and not getattr(s, "meshes", ()) and math.isfinite(best):
            ws = s.workspace
            length, _ = exact_optimum(
                s.start.position, s.goal.position, checker.boxes, (ws.min, ws.max), best / 100
            )
            opt = length * 100
        t_astar = _median([r["runtime_s"] for alg, recs in found if alg == "astar" for r in recs])
        for alg, recs in found:
            ok = _ok(recs)
            L = _median([r["length_cm"] for r in ok])
            t = _median([r["runtime_s"] for r in recs])
            rows.append(
                [
                    s.name,
                    LABELS[alg],
                    f"{len(ok)}/{len(recs)}",
                    L,
                    opt,
                    L / opt if opt == opt and opt > 0 else math.nan,
                    t,
                    t / t_astar if t_astar > 0 else math.nan,
                ]
            )
    return Table(
        "anyangle",
        "Any-angle planners beside ESACO: length against the exact optimum, time against A*",
        [
            "scene",
            "planner",
            "successes",
            "median length/cm",
            "exact optimum/cm",
            "length / optimum",
            "median time/s",
            "time / A*",
        ],
        rows,
        "Exact optimum: the edge-visibility graph of the inflated boxes (and the arm's tool "
        "boxes) with sliding bends, inside the workspace (core.experiments.optimum); a clear "
        "path is never shorter. Times: the planner's runtime_s, medians over the seeds, A* "
        "of the same run. ESACO: heuristic goal, its runs of Tables 4/7.",
        ("median time/s", "time / A*"),
    )


def _peer_row(scene: str, label: str, h: str, budget, recs: list[dict]) -> list:
    ok = _ok(recs)
    L = [r["length_cm"] for r in ok]
    return [
        scene,
        label,
        h,
        budget,
        f"{len(ok)}/{len(recs)}",
        _min(L),
        _mean(L),
        _std(L),
        _mean([r["runtime_s"] for r in recs]),
    ]


# ------------------------------------------------------------------------------------------


@dataclass
class BenchOutcome:
    tables: list[Table]
    files: list[Path]
    records: list[dict]
    seconds: float
    notes: list[str]


def run_bench(
    cfg: BenchConfig,
    out_dir: str | Path,
    workers: int | None = None,
    dask=None,
    progress=None,
    command: str = "",
    plots: bool = True,
    records: list[dict] | None = None,
) -> BenchOutcome:
    """Run the sweep (or take `records` of an earlier one) and write tables, plots, report."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    tasks = build_tasks(cfg)
    meta_path = out / "meta.json"
    if records is None:
        records = execute(tasks, workers=workers, dask=dask, progress=progress)
        seconds = time.perf_counter() - t0
        where = _where(workers, dask)
        meta = {
            "command": command,
            "date": time.strftime("%Y-%m-%d %H:%M"),
            "seconds": round(seconds, 1),
            "where": where,
            "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}",
        }
        meta_path.write_text(json.dumps(meta, indent=1) + "\n")
    else:  # tables remade from an earlier run: report that run's command and time
        seconds = time.perf_counter() - t0
        try:
            meta = json.loads(meta_path.read_text())
        except (OSError, ValueError):
            meta = {"command": command, "date": "?", "seconds": math.nan, "where": "?"}
    tables = make_tables(cfg, records)
    files: list[Path] = []
    for t in tables:
        files.extend(write(t, out))
    runs_path = out / "runs.jsonl"
    with runs_path.open("w") as f:
        for r in records:
            # Joint trajectories are kept for the paper scene's colony runs (Figs. 9 and 10).
            slim = {k: v for k, v in r.items() if k != "joint_trajectory" or r["group"] == "paper"}
            f.write(json.dumps(slim, allow_nan=True) + "\n")
    files.append(runs_path)
    notes = []
    errors = [r for r in records if r.get("error")]
    if errors:
        notes.append(f"{len(errors)} run(s) raised an error, e.g. {errors[0]['message']}")
    images: list[tuple[str, Path]] = []
    if plots:
        from core.experiments import plots as pl

        images, plot_notes = pl.make_plots(cfg, records, out)
        notes.extend(plot_notes)
        files.extend(p for _, p in images)
    report = out / "report.md"
    report.write_text(_report(cfg, tables, images, notes, meta, len(tasks)))
    files.append(report)
    return BenchOutcome(tables, files, records, seconds, notes)


def _where(workers, dask) -> str:
    if dask:
        return f"on Dask at {dask}"
    if workers == 0:
        return "in one process"
    return f"{workers or 'all'} worker processes"


def _report(cfg, tables, images, notes, meta: dict, n_tasks: int) -> str:
    head = [
        "# esaco bench",
        "",
        f"Command: `{meta.get('command') or 'esaco bench'}`  ",
        f"Date: {meta.get('date')}; machine: {meta.get('machine', platform.machine())}; "
        f"{n_tasks} runs in {meta.get('seconds', math.nan):.0f} s ({meta.get('where')}); "
        f"{cfg.runs} runs per row, first seed {cfg.seed}" + ("; quick" if cfg.quick else ""),
        "",
        "Scenes: "
        + ", ".join(s.name for s in cfg.scenarios)
        + f" (paper scene: {cfg.paper_scene.name}).",
        "",
    ]
    body = [markdown(t) for t in tables]
    pics = [f"![{title}]({p.name})\n" for title, p in images]
    tail = ["### Notes", ""] + [f"- {n}" for n in notes] if notes else []
    return (
        "\n".join(head)
        + "\n"
        + "\n".join(body)
        + "\n"
        + "\n".join(pics)
        + "\n"
        + "\n".join(tail)
        + "\n"
    )
