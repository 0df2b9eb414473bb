"""The 26-connected grid over the workspace (docs/algorithm.md, "Grid").

A cell is free when it does not touch any inflated obstacle; an edge between two free cells is
valid only when the whole straight segment between them misses every inflated obstacle, so a
diagonal move never cuts a box corner or slips through a box thinner than the grid spacing.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from core.collision import BoxChecker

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

    @property
    def n_edges(self) -> int:
        return int((self.neighbors >= 0).sum())

    @cached_property
    def graph(self) -> csr_matrix:
        """The grid as a sparse weighted graph (for Dijkstra and connectivity)."""
        src, d = np.nonzero(self.neighbors >= 0)
        dst = self.neighbors[src, d]
        w = self.step_length[d]
        return csr_matrix((w, (src, dst)), shape=(self.n_cells, self.n_cells))

    @cached_property
    def components(self) -> np.ndarray:
        _, labels = connected_components(self.graph, directed=False)
        return labels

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
                for idx in cand_arr[np.argsort(dist, kind="stable")]:
                    if self.checker.segment_free(p, self.coords[idx]):
                        return int(idx)
        raise NoPathError(f"the {what} {_cm(p)} cannot be joined to any free grid cell near it")

    def connected(self, a: int, b: int) -> bool:
        return bool(self.components[a] == self.components[b])


def _cm(p) -> str:
    return "(" + ", ".join(f"{v * 100:g}" for v in p) + ") cm"


def build_grid(
    lo, hi, resolution: float, checker: BoxChecker, allowed: np.ndarray | None = None
) -> Grid:
    """Build the grid over [lo, hi] (metres). `allowed`, if given, is an extra (N,) mask of cells
    the planner may use (for example, cells the arm can reach)."""
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    shape = tuple(int(np.floor((h - l) / resolution + 1e-9)) + 1 for l, h in zip(lo, hi))
    nx, ny, nz = shape
    ii, jj, kk = np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij")
    ijk = np.stack([ii.ravel(), jj.ravel(), kk.ravel()], axis=1)
    coords = lo + resolution * ijk.astype(np.float64)
    free = checker.points_free(coords)
    if allowed is not None:
        free &= allowed
    n = coords.shape[0]
    neighbors = np.full((n, len(DIRECTIONS)), -1, dtype=np.int32)
    strides = np.array([ny * nz, nz, 1], dtype=np.int64)
    free_idx = np.nonzero(free)[0]
    src_ijk = ijk[free_idx]
    # Only a move from a cell within one spacing of a box can meet that box (a move spans at most
    # one spacing per axis); moves from every other free cell to a free cell are clear.
    near = np.zeros(n, dtype=bool)
    for box in checker.boxes:
        near |= np.all((coords >= box[:3] - resolution) & (coords <= box[3:] + resolution), axis=1)
    for d, off in enumerate(DIRECTIONS):
        dst_ijk = src_ijk + off
        inb = np.all((dst_ijk >= 0) & (dst_ijk < shape), axis=1)
        src = free_idx[inb]
        dst = dst_ijk[inb] @ strides
        ok = free[dst]
        src, dst = src[ok], dst[ok]
        clear = np.ones(src.shape[0], dtype=bool)
        test = near[src]
        clear[test] = checker.segments_free(coords[src[test]], coords[dst[test]])
        neighbors[src[clear], d] = dst[clear]
    step = resolution * np.linalg.norm(DIRECTIONS.astype(np.float64), axis=1)
    return Grid(lo, resolution, shape, coords, free, neighbors, step, checker)
