"""An independent check that a path keeps out of inflated boxes, written without core.geometry.

Two tests that do not share code with the planner's slab test: the segment-box distance computed by
minimising over the segment parameter with a golden-section search (distance to a convex box along
a segment is a convex function of the parameter), and point sampling. Used by the tests only.
"""

from __future__ import annotations

import math


def point_box_distance(p, lo, hi) -> float:
    d2 = 0.0
    for a in range(3):
        if p[a] < lo[a]:
            d2 += (lo[a] - p[a]) ** 2
        elif p[a] > hi[a]:
            d2 += (p[a] - hi[a]) ** 2
    return math.sqrt(d2)


def segment_box_distance(p, q, lo, hi) -> float:
    def f(t):
        return point_box_distance([p[a] + t * (q[a] - p[a]) for a in range(3)], lo, hi)

    a, b = 0.0, 1.0
    g = (math.sqrt(5) - 1) / 2
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(60):
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = f(d)
    return min(f(0.0), f(1.0), fc, fd)


def min_clearance_cm(path_cm, boxes_cm) -> float:
    """Smallest distance (cm) from the path to the raw (not inflated) boxes given as (min, max)."""
    best = math.inf
    pts = [list(map(float, p)) for p in path_cm]
    for lo, hi in boxes_cm:
        if len(pts) == 1:
            best = min(best, point_box_distance(pts[0], lo, hi))
        for p, q in zip(pts, pts[1:]):
            best = min(best, segment_box_distance(p, q, lo, hi))
    return best
