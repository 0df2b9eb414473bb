"""The colony's random streams and its threading: independent streams, same result on any threads."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from core import colony, planners
from core import scenario as sc

ROOT = Path(__file__).resolve().parents[2]


def test_ant_streams_are_uniform_and_unrelated():
    draws = np.array([colony.stream_draws(7, k, 64) for k in range(1, 401)])
    assert np.all((draws >= 0) & (draws < 1))
    assert abs(draws.mean() - 0.5) < 0.01
    # Neighbouring streams must not be shifted copies of each other (a bug seen once: streams
    # seeded linearly in the ant index replayed each other's draws one step later).
    for lag in (1, 2, 3):
        assert not np.any(draws[lag:, :-lag] == draws[:-lag, lag:])
    assert len(np.unique(draws)) == draws.size
    corr = np.corrcoef(draws[:-1].ravel(), draws[1:].ravel())[0, 1]
    assert abs(corr) < 0.02
    assert not np.array_equal(colony.stream_draws(1, 5, 8), colony.stream_draws(2, 5, 8))


def test_the_path_does_not_depend_on_the_number_of_threads():
    s = sc.load(ROOT / "scenarios" / "paper-scenario-1.toml")
    problem = planners.make_problem(s)
    for name in ("aco", "esaco"):
        one = planners.AntColonyPlanner(name, threads=1).solve(problem, 11)
        two = planners.AntColonyPlanner(name, threads=2).solve(problem, 11)
        three = planners.AntColonyPlanner(name, threads=3).solve(problem, 11)
        assert one.waypoints.tobytes() == two.waypoints.tobytes() == three.waypoints.tobytes()
        assert one.convergence.tobytes() == two.convergence.tobytes()


# ------------------------------------------------------------------ the decision sampler


@pytest.fixture(scope="module")
def paper_point():
    s = sc.load(ROOT / "scenarios" / "paper-3-obstacles.toml")
    return s, planners.make_problem(s, arm=False)


def exact_probabilities(problem, heur, tau, base, g, alpha, heuristic_only, cur, stamp, mark):
    """Eq. 11 / 14 written out in numpy: tau^alpha * eta^beta over the allowed moves."""
    hrow, _, eta_dir = heur
    eta_cell = hrow[:, 0]
    nbr = problem.grid.neighbors[cur]
    p = np.zeros(colony.N_MOVES)
    for d in range(colony.N_MOVES):
        j = nbr[d]
        if j < 0 or stamp[j] == mark:
            continue
        raw = tau[0, d] if tau[0, d] != 0.0 else base  # row 0: the tested cell's
        t = min(max(raw * g, planners.TAU_MIN), planners.TAU_MAX)
        p[d] = eta_cell[j] * eta_dir[d] * (1.0 if heuristic_only else t**alpha)
    return p / p.sum() if p.sum() > 0 else p


def sample(problem, heur, tau, dep, base, g, alpha, heuristic_only, cur, stamp, mark, draws):
    """`draws` decisions of `_walk` at `cur`, the cells stamped with `mark` tabu."""
    tabu = np.flatnonzero(stamp == mark).astype(np.int64)
    return colony.decision_counts(
        draws,
        3,
        problem.grid.neighbors,
        *heur,
        tau,
        dep,
        base,
        g,
        planners.TAU_MIN,
        planners.TAU_MAX,
        alpha,
        heuristic_only,
        cur,
        tabu,
    )


def cell_at(problem, cm):
    return problem.grid.attach(np.asarray(cm, dtype=np.float64) / 100, "cell")


@pytest.mark.parametrize(
    "where, deposits, tabu, alpha, heuristic_only",
    [
        ((12, 16, 3), {}, [], 1.0, False),  # no deposit: the heuristic's row
        ((12, 16, 3), {4: 30.0, 17: 5.0, 22: 0.5}, [0, 9, 13], 1.0, False),
        ((12, 16, 3), {4: 30.0, 17: 5.0}, [0, 9, 13], 1.0, True),  # omega: heuristic alone
        ((12, 16, 3), {4: 30.0, 17: 5.0, 22: 0.5}, [1, 2, 5], 1.7, False),
        # below tau0 * g (no deposit makes that; the exact scan decides)
        ((12, 16, 3), {4: 30.0, 22: 0.02}, [0, 9, 13], 1.0, False),
        ((21, 9, 12), {12: 2.0}, [], 1.0, False),  # next to the goal: the envelope rejects a lot
        ((12, 16, 3), {4: 300.0}, [d for d in range(26) if d not in (4, 11)], 1.0, False),
    ],
)
def test_a_decision_has_the_distribution_of_the_roulette_over_the_allowed_moves(
    paper_point, where, deposits, tabu, alpha, heuristic_only
):
    s, problem = paper_point
    heur = planners.heuristic_table(problem.grid, problem.goal_cell, "goal", s.planner.beta)
    n = problem.grid.n_cells
    cur = cell_at(problem, where)
    tau = np.zeros((n, colony.N_MOVES))  # row 0 is the cell's (its first deposit)
    dep = np.zeros(n, np.int64)
    base, g = 1.0, 0.7**6
    for d, v in deposits.items():
        assert problem.grid.neighbors[cur, d] >= 0
        tau[0, d] = v / g  # raw pheromone: v once evaporation is applied
        dep[cur] |= (1 << d) | (1 << colony.ROW_SHIFT)
    stamp = np.zeros(n, np.int64)
    mark = 5
    for d in tabu:
        j = problem.grid.neighbors[cur, d]
        if j >= 0:
            stamp[j] = mark
    p = exact_probabilities(problem, heur, tau, base, g, alpha, heuristic_only, cur, stamp, mark)
    draws = 200_000
    counts = sample(
        problem, heur, tau, dep, base, g, alpha, heuristic_only, cur, stamp, mark, draws
    )
    assert counts[colony.N_MOVES] == 0  # never a dead end where a move is allowed
    freq = counts[: colony.N_MOVES] / draws
    assert np.all(freq[p == 0] == 0)  # never a tabu or invalid move
    # Every move within 5 standard deviations of its exact probability (a fixed seed: the
    # bound is generous, a wrong weight or a lost normalisation moves a frequency by far more).
    sd = np.sqrt(p * (1 - p) / draws)
    assert np.all(np.abs(freq - p) <= 5 * sd + 1e-12), np.abs(freq - p) / np.maximum(sd, 1e-12)
    chi2 = (((counts[: colony.N_MOVES] - draws * p) ** 2)[p > 0] / (draws * p[p > 0])).sum()
    assert chi2 < 3 * (p > 0).sum() + 30


def test_the_sampler_tells_a_shifted_distribution_apart(paper_point):
    """The statistical test above can fail: against weights off by 20 % on one move it does."""
    s, problem = paper_point
    heur = planners.heuristic_table(problem.grid, problem.goal_cell, "goal", s.planner.beta)
    n = problem.grid.n_cells
    cur = cell_at(problem, (12, 16, 3))
    tau = np.zeros((n, colony.N_MOVES))
    dep = np.zeros(n, np.int64)
    stamp = np.zeros(n, np.int64)
    p = exact_probabilities(problem, heur, tau, 1.0, 1.0, 1.0, False, cur, stamp, 5)
    q = p.copy()
    q[int(np.argmax(p))] *= 1.2
    q /= q.sum()
    draws = 200_000
    counts = sample(problem, heur, tau, dep, 1.0, 1.0, 1.0, False, cur, stamp, 5, draws)
    freq = counts[: colony.N_MOVES] / draws
    sd = np.sqrt(q * (1 - q) / draws)
    assert not np.all(np.abs(freq - q) <= 5 * sd + 1e-12)


def test_a_dead_end_is_reported(paper_point):
    s, problem = paper_point
    heur = planners.heuristic_table(problem.grid, problem.goal_cell, "goal", s.planner.beta)
    n = problem.grid.n_cells
    cur = cell_at(problem, (12, 16, 3))
    stamp = np.zeros(n, np.int64)
    nb = problem.grid.neighbors[cur]
    stamp[nb[nb >= 0]] = 5
    counts = sample(
        problem,
        heur,
        np.zeros((n, 26)),
        np.zeros(n, np.int64),
        1.0,
        1.0,
        1.0,
        False,
        cur,
        stamp,
        5,
        100,
    )
    assert counts[colony.N_MOVES] == 100


def test_a_kept_heuristic_table_and_a_new_one_give_the_same_path(paper_point):
    s, problem = paper_point
    kept = planners.heuristic_table(problem.grid, problem.goal_cell, "goal", s.planner.beta)
    assert planners.heuristic_table(problem.grid, problem.goal_cell, "goal", s.planner.beta) is kept
    cached = planners.AntColonyPlanner("esaco").solve(problem, 4)
    problem.grid.__dict__.pop("_heuristic")  # what a new process has: no table yet
    fresh = planners.AntColonyPlanner("esaco").solve(problem, 4)
    again = planners.heuristic_table(problem.grid, problem.goal_cell, "goal", s.planner.beta)
    assert again is not kept
    for a, b in zip(kept, again):
        assert a.tobytes() == b.tobytes()
    assert cached.waypoints.tobytes() == fresh.waypoints.tobytes()
    assert cached.path.tobytes() == fresh.path.tobytes()
    # Another goal or beta is another table, not the kept one.
    other = planners.heuristic_table(problem.grid, problem.goal_cell, "goal", 2.0)
    assert other[0].tobytes() != again[0].tobytes()


def test_the_packed_pheromone_rows_read_as_a_full_table_updated_by_eq_12_and_15(paper_point):
    """`update_pheromone` keeps a row of raw pheromone only for the cells deposited on, with one
    global evaporation factor; read back through `dep`, it must equal an (N, 26) table of tau0
    evaporated on every edge and deposited on as Eq. 15 reads (docs/algorithm.md)."""
    s, problem = paper_point
    grid = problem.grid
    n = grid.n_cells
    ants, rho, q, theta2 = 4, 0.3, 70.0, 36.0
    rng = np.random.default_rng(2)
    tau = np.zeros((n, colony.N_MOVES))
    dep = np.zeros(n, np.int64)
    state = np.array([1.0, planners.TAU0, np.inf, 0.0, 0.0, 0.0])
    best = np.zeros(n + 1, np.int8)
    full = np.full((n, colony.N_MOVES), planners.TAU0)  # effective pheromone, every edge
    delta = planners.heuristic_table(grid, problem.goal_cell, "goal", s.planner.beta)[1]
    for _ in range(12):
        ant_dirs = np.zeros((ants, n + 1), np.int8)
        moves = np.zeros(ants, np.int64)
        lengths = rng.uniform(20, 40, ants)
        for k in range(ants):  # a random walk of valid moves from the start
            cur = problem.start_cell
            for i in range(rng.integers(3, 30)):
                ok = np.flatnonzero(grid.neighbors[cur] >= 0)
                d = int(rng.choice(ok))
                ant_dirs[k, i] = d
                cur = grid.neighbors[cur, d]
                moves[k] = i + 1
        colony.update_pheromone(
            delta,
            tau,
            dep,
            state,
            planners.TAU_MAX,
            problem.start_cell,
            ants,
            rho,
            q,
            theta2,
            1.0,
            ant_dirs,
            moves,
            lengths,
            best,
        )
        full *= 1 - rho
        deposits = [(ant_dirs[k], moves[k], (q - theta2) / lengths[k]) for k in range(ants)]
        deposits.append((best, int(state[3]), (q - theta2) / state[2]))  # the elite ant
        for dirs, m, amount in deposits:
            cur = problem.start_cell
            for d in dirs[:m]:
                full[cur, d] = min(full[cur, d] + amount, planners.TAU_MAX)
                cur = grid.neighbors[cur, d]
    g, base = state[0], state[1]
    rows = (dep >> colony.ROW_SHIFT) - 1
    assert len(np.unique(rows[rows >= 0])) == int(state[5]) == (rows >= 0).sum()
    read = np.full((n, colony.N_MOVES), base * g)
    has = np.flatnonzero(rows >= 0)
    raw = tau[rows[has]]
    read[has] = np.where(raw == 0.0, base, raw) * g
    np.testing.assert_allclose(read, full, rtol=1e-12)
    # The move bits say exactly which edges were deposited on.
    bits = (dep[:, None] >> np.arange(colony.N_MOVES)) & 1
    assert np.array_equal(bits.astype(bool), ~np.isclose(full, base * g, rtol=1e-12, atol=0))


def test_the_sight_length_is_the_greedy_line_of_sight_of_segment_free(paper_point):
    """`sight_length` (its own scalar slab test, cells followed on the lattice by their moves)
    against the greedy line of sight written with `geometry_jit.segment_free` on the grid's
    coordinates, on random walks among the paper's boxes and random boxes that touch, graze and
    miss the walks."""
    from core.geometry_jit import segment_free

    s, problem = paper_point
    grid = problem.grid
    coords = grid.coords / 0.01
    rng = np.random.default_rng(5)
    tol = problem.checker.tol / 0.01
    for trial in range(60):
        boxes = np.ascontiguousarray(problem.checker.boxes, dtype=np.float64) / 0.01
        if trial % 2:  # random boxes, some on grid planes exactly
            lo = rng.integers(0, 20, (4, 3)).astype(float) + rng.choice([0.0, 0.5, 1e-9], (4, 3))
            boxes = np.hstack([lo, lo + rng.integers(1, 6, (4, 3))])
        cells = [problem.start_cell]
        for _ in range(int(rng.integers(2, 40))):
            nb = grid.neighbors[cells[-1]]
            cells.append(int(rng.choice(nb[nb >= 0])))
        cells = np.array(cells, dtype=np.int64)
        a, want = 0, 0.0
        while a < len(cells) - 1:
            j = a + 1
            while j + 1 < len(cells) and segment_free(
                coords[cells[a]], coords[cells[j + 1]], boxes, tol
            ):
                j += 1
            want += float(np.linalg.norm(coords[cells[j]] - coords[cells[a]]))
            a = j
        # The walk as sight_length follows it: the lattice's axes, the moves from the start.
        dirs = np.array(
            [np.flatnonzero(grid.neighbors[c] == n)[0] for c, n in zip(cells[:-1], cells[1:])],
            dtype=np.int8,
        )
        axes, steps, start_ijk = grid.lattice(problem.start_cell, 0.01)
        got = colony.sight_length(axes, steps, start_ijk, dirs, len(cells), boxes, tol)
        assert got == pytest.approx(want, rel=1e-12, abs=1e-12), trial


def _layer_env():
    import os

    return {k: v for k, v in os.environ.items() if k != "NUMBA_THREADING_LAYER"}


def _layer_of(code: str) -> str:
    import subprocess
    import sys

    p = subprocess.run(
        [sys.executable, "-c", code + "; from core import planners; planners.warm_up(); "
         "import numba; print(numba.threading_layer())"],
        capture_output=True, text=True, cwd=ROOT, env=_layer_env(), timeout=300,
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    return p.stdout.strip()


def test_the_colony_runs_on_tbb_in_every_planning_process():
    """./dev.sh installs libgomp1 and libtbb12. A plan's process runs the loop on TBB, whose idle
    workers sleep (GNU OpenMP's spin, and lose the core to any other busy process:
    docs/benchmarks.md), and so does a process that forks planning children after planning
    (`core.jit.fork_safe`: the fork server of `esaco bench`), where GNU OpenMP cannot go."""
    import ctypes.util

    if ctypes.util.find_library("gomp") is None or ctypes.util.find_library("tbb") is None:
        pytest.skip("no libgomp or libtbb on this machine (./dev.sh setup installs both)")
    assert _layer_of("import core") == "tbb"
    assert _layer_of("from core import jit; jit.fork_safe()") == "tbb"


def test_the_plan_is_the_same_on_every_threading_layer():
    """The path must not depend on the layer: the same plan on OpenMP, TBB and numba's workqueue
    layer, key for key (timings aside), each in a process of its own on two threads."""
    import json
    import subprocess
    import sys

    def plan(**extra):
        r = subprocess.run(
            [sys.executable, "-m", "esaco_tui.cli", "plan", "scenarios/paper-scenario-1.toml",
             "--json", "--seed", "5", "--algorithm", "esaco"],
            capture_output=True, text=True, cwd=ROOT, env={**_layer_env(), **extra}, timeout=300,
        )  # fmt: skip
        assert r.returncode == 0, r.stderr
        run = json.loads(r.stdout.splitlines()[0])
        return {k: v for k, v in run.items() if not k.endswith("_s")}

    first = plan(ESACO_THREADS="2")
    assert first["success"]
    for layer in ("omp", "tbb", "workqueue"):
        assert plan(ESACO_THREADS="2", NUMBA_THREADING_LAYER=layer) == first, layer


def test_a_fork_of_a_process_that_ran_openmp_plans_the_same_on_one_thread():
    """GNU OpenMP cannot run in a fork of a process that ran it (numba ends the child). Such a
    fork (a user's multiprocessing pool, say) plans on the loop's one-thread twin
    (`colony.run_iterations_serial`): the same path, and the child lives."""
    import subprocess
    import sys

    code = """
import os, sys
from core import jit, planners, scenario as sc
s = sc.load("scenarios/paper-3-obstacles.toml")
p = planners.make_problem(s, arm=False)
r = planners.get_planner("esaco").solve(p, 4, s.planner)
import numba
print(numba.threading_layer(), jit.parallel_ok(), flush=True)
pid = os.fork()
if pid == 0:
    r2 = planners.get_planner("esaco").solve(p, 4, s.planner)
    same = r2.path.tobytes() == r.path.tobytes() and r2.path_length == r.path_length
    print(jit.parallel_ok(), same, flush=True)
    os._exit(0 if same else 1)
_, status = os.waitpid(pid, 0)
print(os.waitstatus_to_exitcode(status))
"""
    p = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True, text=True, cwd=ROOT,
        env={**_layer_env(), "NUMBA_THREADING_LAYER": "omp"}, timeout=300,
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    lines = p.stdout.split("\n")
    if not lines[0].startswith("omp"):
        pytest.skip(f"numba's layer here is {lines[0].split()[0]}, not GNU OpenMP")
    assert lines[:3] == ["omp True", "False True", "0"], (p.stdout, p.stderr)


def test_the_colonys_scratch_buffers_are_written_before_they_are_read(monkeypatch):
    """`planners.scratch` hands out uncleared memory (np.empty) for the walks, the ants' moves,
    the kept paths and the pheromone table (a row is cleared when a cell first gets one). Filled
    with -1 (no move, no cell, a negative pheromone) instead, every planner gives the same runs
    bit for bit: nothing is read before it is written."""
    s = sc.load(ROOT / "scenarios" / "paper-3-obstacles.toml")
    problem = planners.make_problem(s, arm=True)

    def runs():
        out = []
        for name in ("aco", "eaco", "esaco"):
            for threads in (1, 2):
                r = planners.AntColonyPlanner(name, threads=threads).solve(problem, 7)
                out.append((r.path.tobytes(), r.waypoints.tobytes(), r.convergence.tobytes()))
        return out

    plain = runs()
    monkeypatch.setattr(planners, "scratch", lambda shape, dtype: np.full(shape, -1, dtype))
    assert runs() == plain


def _walk_once(problem, heur, k, seen, stamp, drop, cells, dirs, die, max_steps):
    s = problem.scenario
    n = problem.grid.n_cells
    rng = np.empty(1, np.uint64)
    rng[0] = colony.stream_seed(3, k + 1)
    return colony._walk(
        problem.grid.neighbors,
        *heur,
        np.zeros((n, colony.N_MOVES)),
        np.zeros(n, np.int64),
        planners.TAU0,
        1.0,
        planners.TAU_MIN,
        planners.TAU_MAX,
        problem.start_cell,
        problem.goal_cell,
        s.planner.alpha,
        s.planner.omega,
        True,
        die,
        stamp,
        seen,
        drop,
        cells,
        dirs,
        max_steps,
        rng,
    )


@pytest.mark.parametrize("die, max_steps", [(False, None), (True, None), (False, 300)])
def test_each_ant_leaves_its_threads_tabu_bits_clear_and_walks_as_on_fresh_ones(
    paper_point, die, max_steps
):
    """The tabu bits of a thread (`seen`, a bit a cell) are shared by its ants in turn: each
    ant clears its own (the walk's cells and those it stepped back from) when it is done,
    arrived or not, so the next one walks as it would with fresh bits and stamps."""
    # the paper's literal heuristic (no pull to the goal): the walks wander, step back from dead
    # ends, some far from the walk's cells (in other words of the bits), and, with `die` or few
    # steps allowed, fail
    s, problem = paper_point
    heur = planners.heuristic_table(problem.grid, problem.goal_cell, "paper", s.planner.beta)
    n = problem.grid.n_cells
    steps = 4 * n if max_steps is None else max_steps
    seen = np.zeros(n // 64 + 1, np.int64)
    stamp = np.full(n, -1, np.int64)  # scratch: read only where a bit is set
    drop = np.full(n + 2, -1, np.int64)
    cells = np.full(n + 1, -1, np.int64)
    dirs = np.full(n + 1, -1, np.int8)
    outcomes = set()
    for k in range(60):
        L = _walk_once(problem, heur, k, seen, stamp, drop, cells, dirs, die, steps)
        walk = cells[:L].copy()
        outcomes.add((bool(L > 0), bool(drop[0] > 0)))
        if L > 0:
            # set: the bits of the walk's cells and of those stepped back from, and no others
            dropped = drop[1 : 1 + drop[0]]
            assert not np.isin(dropped, walk).any()
            both = np.concatenate([walk, dropped])
            assert (seen[both >> 6] >> (both & 63) & 1).all()
            assert sum(bin(w & (2**64 - 1)).count("1") for w in seen.tolist()) == len(both)
            # what walk_ants does once the walk is scored
            colony.clear_seen(seen, cells, L, drop)
        assert not seen.any(), f"ant {k} left tabu bits set"
        fresh = [
            np.zeros(n // 64 + 1, np.int64),
            np.full(n, -1, np.int64),
            np.full(n + 2, -1, np.int64),
            np.full(n + 1, -1, np.int64),
            np.full(n + 1, -1, np.int8),
        ]
        L2 = _walk_once(problem, heur, k, *fresh[:3], fresh[3], fresh[4], die, steps)
        assert L2 == L and np.array_equal(fresh[3][:L2], walk)
    # the cases the clearing must cover were met: walks that failed where they may, and walks
    # with cells stepped back from where the ant steps back
    if die or max_steps is not None:
        assert any(not arrived for arrived, _ in outcomes)
    if not die:
        assert any(stepped_back for _, stepped_back in outcomes)


def test_clearing_an_ants_tabu_bits_covers_the_cells_it_stepped_back_from():
    # cells stepped back from can lie far from the walk's cells, in words of their own
    n = 10_000
    seen = np.zeros(n // 64 + 1, np.int64)
    cells = np.array([5, 6, 70, -1], np.int64)
    drop = np.array([2, 4_000, 9_999, -1], np.int64)
    for c in (5, 6, 70, 4_000, 9_999):
        seen[c >> 6] |= np.int64(1) << (c & 63)
    colony.clear_seen(seen, cells, 3, drop)
    assert not seen.any()
