"""The fast grid build against the slow exact reference: the same free cells and the same moves,
cell for cell, on random scenes (boxes on and off the lattice, thin plates, boxes touching the
workspace's faces, an allowed-cell mask); and the two walks of `Grid.reachable` agree."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from core.collision import BoxChecker
from core.geometry import boxes_array, segments_free_np
from core.grid import DIRECTIONS, build_grid


def reference_grid(lo, hi, resolution, checker, allowed=None):
    """The build as it was first written: every move of every free cell to a free cell, and each
    move from a cell within one spacing of any box tested exactly against every box; a move whose
    reverse failed its test is blocked too (one segment, one answer)."""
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
    # A move and its reverse are one segment: blocked when the test failed either way.
    c, d = np.nonzero(neighbors >= 0)
    one_way = neighbors[neighbors[c, d], len(DIRECTIONS) - 1 - d] != c
    neighbors[c[one_way], d[one_way]] = -1
    return coords, free, neighbors


@st.composite
def scenes(draw):
    res = draw(st.sampled_from([0.01, 0.007, 0.0125]))
    lo = np.array([draw(st.floats(-0.05, 0.05)) for _ in range(3)])
    hi = lo + np.array([draw(st.floats(0.0, 0.07)) for _ in range(3)])
    boxes = []
    for _ in range(draw(st.integers(0, 6))):
        c = np.array([draw(st.floats(lo[a] - 0.01, hi[a] + 0.01)) for a in range(3)])
        if draw(st.booleans()):  # on the lattice, on a half spacing or a hair off it
            shift = draw(st.sampled_from([0.0, res / 2, 1e-9, -1e-9, 1.5e-9]))
            c = lo + np.round((c - lo) / res) * res + shift
        half = np.array(
            [draw(st.sampled_from([1e-4, 0.002, 0.005, 0.012, 0.03])) for _ in range(3)]
        )
        boxes.append((tuple(c - half), tuple(c + half)))
    tol = draw(st.sampled_from([1e-9, 0.0, 1e-6]))
    checker = BoxChecker(boxes_array(boxes), tuple(f"b{i}" for i in range(len(boxes))), tol)
    return lo, hi, res, checker, draw(st.integers(0, 2**31 - 1))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenes(), st.booleans())
def test_the_fast_build_is_the_exact_reference(scene, with_mask):
    lo, hi, res, checker, mask_seed = scene
    shape = tuple(int(np.floor((h - l) / res + 1e-9)) + 1 for l, h in zip(lo, hi))
    allowed = None
    if with_mask:
        allowed = np.random.default_rng(mask_seed).random(int(np.prod(shape))) > 0.2
    g = build_grid(lo, hi, res, checker, allowed=None if allowed is None else allowed.copy())
    coords, free, neighbors = reference_grid(lo, hi, res, checker, allowed)
    assert g.coords.tobytes() == coords.tobytes()
    assert np.array_equal(g.free, free)
    assert np.array_equal(g.neighbors, neighbors)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenes(), st.data())
def test_both_walks_reach_the_same_cells_and_the_moves_are_symmetric(scene, data):
    lo, hi, res, checker, _ = scene
    g = build_grid(lo, hi, res, checker)
    src, d = np.nonzero(g.neighbors >= 0)
    back = len(DIRECTIONS) - 1 - d  # DIRECTIONS is symmetric: the reverse of move d
    assert np.all(g.neighbors[g.neighbors[src, d], back] == src)
    cell = data.draw(st.integers(0, g.n_cells - 1))
    numpy_walk = g.reachable(cell).copy()
    g.__dict__.pop("_reach")
    assert np.array_equal(g.reachable(cell, compiled=True), numpy_walk)
    assert numpy_walk[cell]
    # Closed under moves: no move leaves the reached set.
    inside = np.nonzero(numpy_walk)[0]
    nb = g.neighbors[inside]
    assert numpy_walk[nb[nb >= 0]].all()


def test_a_move_grazing_a_box_edge_is_blocked_both_ways():
    """Found by the property test above: the diagonal between (1.02, 0, 0) cm and (0.32, 0, 0.7)
    cm passes through the box's edge at x = 0.82, z = 0.2 cm. The exact segment test rounds to
    "touching" one way and to "free" the other, and the grid had the move one way only."""
    lo = np.array([0.0032019019315827277, 0.0, 0.0])
    hi = np.array([0.06570190193158273, 0.0, 0.0625])
    box = [-0.0017980990684172723, -0.00010000100000000001, -0.002000001]
    box += [0.008201900931582727, 9.9999e-05, 0.001999999]
    checker = BoxChecker(np.array([box]), ("b0",), 1e-9)
    g = build_grid(lo, hi, 0.007, checker)
    a, b = g.index_of((1, 0, 0)), g.index_of((0, 0, 1))
    p, q = g.coords[[a]], g.coords[[b]]
    # the rounding that made the move one-way (if the test ever agrees with itself both ways,
    # this example no longer shows anything and needs replacing)
    one_way = segments_free_np(p, q, checker.boxes, checker.tol)
    other_way = segments_free_np(q, p, checker.boxes, checker.tol)
    assert one_way[0] != other_way[0]
    assert b not in g.neighbors[a] and a not in g.neighbors[b]
    src, d = np.nonzero(g.neighbors >= 0)
    assert np.all(g.neighbors[g.neighbors[src, d], len(DIRECTIONS) - 1 - d] == src)
    coords, free, neighbors = reference_grid(lo, hi, 0.007, checker)
    assert np.array_equal(g.neighbors, neighbors)
