"""The 26-connected grid over the workspace (docs/algorithm.md, "Grid").

A cell is free when it does not touch any inflated obstacle; an edge between two free cells is
valid only when the whole straight segment between them misses every inflated obstacle, so a
diagonal move never cuts a box corner or slips through a box thinner than the grid spacing. A
move and its reverse are one segment and share one answer: blocked when its exact test fails
either way (a segment grazing a box's edge can round differently in the two directions).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from core.collision import BoxChecker
from core.geometry import segments_free_np

if TYPE_CHECKING:
    from scipy.sparse import csr_matrix

# The 26 moves, in a fixed order (the order is part of what makes a seed reproducible).
DIRECTIONS = np.array(
    [d for d in itertools.product((-1, 0, 1), repeat=3) if d != (0, 0, 0)], dtype=np.int64
)


class NoPathError(RuntimeError):
    """Start and goal are not connected on the grid (or cannot be attached to it)."""


@dataclass(frozen=True, eq=False)
class Grid:
    """Lattice points `origin + resolution * (i, j, k)`; cell index `(i * ny + j) * nz + k`."""

    origin: np.ndarray  # (3,) metres
    resolution: float
    shape: tuple[int, int, int]
    coords: np.ndarray  # (N, 3) metres
    free: np.ndarray  # (N,) bool
    neighbors: np.ndarray  # (N, 26) int32, -1 where the move is not allowed
    step_length: np.ndarray  # (26,) metres, length of each move
    checker: BoxChecker = field(repr=False)

    @property
    def n_cells(self) -> int:
        return int(self.coords.shape[0])

    @cached_property
    def axes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The lattice's coordinates along each axis, computed as `coords` is (bit for bit)."""
        return tuple(_axis(self.origin[a], self.resolution, self.shape[a]) for a in range(3))

    @property
    def n_edges(self) -> int:
        return int((self.neighbors >= 0).sum())

    @cached_property
    def graph(self) -> csr_matrix:
        """The grid as a sparse weighted graph (for Dijkstra)."""
        from scipy.sparse import csr_matrix  # only the grid optimum needs scipy.sparse

        src, d = np.nonzero(self.neighbors >= 0)
        dst = self.neighbors[src, d]
        w = self.step_length[d]
        return csr_matrix((w, (src, dst)), shape=(self.n_cells, self.n_cells))

    def reachable(self, cell: int, compiled: bool = False) -> np.ndarray:
        """(N,) bool: the cells a walk from `cell` can reach (kept per cell).

        Breadth first over the neighbour table. Written by hand rather than with scipy's
        connected_components, which needs the whole grid as a sparse matrix (one entry per move)
        and loads scipy.sparse: this is one pass over the moves of the reachable cells. The numpy
        walk below goes one ring per step; `compiled` uses the numba walk of core.grid_jit
        instead (the same set, several times faster on big grids; the planners use it, `esaco
        check` does not load a compiler). The moves are symmetric (a segment is free both ways),
        so this is also the set of cells that can reach `cell`."""
        cell = int(cell)
        cache = self.__dict__.setdefault("_reach", {})
        if cell in cache:
            return cache[cell]
        if compiled:
            from core import grid_jit

            seen = grid_jit.reachable(self.neighbors, cell)
            if len(cache) >= 4:
                cache.pop(next(iter(cache)))
            cache[cell] = seen
            return seen
        seen = np.zeros(self.n_cells, dtype=bool)
        seen[cell] = True
        slot = np.zeros(self.n_cells, dtype=np.int64)  # scratch: first position of a cell below
        frontier = np.array([cell], dtype=np.int64)
        while frontier.size:
            nxt = self.neighbors[frontier].ravel()
            nxt = nxt[nxt >= 0]
            nxt = nxt[~seen[nxt]]
            # Keep each new cell once: every copy writes its position, one of them wins.
            pos = np.arange(nxt.size)
            slot[nxt] = pos
            nxt = nxt[slot[nxt] == pos]
            seen[nxt] = True
            frontier = nxt.astype(np.int64)
        if len(cache) >= 4:
            cache.pop(next(iter(cache)))
        cache[cell] = seen
        return seen

    def lattice(self, start_cell: int, unit: float = 1.0) -> tuple:
        """(axes, steps, start_ijk): the lattice as the compiled kernels follow a walk on it by
        its moves (`colony.sight_length`, `taut.ant_signatures`). axes[a, i] is coordinate i
        along axis a in `unit` (coords / unit, bit for bit: coords are built axis by axis),
        steps[d] move d's step on each axis, start_ijk the start cell's indices."""
        nx, ny, nz = self.shape
        axes = np.zeros((3, max(nx, ny, nz)))
        for a, ax in enumerate(self.axes):
            axes[a, : ax.shape[0]] = ax / unit
        start_ijk = np.array(
            [start_cell // (ny * nz), (start_cell // nz) % ny, start_cell % nz], np.int64
        )
        return axes, np.ascontiguousarray(DIRECTIONS, np.int64), start_ijk

    def index_of(self, ijk) -> int:
        i, j, k = ijk
        _, ny, nz = self.shape
        return int((i * ny + j) * nz + k)

    def attach(self, point: np.ndarray, what: str) -> int:
        """The free cell a point joins the grid at: itself when it is a free lattice point, else
        the nearest free cell whose straight segment to the point is clear."""
        p = np.asarray(point, dtype=np.float64)
        rel = (p - self.origin) / self.resolution
        ijk = np.rint(rel).astype(np.int64)
        if np.allclose(rel, ijk, atol=1e-9) and np.all(ijk >= 0) and np.all(ijk < self.shape):
            idx = self.index_of(ijk)
            if self.free[idx]:
                return idx
        # Search outward in the cells around the point.
        base = np.floor(rel).astype(np.int64)
        for radius in range(1, 4):
            rng = range(-radius + 1, radius + 1)
            cand = []
            for off in itertools.product(rng, repeat=3):
                c = base + np.array(off)
                if np.all(c >= 0) and np.all(c < self.shape):
                    idx = self.index_of(c)
                    if self.free[idx]:
                        cand.append(idx)
            if cand:
                cand_arr = np.array(cand)
                dist = np.linalg.norm(self.coords[cand_arr] - p, axis=1)
                order = cand_arr[np.argsort(dist, kind="stable")]
                clear = self.checker.segments_free(
                    np.broadcast_to(p, (len(order), 3)), self.coords[order]
                )
                if clear.any():
                    return int(order[np.argmax(clear)])
        raise NoPathError(f"the {what} {_cm(p)} cannot be joined to any free grid cell near it")

    def connected(self, a: int, b: int) -> bool:
        return bool(self.reachable(a)[b])


def _cm(p) -> str:
    return "(" + ", ".join(f"{v * 100:g}" for v in p) + ") cm"


def _axis(lo: float, resolution: float, n: int) -> np.ndarray:
    """The lattice coordinates along one axis, computed as `coords` computes them (lo + r * i)."""
    return lo + resolution * np.arange(n, dtype=np.int64).astype(np.float64)


def _span(ax: np.ndarray, lo: float, hi: float) -> slice:
    """The index range of the (increasing) axis values in [lo, hi], as a slice."""
    return slice(int(np.searchsorted(ax, lo, "left")), int(np.searchsorted(ax, hi, "right")))


def _moves(shape, off):
    """For one move `off`: the slices of the source cells that stay inside the grid, and of their
    destinations."""
    src, dst = [], []
    for o, n in zip(off, shape):
        src.append(slice(max(0, -o), n - max(0, o)))
        dst.append(slice(max(0, o), n - max(0, -o)))
    return tuple(src), tuple(dst)


def build_grid(
    lo, hi, resolution: float, checker: BoxChecker, allowed: np.ndarray | None = None
) -> Grid:
    """Build the grid over [lo, hi] (metres). `allowed`, if given, is an extra (N,) mask of cells
    the planner may use (for example, cells the arm can reach).

    Vectorised over the lattice (numpy only, so `esaco check` loads no compiler): the free cells
    and the moves between free cells are array slices, and only the moves from cells within one
    spacing of a box are tested exactly, each against that box alone, so the exact work grows
    with the cells near the boxes, not with all moves. The result is the same, cell for cell and
    move for move, as testing every move against every box (tests/unit/test_grid_build.py).
    """
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    shape = tuple(int(np.floor((h - l) / resolution + 1e-9)) + 1 for l, h in zip(lo, hi))
    nx, ny, nz = shape
    n = nx * ny * nz
    # Each axis value is computed as the matching coordinate of a lattice point (lo + r * i, the
    # same two operations), so the per-axis box tests below are the same comparisons as on the
    # (N, 3) points, bit for bit.
    axes = [_axis(lo[a], resolution, shape[a]) for a in range(3)]
    coords = np.empty((nx, ny, nz, 3))
    coords[..., 0] = axes[0][:, None, None]
    coords[..., 1] = axes[1][None, :, None]
    coords[..., 2] = axes[2][None, None, :]
    coords = coords.reshape(n, 3)
    boxes = np.asarray(checker.boxes, dtype=np.float64).reshape(-1, 6)
    tol = float(checker.tol)
    free3 = np.ones(shape, dtype=bool)
    near3 = np.zeros(shape, dtype=bool)
    for box in boxes:
        # A cell touches the box (grown by tol) when it does on all three axes.
        inside = tuple(_span(axes[a], box[a] - tol, box[3 + a] + tol) for a in range(3))
        free3[inside] = False
        # Within one spacing of the box (no tol: the cells whose moves get an exact test).
        near = tuple(_span(axes[a], box[a] - resolution, box[3 + a] + resolution) for a in range(3))
        near3[near] = True
    if allowed is not None:
        free3 &= np.asarray(allowed, dtype=bool).reshape(shape)
    # valid[d] (a plane over the lattice): move d from the cell stays inside and ends on a free cell.
    valid = np.zeros((len(DIRECTIONS),) + shape, dtype=bool)
    for d, off in enumerate(DIRECTIONS):
        s, t = _moves(shape, off)
        np.logical_and(free3[s], free3[t], out=valid[d][s])
    # Exact tests. A move spans at most one spacing per axis, so a move that touches a box starts
    # within (tol + one spacing) of it on every axis: each box tests only the moves that start in
    # that neighbourhood (widened a little against rounding), and only from cells within one
    # spacing of some box (the cells the all-boxes test looks at).
    reach = 1.01 * resolution + tol
    source = free3 & near3
    for box in boxes:
        block = tuple(_span(axes[a], box[a] - reach, box[3 + a] + reach) for a in range(3))
        if any(b.stop <= b.start for b in block):
            continue
        b_lo = np.array([b.start for b in block])
        src_ok = source[block]
        for d, off in enumerate(DIRECTIONS):
            plane = valid[d][block]
            loc = np.nonzero(src_ok & plane)
            if loc[0].size == 0:
                continue
            p = np.column_stack([axes[a][loc[a] + b_lo[a]] for a in range(3)])
            q = np.column_stack([axes[a][loc[a] + b_lo[a] + off[a]] for a in range(3)])
            hit = ~segments_free_np(p, q, box[None, :], tol)
            if hit.any():
                plane[tuple(x[hit] for x in loc)] = False
                # The reverse move is the same segment: blocked too. A segment that grazes a
                # box's edge can round to free one way and to touching the other; a move is
                # free only when its test passes both ways, so the moves stay symmetric.
                back = valid[len(DIRECTIONS) - 1 - d]
                back[tuple(x[hit] + b_lo[a] + off[a] for a, x in enumerate(loc))] = False
    # The neighbour table: cell + the move's index offset where valid, else -1 (in chunks that
    # stay in cache: the planes are per move, the table per cell).
    delta = (DIRECTIONS @ np.array([ny * nz, nz, 1])).astype(np.int32)
    neighbors = np.empty((n, len(DIRECTIONS)), dtype=np.int32)
    cells = np.arange(n, dtype=np.int32)
    planes = valid.reshape(len(DIRECTIONS), n)
    chunk = 1 << 14
    for a in range(0, n, chunk):
        b = min(n, a + chunk)
        out = neighbors[a:b]
        np.add(cells[a:b, None], delta[None, :], out=out)
        np.copyto(out, -1, where=~planes[:, a:b].T)
    del valid, planes
    free = free3.ravel()
    step = resolution * np.linalg.norm(DIRECTIONS.astype(np.float64), axis=1)
    return Grid(lo, resolution, shape, coords, free, neighbors, step, checker)
