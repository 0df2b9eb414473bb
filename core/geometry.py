"""Exact segment and path tests against axis-aligned boxes (the paper's AABB model, section 2.2).

Convention (docs/algorithm.md, "Collision"): obstacles are inflated by the workspace clearance, and
a point or segment *collides* when it touches the closed inflated box, grown by `TOUCH_TOL` metres
to absorb rounding. Staying exactly at the clearance distance therefore counts as touching, so any
independent checker, open or closed boxes, agrees that a returned path is free.

`boxes` arrays are float64 of shape (B, 6): min x, y, z, max x, y, z, in metres.
"""

from __future__ import annotations

import numpy as np
from numba import njit

TOUCH_TOL = 1e-9  # metres


def boxes_array(pairs) -> np.ndarray:
    """(min, max) pairs -> (B, 6) float64 array."""
    if len(pairs) == 0:
        return np.zeros((0, 6))
    return np.array([list(lo) + list(hi) for lo, hi in pairs], dtype=np.float64)


@njit(cache=True, inline="always")
def slab_clip(p, q, box, tol):
    """Slab method: the parameter interval (t0, t1) of segment p->q, t in [0, 1], inside the closed
    box grown by tol; t0 > t1 when the segment misses the box."""
    t0 = 0.0
    t1 = 1.0
    for a in range(3):
        lo = box[a] - tol
        hi = box[3 + a] + tol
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


@njit(cache=True)
def segment_hits_box(p, q, box, tol) -> bool:
    """Does segment p->q touch the closed box grown by tol?"""
    t0, t1 = slab_clip(p, q, box, tol)
    return t0 <= t1


@njit(cache=True)
def segment_free(p, q, boxes, tol) -> bool:
    for b in range(boxes.shape[0]):
        if segment_hits_box(p, q, boxes[b], tol):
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


def segments_free_np(
    p: np.ndarray, q: np.ndarray, boxes: np.ndarray, tol: float = TOUCH_TOL
) -> np.ndarray:
    """Vectorised slab test for many segments: p, q of shape (S, 3) -> bool (S,), True when free."""
    free = np.ones(p.shape[0], dtype=bool)
    d = q - p
    with np.errstate(divide="ignore", invalid="ignore"):
        for box in boxes:
            lo = box[:3] - tol
            hi = box[3:] + tol
            t0 = np.zeros(p.shape[0])
            t1 = np.ones(p.shape[0])
            hit = np.ones(p.shape[0], dtype=bool)
            for a in range(3):
                da = d[:, a]
                flat = np.abs(da) < 1e-300
                outside = flat & ((p[:, a] < lo[a]) | (p[:, a] > hi[a]))
                hit &= ~outside
                ta = np.where(flat, -np.inf, (lo[a] - p[:, a]) / np.where(flat, 1.0, da))
                tb = np.where(flat, np.inf, (hi[a] - p[:, a]) / np.where(flat, 1.0, da))
                t0 = np.maximum(t0, np.minimum(ta, tb))
                t1 = np.minimum(t1, np.maximum(ta, tb))
            hit &= t0 <= t1
            free &= ~hit
    return free


def path_collides(points: np.ndarray, boxes: np.ndarray, tol: float = TOUCH_TOL) -> bool:
    """True when any segment of the path (or its single point) touches a box."""
    pts = np.ascontiguousarray(points, dtype=np.float64)
    if boxes.shape[0] == 0:
        return False
    return not polyline_free(pts, np.ascontiguousarray(boxes, dtype=np.float64), tol)


def path_length(points: np.ndarray) -> float:
    pts = np.asarray(points, dtype=np.float64)
    if pts.shape[0] < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())


def point_box_distance(points: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Euclidean distance of each point to the nearest box (0 inside). points (P,3) -> (P,)."""
    pts = np.asarray(points, dtype=np.float64)
    if boxes.shape[0] == 0:
        return np.full(pts.shape[0], np.inf)
    lo = boxes[None, :, :3]
    hi = boxes[None, :, 3:]
    gap = np.maximum(np.maximum(lo - pts[:, None, :], pts[:, None, :] - hi), 0.0)
    return np.linalg.norm(gap, axis=2).min(axis=1)
