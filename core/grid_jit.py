"""The grid's compiled walk (numba), apart from core.grid so that building a grid and checking a
scenario need numpy alone. `Grid.reachable(cell, compiled=True)` uses it; the numpy walk there
is the reference it is tested against (tests/unit/test_grid_build.py)."""

from __future__ import annotations

import numpy as np

from core.jit import njit


@njit(cache=True, nogil=True)
def reachable(neighbors, cell):
    """(N,) bool: the cells reachable from `cell` over the neighbour table (breadth first)."""
    n = neighbors.shape[0]
    seen = np.zeros(n, np.bool_)
    queue = np.empty(n, np.int32)
    seen[cell] = True
    queue[0] = cell
    head = 0
    tail = 1
    while head < tail:
        c = queue[head]
        head += 1
        for d in range(neighbors.shape[1]):
            j = neighbors[c, d]
            if j >= 0 and not seen[j]:
                seen[j] = True
                queue[tail] = j
                tail += 1
    return seen
