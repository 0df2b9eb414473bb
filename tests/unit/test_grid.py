"""The grid: free cells, and edges that never cut a box corner or pass through a thin box."""

from __future__ import annotations

import numpy as np

from core.collision import BoxChecker
from core.geometry import boxes_array
from core.grid import DIRECTIONS, build_grid


def grid_with(boxes, lo=(0, 0, 0), hi=(0.04, 0.04, 0.04), res=0.01):
    checker = BoxChecker(boxes_array(boxes), tuple(f"b{i}" for i in range(len(boxes))))
    return build_grid(lo, hi, res, checker)


def move(grid, a, b):
    ia, ib = grid.index_of(a), grid.index_of(b)
    d = [tuple(x) for x in DIRECTIONS].index(tuple(np.subtract(b, a)))
    return grid.neighbors[ia, d] == ib


def test_open_grid_has_all_26_moves_inside():
    g = grid_with([])
    centre = g.index_of((2, 2, 2))
    assert (g.neighbors[centre] >= 0).sum() == 26
    assert (g.neighbors[g.index_of((0, 0, 0))] >= 0).sum() == 7


def test_diagonal_move_does_not_cut_a_box_corner():
    # A small box around the middle of the diagonal (1,1,z)-(2,2,z), not touching either cell.
    g = grid_with([((0.0145, 0.0145, 0.0), (0.0155, 0.0155, 0.04))])
    assert g.free[g.index_of((1, 1, 1))] and g.free[g.index_of((2, 2, 1))]
    assert not move(g, (1, 1, 1), (2, 2, 1))
    assert not move(g, (2, 2, 1), (1, 1, 1))
    # The axis moves around it stay allowed.
    assert move(g, (1, 1, 1), (2, 1, 1)) and move(g, (2, 1, 1), (2, 2, 1))


def test_thin_box_between_two_cells_blocks_the_move():
    g = grid_with([((0.0149, 0.0, 0.0), (0.0151, 0.04, 0.04))])  # a 0.2 mm plate at x = 1.5 cm
    assert g.free[g.index_of((1, 2, 2))] and g.free[g.index_of((2, 2, 2))]
    assert not move(g, (1, 2, 2), (2, 2, 2))
    assert not g.connected(g.index_of((1, 2, 2)), g.index_of((2, 2, 2)))


def test_cell_on_an_inflated_face_counts_as_touching():
    g = grid_with([((0.02, 0.0, 0.0), (0.03, 0.04, 0.04))])
    assert not g.free[g.index_of((2, 1, 1))]
    assert g.free[g.index_of((1, 1, 1))]


def test_attach_snaps_an_off_grid_point_through_a_clear_segment():
    g = grid_with([])
    idx = g.attach(np.array([0.0121, 0.0179, 0.02]), "start")
    assert tuple(np.rint(g.coords[idx] * 100).astype(int)) == (1, 2, 2)
