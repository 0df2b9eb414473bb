"""The ant colony on the grid: transition (Eqs. 11 and 14), deposit (Eqs. 12-13 and 15-16).

The whole iteration loop is compiled with numba (`cache=True`, so the compile is paid once per
machine, not once per process): `run_iterations` runs a block of iterations, each one the ants'
walks (`walk_ants`, the ants split into chunks that run in parallel, `prange`) and then
`update_pheromone`, which keeps the best path and updates the pheromone. The Python caller
(core.planners) gets control back between blocks of a few iterations, to report progress and
honour cancel. See docs/algorithm.md for every equation and how the paper is read.

Pheromone lives on directed edges `(cell, move)`. Evaporation is applied lazily through one global
factor `g` (tau_effective = tau_raw * g), so an iteration costs what its ants touch, not the size of
the grid; the bounds [tau_min, tau_max] are applied where pheromone is read and deposited. An edge
never deposited on reads `base`, the raw value every edge started with (TAU0, scaled with the table
when it is renormalised). Only cells with a deposit have a row of raw values (`tau[row]`, rows
given out in the order of first deposits, `dep` holds each cell's row and which of its moves were
deposited on); a row is cleared when it is given out, and a zero reads as `base` too. The table
itself is never cleared (`core.planners.scratch`: np.zeros cleared all of it on every run, 3.7 MB
on the paper grid, 29 MB at 0.5 cm) and the rows in use are packed, so a fine grid's table is
neither filled up front nor touched all over; the values read are the same as from an (N, 26)
table filled with TAU0.
"""

from __future__ import annotations

import numpy as np

from core.jit import fetch_add, njit, prange, prefetch

N_MOVES = 26
# `dep[i]` (int64): bit d set when move d of cell i has been deposited on, and from bit ROW_SHIFT
# up the cell's row of `tau` plus one (0: no row yet).
ROW_SHIFT = 32
MOVE_BITS = (1 << N_MOVES) - 1

# The parallel loop's threading layer is chosen where numba is loaded (core.jit._numba): GNU
# OpenMP, or TBB in a process that forks planning children, else numba's workqueue layer.


# The index of a 32-bit word's single set bit: (bit * _DEBRUIJN) mod 2^32, shifted right by 27,
# indexes _BIT_INDEX (a de Bruijn sequence; a move mask has 26 bits).
_DEBRUIJN = 0x077CB531
_BIT_INDEX = np.array(
    [0, 1, 28, 2, 29, 14, 24, 3, 30, 22, 20, 15, 25, 17, 4, 8,
     31, 27, 13, 23, 21, 19, 16, 7, 26, 12, 18, 6, 11, 5, 10, 9],
    dtype=np.int64,
)  # fmt: skip
assert all(_BIT_INDEX[(((1 << i) * _DEBRUIJN) & 0xFFFFFFFF) >> 27] == i for i in range(32))

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)


@njit(cache=True, inline="always")
def _mix(z):
    """SplitMix64's output function: a bijective scramble of a 64-bit word."""
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    return z ^ (z >> np.uint64(31))


@njit(cache=True, inline="always")
def _next(z):
    """One step of SplitMix64 on the state z: (new state, uniform [0, 1)). Scalars only, so the
    hot loops keep the state in a register (an array argument would be reference-counted at
    every call)."""
    z = z + _GOLDEN
    return z, np.float64(_mix(z) >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True, inline="always")
def _rand(rng):
    """Uniform [0, 1) from a SplitMix64 stream (state in rng[0]). SplitMix64 is a tiny, well-tested
    generator; numba's np.random has one stream per thread, which would make results depend on
    how ants are spread over threads."""
    z, u = _next(rng[0])
    rng[0] = z
    return u


@njit(cache=True)
def stream_seed(seed, index):
    """The starting state of stream `index` of a run seeded with `seed`. Both are scrambled, so
    streams of neighbouring indices start at unrelated points of the SplitMix64 sequence."""
    return _mix(_mix(np.uint64(seed) + _GOLDEN) ^ _mix(np.uint64(index) * _GOLDEN + _MIX1))


# A decision by rejection: this many draws from all valid moves before the exact scan of the
# allowed ones decides (`_walk`), and this many uniform proposals for one heuristic draw before
# its exact roulette does (`_walk`).
TRIES = 8
PROPOSALS = 16
# How many moves ahead of a deposit the line of its cell's `dep` is asked for (`_deposit`).
AHEAD = 4


@njit(cache=True, nogil=True)
def heuristic_rows(nbr, delta, eta_cell, eta_dir):
    """(N, 4) float64, per cell i what `_walk` reads of the heuristic, in one cache line:
    [eta_cell[i], htot, hmax, valid] with htot the sum of eta^beta = eta_cell[j] * eta_dir[d]
    over the cell's valid moves (in move order), hmax its largest term and `valid` the bits of the
    valid moves (an integer below 2^26, exact in a float). A function of the problem alone (grid,
    goal, heuristic, beta): the planner keeps it with the grid (`core.planners.heuristic_table`).
    Raises if the grid's moves are not cell + delta[d]."""
    n = nbr.shape[0]
    out = np.zeros((n, 4))
    for i in range(n):
        v = 0
        total = 0.0
        top = 0.0
        for d in range(N_MOVES):
            j = nbr[i, d]
            if j >= 0:
                if j != i + delta[d]:
                    raise ValueError("a grid move is not cell + delta[d]")
                v |= 1 << d
                h = eta_cell[j] * eta_dir[d]
                total += h
                if h > top:
                    top = h
        out[i, 0] = eta_cell[i]
        out[i, 1] = total
        out[i, 2] = top
        out[i, 3] = v
    return out


@njit(cache=True, inline="always")
def _tabu(word, c):
    """Whether cell c's bit is set in `word`, the word c >> 6 of an ant's tabu bits (`_walk`).
    Scalars only, as `_next`: an array argument would be reference-counted at every call."""
    return ((word >> (c & 63)) & 1) != 0


@njit(cache=True, inline="always")
def _clamp(t, tau_min, tau_max):
    if t < tau_min:
        return tau_min
    if t > tau_max:
        return tau_max
    return t


@njit(cache=True)
def _walk(
    nbr,
    hrow,
    delta,
    eta_dir,
    tau,
    dep,
    base,
    g,
    tau_min,
    tau_max,
    start,
    goal,
    alpha,
    omega,
    use_omega,
    die,
    stamp,
    seen,
    drop,
    cells,
    dirs,
    max_steps,
    rng,
):
    """One ant from start to goal. Fills cells[:L] and dirs[:L-1]; returns L (0 if it failed).

    `hrow` is `heuristic_rows` (eta_cell, htot, hmax and the valid moves of each cell), eta_cell
    and `eta_dir` already raised to the power beta (their product is eta^beta); `delta[d]` is the
    index offset of move d (the move d from cell i, when valid, goes to i + delta[d]).

    The cells this ant has visited (tabu) are the set bits of `seen` (bit c & 63 of word c >> 6;
    all clear when the ant starts, and cleared again when it is done: `clear_seen`), and
    `stamp[c]` is the position of such a cell on the walk (read only where its bit is set, so
    never cleared), which lets `_remove_loops` find walk cells. The cells the ant stepped back
    from are `drop[1 : 1 + drop[0]]`. The bits are 1/64 of the stamps' size: at 0.25 cm (1 M
    cells) 128 KB a thread, which stays in the core's cache where the stamps (8 MB) did not,
    so the tabu tests, several a decision, read no memory that misses.

    Eq. 11 (ACO) or Eq. 14 (EACO, `use_omega`): for each decision omega0 ~ U[0, 1]; omega0 <= omega
    chooses by the heuristic alone, otherwise by pheromone and heuristic. Moves to cells already
    visited by this ant are not allowed (tabu). At a dead end the ant steps back (the cell it leaves
    stays tabu) or, with `die`, gives up.

    How a decision is made. Its distribution is the roulette over the allowed moves with weights
    w_d = tau_d^alpha * eta_d^beta (eta_d^beta alone by the heuristic): the distribution over all
    valid moves conditioned on the move's cell not being tabu. So a move is drawn from the valid
    moves and kept when its cell is not tabu (rejection; only the drawn cell's tabu bit is read); after
    TRIES tabu draws (mostly a dead end) the exact scan of the allowed moves decides, the roulette
    as it was always made. Both ways give that same distribution.

    The draw from the valid moves reads no more than it must. Bit d of `dep[cur]` is set when move
    d of the cell has been deposited on; every other move has the pheromone c0 = tau0 * g
    (clamped), and a deposit only adds to tau0, so w_d = c0^alpha * eta_d^beta + x_d with the
    excess x_d = (tau_d^alpha - c0^alpha) * eta_d^beta >= 0 on the deposited moves alone (a tabu
    one's excess is left out: it would be rejected). With probability c0^alpha * htot / (c0^alpha *
    htot + sum x) the draw is the heuristic's draw, eta_d^beta / htot, else a deposited move by
    its excess. The heuristic's draw is itself by rejection: a move d uniform over the 26, kept
    when it is valid and u * hmax < eta_d^beta (hmax the cell's largest weight), so it reads one
    weight; after PROPOSALS proposals (next to the goal the weights differ a lot) its exact
    roulette over the valid moves decides. By the heuristic alone only the heuristic's draw is
    made. Every step is exact, so the decision has Eq. 11's (Eq. 14's) distribution; what changes
    is which uniforms of the ant's stream are used (tests/unit/test_colony.py).

    Written as one function on purpose: numba reference-counts the array arguments of every call,
    even an inlined one, which cost more than a decision itself.

    On a grid whose tables outgrow the core's cache (0.25 cm: 1 M cells) most of a decision is
    waiting on memory, a miss costing about 150 ns on the machines of docs/benchmarks.md. So the
    lines a decision is about to read are asked for (`prefetch`, a hint that changes no value)
    beside the load it waits on: a proposed move's dep with its eta, the cell's row of tau
    before its deposited moves are read.
    """
    ex_d = np.empty(N_MOVES, np.int64)
    ex_cum = np.empty(N_MOVES, np.float64)
    cand_d = np.empty(N_MOVES, np.int64)
    w = np.empty(N_MOVES, np.float64)
    # The pheromone of a move no ant has deposited on, as Eq. 11 reads it (tau0 * g, clamped).
    c0 = _clamp(base * g, tau_min, tau_max)
    c0a = c0 if alpha == 1.0 else c0**alpha
    z = rng[0]
    cells[0] = start
    stamp[start] = 0
    seen[start >> 6] |= np.int64(1) << (start & 63)
    n_cells = 1
    n_drop = 0
    steps = 0
    ok = True
    while cells[n_cells - 1] != goal:
        cur = cells[n_cells - 1]
        heuristic_only = False
        if use_omega:
            z, u = _next(z)
            heuristic_only = u <= omega
        vm = np.int64(hrow[cur, 3])
        ht = hrow[cur, 1]
        hm = hrow[cur, 2]
        # The excess of the deposited, allowed moves (running sums, in move order).
        n_ex = 0
        ex = 0.0
        dv = dep[cur]
        row = (dv >> ROW_SHIFT) - 1  # the cell's row of tau; -1: never deposited on
        if not heuristic_only:
            m = dv & MOVE_BITS
            if row >= 0:
                prefetch(tau, row)
            while m != 0:  # the deposited moves, lowest first (one pass per set bit)
                low = m & -m
                m ^= low
                e = _BIT_INDEX[((low * _DEBRUIJN) & 0xFFFFFFFF) >> 27]
                j = cur + delta[e]
                if not _tabu(seen[j >> 6], j):
                    t = tau[row, e]
                    if t == 0.0:
                        t = base
                    t = _clamp(t * g, tau_min, tau_max)
                    x = ((t if alpha == 1.0 else t**alpha) - c0a) * (hrow[j, 0] * eta_dir[e])
                    if x < 0.0:  # below tau0 * g: no deposit makes that; scan exactly
                        ex = np.inf
                    ex += x
                    ex_d[n_ex] = e
                    ex_cum[n_ex] = ex
                    n_ex += 1
        plain = c0a * ht
        total = plain + ex
        d = -1
        if ht > 0.0 and ht < np.inf and total < np.inf:
            for _ in range(TRIES):
                c = -1
                if n_ex > 0:
                    z, u = _next(z)
                    r = u * total
                    if r >= plain:
                        r -= plain
                        for k in range(n_ex):
                            if ex_cum[k] > r:
                                c = ex_d[k]
                                break
                        if c < 0:
                            continue  # r within rounding of the total: draw again
                if c < 0:  # the heuristic's draw
                    for _p in range(PROPOSALS):
                        z, u = _next(z)
                        q = int(u * N_MOVES)
                        if q < N_MOVES and (vm >> q) & 1:
                            jq = cur + delta[q]
                            # Accepted, the next decision reads dep[jq]: its line comes in
                            # beside hrow[jq]'s.
                            prefetch(dep, jq)
                            z, u = _next(z)
                            if u * hm < hrow[jq, 0] * eta_dir[q]:
                                c = q
                                break
                    if c < 0:
                        z, u = _next(z)
                        r = u * ht
                        acc = 0.0
                        for q in range(N_MOVES):
                            if (vm >> q) & 1:
                                acc += hrow[cur + delta[q], 0] * eta_dir[q]
                                c = q  # the last valid move, if r is within rounding of ht
                                if acc > r:
                                    break
                jc = cur + delta[c]
                if not _tabu(seen[jc >> 6], jc):
                    d = c
                    break
        if d < 0:
            # The exact roulette over the allowed moves (Eq. 11 / 14 weights of the valid moves
            # to cells not visited yet).
            n = 0
            tot = 0.0
            for q in range(N_MOVES):
                j = nbr[cur, q]
                if j < 0 or _tabu(seen[j >> 6], j):
                    continue
                h = hrow[j, 0] * eta_dir[q]
                if heuristic_only:
                    wt = h
                else:
                    t = tau[row, q] if row >= 0 else 0.0
                    if t == 0.0:
                        t = base
                    t = _clamp(t * g, tau_min, tau_max)
                    wt = (t if alpha == 1.0 else t**alpha) * h
                cand_d[n] = q
                w[n] = wt
                tot += wt
                n += 1
            if n > 0:
                pick = n - 1
                if tot > 0.0 and np.isfinite(tot):
                    z, u = _next(z)
                    r = u * tot
                    acc = 0.0
                    for t_i in range(n):
                        acc += w[t_i]
                        if acc >= r:
                            pick = t_i
                            break
                else:
                    z, u = _next(z)
                    pick = int(u * n)
                    if pick >= n:
                        pick = n - 1
                d = cand_d[pick]
        if d < 0:
            if die:
                ok = False
                break
            n_cells -= 1  # step back; the dead-end cell stays tabu
            drop[1 + n_drop] = cur
            n_drop += 1
            if n_cells == 0:
                ok = False
                break
            continue
        j = cur + delta[d]
        dirs[n_cells - 1] = d
        cells[n_cells] = j
        stamp[j] = n_cells
        seen[j >> 6] |= np.int64(1) << (j & 63)
        n_cells += 1
        steps += 1
        if steps > max_steps:
            ok = False
            break
    rng[0] = z
    drop[0] = n_drop
    if not ok:
        clear_seen(seen, cells, n_cells, drop)
        return 0
    return n_cells


@njit(cache=True, inline="always")
def clear_seen(seen, cells, n_cells, drop):
    """Clear an ant's bits of `seen` (`_walk`): the words of its walk's cells and of the cells
    it stepped back from, whose bits are all that ant's."""
    for i in range(n_cells):
        seen[cells[i] >> 6] = 0
    for i in range(drop[0]):
        seen[drop[1 + i] >> 6] = 0


@njit(cache=True)
def _remove_loops(hrow, delta, cells, dirs, n_cells, stamp, seen, out_dirs):
    """ESACO's in-search smoothing, first half: from each cell of the walk, jump to the farthest
    later cell of the walk that is one valid move away (this removes loops and detours).

    The walk's own stamps tell where a cell is on it, for the cells whose `seen` bit is set
    (`_walk`); a cell the ant stepped back from keeps a stale position, so a position counts
    only where the walk has that cell. Only the few neighbours on the walk read their stamp.
    Writes the loop-free walk's moves to `out_dirs` and returns its number of cells."""
    m = 1
    i = 0
    while i < n_cells - 1:
        cur = cells[i]
        best = i + 1
        best_d = dirs[i]
        vm = np.int64(hrow[cur, 3])
        for d in range(N_MOVES):
            if (vm >> d) & 1:
                j = cur + delta[d]
                if not _tabu(seen[j >> 6], j):
                    continue
                p = stamp[j]
                if p > best and p < n_cells and cells[p] == j:
                    best = p
                    best_d = d
        out_dirs[m - 1] = best_d
        m += 1
        i = best
    return m


@njit(cache=True)
def sight_length(axes, steps, start_ijk, dirs, m, boxes, tol):
    """ESACO's in-search smoothing, second half: the length of the walk once needless fold points
    are dropped (greedy line of sight between grid vertices, exact against the inflated boxes).

    The walk is its m cells from the lattice indices `start_ijk` by the moves `dirs[:m - 1]`
    (`steps[d]`: move d's step on each axis), and a cell's coordinates are the lattice's axes
    (`axes[a, i]`, the grid's coordinates in the colony's unit, bit for bit: the grid builds them
    axis by axis). The cells are read in walk order, so a running index follows them; three
    small tables stay in the core's cache where the grid's (N, 3) coordinates (25 MB at
    0.25 cm) were read a cell at a time.

    The sight test is `geometry_jit.segment_free(coords[a], coords[b], boxes, tol)`, the same slab
    arithmetic written out on scalars here: array views per segment and per box, and calls with
    array arguments, cost more than the test."""
    a = 0
    total = 0.0
    # Cell a's indices, and cell j's (j runs ahead of a).
    ia0 = start_ijk[0]
    ia1 = start_ijk[1]
    ia2 = start_ijk[2]
    while a < m - 1:
        pa0 = axes[0, ia0]
        pa1 = axes[1, ia1]
        pa2 = axes[2, ia2]
        j = a + 1
        d = dirs[a]
        ij0 = ia0 + steps[d, 0]
        ij1 = ia1 + steps[d, 1]
        ij2 = ia2 + steps[d, 2]
        while j + 1 < m:
            d = dirs[j]
            ib0 = ij0 + steps[d, 0]
            ib1 = ij1 + steps[d, 1]
            ib2 = ij2 + steps[d, 2]
            free = True
            for b in range(boxes.shape[0]):
                t0 = 0.0
                t1 = 1.0
                hit = True
                for ax in range(3):
                    lo = boxes[b, ax] - tol
                    hi = boxes[b, 3 + ax] + tol
                    if ax == 0:
                        pa = pa0
                        dd = axes[0, ib0] - pa
                    elif ax == 1:
                        pa = pa1
                        dd = axes[1, ib1] - pa
                    else:
                        pa = pa2
                        dd = axes[2, ib2] - pa
                    if abs(dd) < 1e-300:
                        if pa < lo or pa > hi:
                            hit = False
                            break
                    else:
                        ta = (lo - pa) / dd
                        tb = (hi - pa) / dd
                        if ta > tb:
                            ta, tb = tb, ta
                        if ta > t0:
                            t0 = ta
                        if tb < t1:
                            t1 = tb
                        if t0 > t1:
                            hit = False
                            break
                if hit:
                    free = False
                    break
            if not free:
                break
            j += 1
            ij0 = ib0
            ij1 = ib1
            ij2 = ib2
        dx = axes[0, ij0] - pa0
        dy = axes[1, ij1] - pa1
        dz = axes[2, ij2] - pa2
        total += np.sqrt(dx * dx + dy * dy + dz * dz)
        a = j
        ia0 = ij0
        ia1 = ij1
        ia2 = ij2
    return total


@njit(cache=True)
def _deposit(delta, tau, dep, used, base, g, tau_max, start, dirs, n_moves, amount):
    """Deposit `amount` (raw: amount / g) on the moves `dirs` from `start`. A cell gets its row of
    `tau` on its first deposit (rows in the order of deposits, `used` of them so far), so the
    rows a run touches are packed at the top of the table; returns the new `used`."""
    cur = start
    raw = amount / g
    cap = tau_max / g
    ahead = cur  # the cell AHEAD moves on, whose dep line is asked for now
    for i in range(min(AHEAD, n_moves)):
        ahead += delta[dirs[i]]
    for i in range(n_moves):
        d = dirs[i]
        if i + AHEAD < n_moves:
            prefetch(dep, ahead)
            ahead += delta[dirs[i + AHEAD]]
        v = dep[cur]
        row = (v >> ROW_SHIFT) - 1
        if row < 0:
            row = used
            used += 1
            v |= (row + 1) << ROW_SHIFT
            for e in range(N_MOVES):  # a new row: the table is uncleared memory (see above)
                tau[row, e] = 0.0
        old = tau[row, d]
        if old == 0.0:
            old = base
        x = old + raw
        tau[row, d] = x if x < cap else cap
        dep[cur] = v | (np.int64(1) << np.int64(d))
        cur += delta[d]  # the move's cell (nbr[cur, d], without reading the neighbour table)
    return used


@njit(cache=True, nogil=True)
def walk_ants(
    claim,
    iteration,
    seed,
    nbr,
    step_len,
    hrow,
    delta,
    eta_dir,
    axes,
    steps,
    start_ijk,
    boxes,
    tol,
    tau,
    dep,
    base,
    g,
    tau_min,
    tau_max,
    start,
    goal,
    ants,
    alpha,
    omega,
    use_omega,
    die,
    smooth,
    stamp,
    seen,
    drop,
    walk_cells,
    walk_dirs,
    ant_dirs,
    ant_moves,
    ant_len,
    max_steps,
):
    """Walk ants of one iteration (the pheromone is only read), scoring each one, until none is
    left: each takes the next ant from the shared counter `claim[0]` (`fetch_add`), so the threads
    of the parallel loop share the ants as they go, however long each walk is.

    Each ant draws from its own random stream, seeded from (seed, iteration, ant), and leaves
    its thread's tabu bits clear when it is done (`clear_seen`), so ants can walk on several
    threads (this function releases the GIL) and the result is the same bit for bit whatever
    the number of threads and whichever thread walks which ant. The buffers (stamp, seen, drop,
    walk_cells, walk_dirs) belong to the calling thread; ant_dirs, ant_moves and
    ant_len are written only at the rows of the ants taken.
    """
    rng = np.empty(1, np.uint64)
    while True:
        k = fetch_add(claim, 0)
        if k >= ants:
            break
        mark = iteration * ants + k + 1
        rng[0] = stream_seed(seed, mark)
        L = _walk(
            nbr,
            hrow,
            delta,
            eta_dir,
            tau,
            dep,
            base,
            g,
            tau_min,
            tau_max,
            start,
            goal,
            alpha,
            omega,
            use_omega,
            die,
            stamp,
            seen,
            drop,
            walk_cells,
            walk_dirs,
            max_steps,
            rng,
        )
        if L == 0:
            ant_moves[k] = 0
            ant_len[k] = np.inf
            continue
        if smooth:
            m = _remove_loops(hrow, delta, walk_cells, walk_dirs, L, stamp, seen, ant_dirs[k])
            ant_len[k] = sight_length(axes, steps, start_ijk, ant_dirs[k], m, boxes, tol)
            ant_moves[k] = m - 1
        else:
            length = 0.0
            for i in range(L - 1):
                ant_dirs[k, i] = walk_dirs[i]
                length += step_len[walk_dirs[i]]
            ant_len[k] = length
            ant_moves[k] = L - 1
        clear_seen(seen, walk_cells, L, drop)


@njit(cache=True)
def update_pheromone(
    delta,
    tau,
    dep,
    state,
    tau_max,
    start,
    ants,
    rho,
    deposit_q,
    theta2,
    elite,
    ant_dirs,
    ant_moves,
    ant_len,
    best_dirs,
):
    """After all ants of an iteration have walked: keep the best path so far, evaporate, deposit.

    `state` is a float64 array [g, base, best_len, best_moves, n_arrived, rows] (base: the raw
    value of an edge never deposited on, see the module's docstring; rows: how many rows of `tau`
    cells have taken, `dep`); `best_dirs` holds the
    moves of the best path so far (elitism: it is kept across iterations and, with `elite` > 0,
    deposits again every iteration). Deposit per ant: (deposit_q - theta2) / L_k on its edges,
    where ACO passes deposit_q = Q, theta2 = 0 (Eq. 13) and EACO passes deposit_q = (1 - rho) Q,
    theta2 = theta^2 (Eq. 15 as read in docs/algorithm.md). Returns the best length of this
    iteration (inf when no ant arrived). Ants are taken in order, so ties go to the lowest index.
    """
    it_best = np.inf
    for k in range(ants):
        if ant_moves[k] == 0:
            continue
        state[4] += 1
        if ant_len[k] < it_best:
            it_best = ant_len[k]
        if ant_len[k] < state[2]:
            state[2] = ant_len[k]
            state[3] = ant_moves[k]
            for i in range(ant_moves[k]):
                best_dirs[i] = ant_dirs[k, i]
    # Evaporation everywhere (lazily, through g), then the deposits of this iteration's ants.
    g = state[0] * (1.0 - rho)
    base = state[1]
    used = int(state[5])
    if g < 1e-150:
        for i in range(used):
            for d in range(N_MOVES):
                tau[i, d] *= g  # zeros (never deposited on) stay zeros and read base
        base *= g
        g = 1.0
    for k in range(ants):
        if ant_moves[k] > 0:
            amount = (deposit_q - theta2) / ant_len[k]
            used = _deposit(
                delta, tau, dep, used, base, g, tau_max, start, ant_dirs[k], ant_moves[k], amount
            )
    if elite > 0 and state[3] > 0:
        amount = elite * (deposit_q - theta2) / state[2]
        used = _deposit(
            delta, tau, dep, used, base, g, tau_max, start, best_dirs, int(state[3]), amount
        )
    state[0] = g
    state[1] = base
    state[5] = used
    return it_best


@njit(cache=True, nogil=True, parallel=True)
def run_iterations(
    it0,
    it1,
    seed,
    nbr,
    step_len,
    hrow,
    delta,
    eta_dir,
    axes,
    steps,
    start_ijk,
    boxes,
    tol,
    tau,
    dep,
    state,
    tau_min,
    tau_max,
    start,
    goal,
    ants,
    alpha,
    omega,
    use_omega,
    die,
    smooth,
    stamp,
    seen,
    drop,
    walk_cells,
    walk_dirs,
    ant_dirs,
    ant_moves,
    ant_len,
    max_steps,
    rho,
    deposit_q,
    theta2,
    elite,
    best_dirs,
    convergence,
    recent_dirs,
    recent_moves,
    recent_len,
    claim,
):
    """Iterations it0..it1-1 of the colony, compiled end to end; the state carries over between
    calls (tau, state, best_dirs), so any split into blocks gives the same run.

    The ants of an iteration are walked by `stamp.shape[0]` chunks in parallel (`prange`),
    chunk t with its own buffers (row t of stamp, seen, drop, walk_cells, walk_dirs;
    seen all clear), each taking the next ant from a shared counter until none is left (`walk_ants`): a chunk whose walks were
    short takes more, so neither thread waits long for the other at the iteration's end. Every
    ant draws from its own stream and writes only its own rows, so the run is the same bit for
    bit whatever the number of chunks and threads. After the walks,
    `update_pheromone` takes the ants in index order. `convergence[it]` gets the best length so
    far. The best walk of each iteration (lowest index on ties) is kept in a ring of
    `recent_*.shape[0]` rows (row it % rows): the last iterations' best ant paths, for the caller
    to pick distinct alternatives from (`recent_len` is inf where no ant arrived). `claim` (one
    int64) is the chunks' counter of ants taken; the caller's, because an array made in a
    parallel function costs an unpickling of numpy's array class per block here.
    """
    chunks = stamp.shape[0]
    ring = recent_moves.shape[0]
    for it in range(it0, it1):
        g = state[0]
        base = state[1]
        claim[0] = 0
        for t in prange(chunks):
            walk_ants(
                claim,
                it,
                seed,
                nbr,
                step_len,
                hrow,
                delta,
                eta_dir,
                axes,
                steps,
                start_ijk,
                boxes,
                tol,
                tau,
                dep,
                base,
                g,
                tau_min,
                tau_max,
                start,
                goal,
                ants,
                alpha,
                omega,
                use_omega,
                die,
                smooth,
                stamp[t],
                seen[t],
                drop[t],
                walk_cells[t],
                walk_dirs[t],
                ant_dirs,
                ant_moves,
                ant_len,
                max_steps,
            )
        if ring > 0:
            r = it % ring
            kb = -1
            for k in range(ants):
                if ant_moves[k] > 0 and (kb < 0 or ant_len[k] < ant_len[kb]):
                    kb = k
            if kb < 0:
                recent_moves[r] = 0
                recent_len[r] = np.inf
            else:
                recent_moves[r] = ant_moves[kb]
                recent_len[r] = ant_len[kb]
                for i in range(ant_moves[kb]):
                    recent_dirs[r, i] = ant_dirs[kb, i]
        update_pheromone(
            delta,
            tau,
            dep,
            state,
            tau_max,
            start,
            ants,
            rho,
            deposit_q,
            theta2,
            elite,
            ant_dirs,
            ant_moves,
            ant_len,
            best_dirs,
        )
        convergence[it] = state[2]


_SERIAL = []


def run_iterations_serial():
    """`run_iterations` without a parallel region (its ants on this thread, the same run bit for
    bit), for a process that may not launch one: a fork of a process that ran GNU OpenMP
    (core.jit.parallel_ok). Made on first need, and cached on disk under its own name."""
    if not _SERIAL:
        import types

        f = run_iterations.py_func
        twin = types.FunctionType(f.__code__, f.__globals__, "run_iterations_serial")
        twin.__qualname__ = "run_iterations_serial"
        _SERIAL.append(njit(cache=True, nogil=True)(twin))
    return _SERIAL[0]


@njit(cache=True)
def cells_of(nbr, start, dirs, n_moves):
    """The cells visited by a sequence of moves from start."""
    out = np.empty(n_moves + 1, np.int64)
    out[0] = start
    cur = start
    for i in range(n_moves):
        cur = nbr[cur, dirs[i]]
        out[i + 1] = cur
    return out


@njit(cache=True)
def decision_counts(
    draws,
    seed,
    nbr,
    hrow,
    delta,
    eta_dir,
    tau,
    dep,
    base,
    g,
    tau_min,
    tau_max,
    alpha,
    heuristic_only,
    cur,
    tabu,
):
    """How often each move is chosen in `draws` decisions at `cur` with the cells `tabu` visited
    (index 26 of the result: a dead end), each made by `_walk` itself (one step: max_steps = 0),
    for the tests of the sampler against the exact distribution. `heuristic_only` decides by the
    heuristic alone (omega = 1), else by pheromone and heuristic (Eq. 11)."""
    n = nbr.shape[0]
    out = np.zeros(N_MOVES + 1, np.int64)
    rng = np.empty(1, np.uint64)
    rng[0] = stream_seed(seed, 1)
    stamp = np.zeros(n, np.int64)
    seen = np.zeros(n // 64 + 1, np.int64)
    drop = np.zeros(n + 2, np.int64)
    cells = np.zeros(2, np.int64)
    dirs = np.zeros(1, np.int8)
    for _ in range(draws):
        for c in tabu:
            seen[c >> 6] |= np.int64(1) << (c & 63)
        dirs[0] = -1
        _walk(
            nbr,
            hrow,
            delta,
            eta_dir,
            tau,
            dep,
            base,
            g,
            tau_min,
            tau_max,
            cur,
            -1,
            alpha,
            1.0,
            heuristic_only,
            True,
            stamp,
            seen,
            drop,
            cells,
            dirs,
            0,
            rng,
        )
        for c in tabu:  # the walk cleared its own cells' words (`clear_seen`)
            seen[c >> 6] = 0
        out[dirs[0] if dirs[0] >= 0 else N_MOVES] += 1
    return out


@njit(cache=True)
def stream_draws(seed, index, n):
    """The first n uniforms of one ant's stream (for tests and for inspecting the generator)."""
    rng = np.empty(1, np.uint64)
    rng[0] = stream_seed(seed, index)
    out = np.empty(n)
    for i in range(n):
        out[i] = _rand(rng)
    return out


def distinct_walks(nbr, start, dirs, moves, lengths, unit=0.01):
    """The walks kept by `run_iterations`'s ring, shortest first, each cell sequence once:
    a list of (length in metres, cells). `lengths` are in the colony's unit (cm)."""
    out = []
    seen = set()
    for r in np.argsort(lengths, kind="stable"):
        if moves[r] == 0 or not np.isfinite(lengths[r]):
            continue
        cells = cells_of(nbr, start, dirs[r], int(moves[r]))
        key = cells.tobytes()
        if key not in seen:
            seen.add(key)
            out.append((float(lengths[r]) * unit, cells))
    return out
