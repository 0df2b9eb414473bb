"""The compiled box tests (numba), apart from core.geometry so that what needs only numpy (the
grid build, `esaco check`) never loads the compiler. `core.geometry` re-exports these names.

Same convention as core.geometry: closed boxes grown by `tol`; `boxes` is (B, 6) float64.
"""

from __future__ import annotations

import numpy as np

from core.jit import njit


@njit(cache=True, inline="always")
def _clip(p, q, boxes, b, tol):
    """Slab method: the parameter interval (t0, t1) of segment p->q, t in [0, 1], inside box b of
    `boxes` grown by tol, read in place (a view of the box per test, reference counted, cost
    more than the test where a path's slide makes tens of thousands); t0 > t1 when it misses."""
    t0 = 0.0
    t1 = 1.0
    for a in range(3):
        lo = boxes[b, a] - tol
        hi = boxes[b, 3 + a] + tol
        d = q[a] - p[a]
        if abs(d) < 1e-300:
            if p[a] < lo or p[a] > hi:
                return 1.0, 0.0
        else:
            ta = (lo - p[a]) / d
            tb = (hi - p[a]) / d
            if ta > tb:
                ta, tb = tb, ta
            if ta > t0:
                t0 = ta
            if tb < t1:
                t1 = tb
            if t0 > t1:
                return t0, t1
    return t0, t1


@njit(cache=True, inline="always")
def slab_clip(p, q, box, tol):
    """`_clip` for one box (a (6,) array)."""
    return _clip(p, q, np.ascontiguousarray(box).reshape((1, 6)), 0, tol)


@njit(cache=True)
def segment_hits_box(p, q, box, tol) -> bool:
    """Does segment p->q touch the closed box grown by tol?"""
    t0, t1 = slab_clip(p, q, box, tol)
    return t0 <= t1


@njit(cache=True, inline="always")
def segment_free(p, q, boxes, tol) -> bool:
    # inlined into the compiled callers (the slide calls it tens of thousands of times a path)
    for b in range(boxes.shape[0]):
        t0, t1 = _clip(p, q, boxes, b, tol)
        if t0 <= t1:
            return False
    return True


@njit(cache=True)
def point_free(p, boxes, tol) -> bool:
    for b in range(boxes.shape[0]):
        inside = True
        for a in range(3):
            if p[a] < boxes[b, a] - tol or p[a] > boxes[b, 3 + a] + tol:
                inside = False
                break
        if inside:
            return False
    return True


@njit(cache=True)
def polyline_free(points, boxes, tol) -> bool:
    """Every segment of the polyline misses every box."""
    if points.shape[0] == 1:
        return point_free(points[0], boxes, tol)
    for i in range(points.shape[0] - 1):
        if not segment_free(points[i], points[i + 1], boxes, tol):
            return False
    return True
