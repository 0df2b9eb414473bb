"""Exact segment and path tests against axis-aligned boxes (the paper's AABB model, section 2.2).

Convention (docs/algorithm.md, "Collision"): obstacles are inflated by the workspace clearance, and
a point or segment *collides* when it touches the closed inflated box, grown by `TOUCH_TOL` metres
to absorb rounding. Staying exactly at the clearance distance therefore counts as touching, so any
independent checker, open or closed boxes, agrees that a returned path is free.

`boxes` arrays are float64 of shape (B, 6): min x, y, z, max x, y, z, in metres.
"""

from __future__ import annotations

import numpy as np

TOUCH_TOL = 1e-9  # metres

# The compiled tests live in core.geometry_jit (numba is loaded only by what uses them); they are
# still reachable here by name, e.g. `from core.geometry import segment_free`.
_COMPILED = ("slab_clip", "segment_hits_box", "segment_free", "point_free", "polyline_free")


def __getattr__(name: str):
    if name in _COMPILED:
        from core import geometry_jit

        return getattr(geometry_jit, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def boxes_array(pairs) -> np.ndarray:
    """(min, max) pairs -> (B, 6) float64 array."""
    if len(pairs) == 0:
        return np.zeros((0, 6))
    return np.array([list(lo) + list(hi) for lo, hi in pairs], dtype=np.float64)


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
    from core.geometry_jit import polyline_free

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
