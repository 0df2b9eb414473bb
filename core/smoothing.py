"""ESACO's final smoothing (docs/algorithm.md, "ESACO", Eqs. 17-19).

1. `prune`: line-of-sight shortcuts between the path's vertices (fold points removed).
2. `tighten`: shortcuts between points *inside* segments, iterated: each interior vertex slides
   toward the chord of its neighbours as far as the segments stay clear, segments are split so
   vertices can keep sliding, and fold points are pruned again; this converges to a taut path in
   the path's homotopy class. It runs against the obstacles grown by a small margin, which is the
   room the rounded corners are allowed to use.
3. `round_corners`: each corner is replaced by a segmented B-spline (scipy's `BSpline`
   arithmetic, `clamped_spline`; Eqs. 17-19, clamped, cubic by default) tangent to both
   segments; the spline lies inside the triangle of its control points (convex hull property).
   A rounded corner that would touch an obstacle is tightened (its radius halved) and, failing
   that, left sharp: smoothing never adds a collision.

Every stage is checked exactly against the inflated boxes (core.geometry), and a stage whose output
is not clear is dropped in favour of its input.
"""

from __future__ import annotations

import numpy as np

from core.collision import BoxChecker
from core.geometry_jit import segment_free
from core.jit import njit


@njit(cache=True)
def _prune(pts, boxes, tol):
    n = pts.shape[0]
    keep = np.empty(n, np.int64)
    keep[0] = 0
    m = 1
    a = 0
    while a < n - 1:
        j = a + 1
        # Farthest vertex visible from a (scan from the far end: the shortcut is global).
        for c in range(n - 1, a + 1, -1):
            if segment_free(pts[a], pts[c], boxes, tol):
                j = c
                break
        keep[m] = j
        m += 1
        a = j
    return pts[keep[:m]].copy()


@njit(cache=True)
def _length(pts):
    total = 0.0
    for i in range(pts.shape[0] - 1):
        d = pts[i + 1] - pts[i]
        total += np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    return total


@njit(cache=True)
def _subdivide(pts, max_seg):
    n = pts.shape[0]
    counts = np.empty(n - 1, np.int64)
    total = 1
    for i in range(n - 1):
        d = pts[i + 1] - pts[i]
        L = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        c = int(np.ceil(L / max_seg))
        if c < 1:
            c = 1
        counts[i] = c
        total += c
    out = np.empty((total, 3))
    k = 0
    for i in range(n - 1):
        for s in range(counts[i]):
            t = s / counts[i]
            out[k] = pts[i] + t * (pts[i + 1] - pts[i])
            k += 1
    out[k] = pts[n - 1]
    return out


@njit(cache=True)
def _tighten(pts, boxes, tol, max_seg, rounds, min_gain):
    """Taut-string shortening by shortcuts inside segments (see the module docstring).

    The 3-vectors of each step live in buffers made once (a, b, v, the target and the bisection's
    candidate) and are computed component by component: the arithmetic of the vector form, with
    none of its small arrays (each one a heap allocation, most of the time this took)."""
    pts = _prune(pts, boxes, tol)
    best = _length(pts)
    a = np.empty(3)
    b = np.empty(3)
    v = np.empty(3)
    target = np.empty(3)
    cand = np.empty(3)
    for _ in range(rounds):
        pts = _subdivide(pts, max_seg)
        n = pts.shape[0]
        for _sweep in range(4):
            for i in range(1, n - 1):
                for k in range(3):
                    a[k] = pts[i - 1, k]
                    b[k] = pts[i + 1, k]
                    v[k] = pts[i, k]
                ab0 = b[0] - a[0]
                ab1 = b[1] - a[1]
                ab2 = b[2] - a[2]
                denom = ab0 * ab0 + ab1 * ab1 + ab2 * ab2
                if denom <= 0.0:
                    continue
                t = ((v[0] - a[0]) * ab0 + (v[1] - a[1]) * ab1 + (v[2] - a[2]) * ab2) / denom
                if t < 0.0:
                    t = 0.0
                elif t > 1.0:
                    t = 1.0
                target[0] = a[0] + t * ab0
                target[1] = a[1] + t * ab1
                target[2] = a[2] + t * ab2
                if segment_free(a, target, boxes, tol) and segment_free(target, b, boxes, tol):
                    for k in range(3):
                        pts[i, k] = target[k]
                    continue
                lo = 0.0
                hi = 1.0
                for _b in range(10):
                    mid = 0.5 * (lo + hi)
                    for k in range(3):
                        cand[k] = v[k] + mid * (target[k] - v[k])
                    if segment_free(a, cand, boxes, tol) and segment_free(cand, b, boxes, tol):
                        lo = mid
                    else:
                        hi = mid
                if lo > 0.0:
                    for k in range(3):
                        pts[i, k] = v[k] + lo * (target[k] - v[k])
        pts = _prune(pts, boxes, tol)
        length = _length(pts)
        if best - length < min_gain:
            best = min(best, length)
            break
        best = length
    return pts


def prune(points: np.ndarray, checker: BoxChecker) -> np.ndarray:
    """Line-of-sight shortcuts between vertices."""
    pts = np.ascontiguousarray(points, dtype=np.float64)
    if pts.shape[0] < 3:
        return pts.copy()
    if getattr(checker, "meshes", ()):  # a MeshChecker (core.mesh): its exact segment test
        return _prune_checked(pts, checker)
    return _prune(pts, checker.boxes, checker.tol)


def _prune_checked(pts: np.ndarray, checker) -> np.ndarray:
    """`_prune` through the checker's own `segments_free` (for obstacles that are not boxes):
    from each kept vertex, the farthest vertex in sight, all candidates asked at once."""
    keep = [0]
    a, n = 0, len(pts)
    while a < n - 1:
        cand = np.arange(a + 2, n)
        j = a + 1
        if len(cand):
            free = checker.segments_free(np.repeat(pts[a : a + 1], len(cand), axis=0), pts[cand])
            if free.any():
                j = int(cand[np.nonzero(free)[0][-1]])
        keep.append(j)
        a = j
    return pts[keep].copy()


def tighten(
    points: np.ndarray, checker: BoxChecker, resolution: float, rounds: int = 60
) -> np.ndarray:
    """Taut path in the homotopy class of `points`, clear of `checker`'s boxes."""
    pts = np.ascontiguousarray(points, dtype=np.float64)
    if pts.shape[0] < 3:
        return pts.copy()
    return _tighten(pts, checker.boxes, checker.tol, 0.5 * resolution, rounds, 1e-6 * resolution)


def _corner_curve(
    a: np.ndarray, v: np.ndarray, b: np.ndarray, degree: int, samples: int
) -> np.ndarray:
    """A clamped B-spline from a to b, tangent to a->v at a and to v->b at b (Eqs. 17-19)."""
    if degree == 2:
        ctrl = np.array([a, v, b])
    else:
        # Control points on the two legs: the curve stays in triangle (a, v, b).
        ctrl = np.array([a, a + (v - a) * (2.0 / 3.0), b + (v - b) * (2.0 / 3.0), b])
    return clamped_spline(ctrl, np.linspace(0.0, 1.0, samples))


def clamped_spline(ctrl: np.ndarray, x: np.ndarray) -> np.ndarray:
    """`scipy.interpolate.BSpline(t, ctrl, k)(x)` for one clamped segment: degree k = len(ctrl) - 1,
    knots t = (0,) * (k + 1) + (1,) * (k + 1), x in [0, 1]; the same numbers bit for bit.

    Written out so that the planner needs no scipy: importing scipy.interpolate (with the
    scipy.special, linalg, optimize and sparse it brings) costs 0.3-0.6 s of a cold `esaco plan`,
    for one cubic segment per corner, which a plan without an arm stage then never pays. It is
    scipy's own arithmetic, step
    for step: de Boor's recursion as scipy's `_deBoor_D` runs it on this knot vector (every
    knot difference is 1.0, the interval is always t[k] <= x <= t[k + 1]), then the sum of
    `evaluate_spline` from 0.0, control point by control point;
    tests/unit/test_import_cost.py compares it with scipy's on random segments."""
    c = np.asarray(ctrl, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    k = c.shape[0] - 1
    one_minus = 1.0 - x
    h = [np.ones_like(x)]
    for j in range(1, k + 1):
        hh = h
        h = [np.zeros_like(x)] + [None] * j
        for n in range(1, j + 1):
            w = hh[n - 1] / 1.0  # (xb - xa) is 1 - 0
            h[n - 1] = h[n - 1] + w * one_minus
            h[n] = w * x
    out = np.zeros((x.shape[0], c.shape[1]))
    for i in range(k + 1):
        out = out + c[i][None, :] * h[i][:, None]
    return out


def round_corners(
    points: np.ndarray,
    checker: BoxChecker,
    radius: float,
    degree: int = 3,
    samples: int = 17,
    spacing: float | None = None,
) -> np.ndarray:
    """Round every corner of the polyline with a B-spline segment of up to `radius` (metres)
    along each leg; corners that would touch an obstacle are tightened, then left sharp.
    Straight parts are sampled every `spacing` metres (default radius / 4)."""
    pts = np.asarray(points, dtype=np.float64)
    n = pts.shape[0]
    if n < 3:
        return densify(pts, spacing or radius)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    # Radius per corner: at most `radius` and at most 45% of either leg, so corners never overlap.
    r = np.array([min(radius, 0.45 * seg[i - 1], 0.45 * seg[i]) for i in range(1, n - 1)])
    pieces: list[np.ndarray] = [pts[:1]]
    last = pts[0]
    for c in range(1, n - 1):
        v = pts[c]
        u_in = (v - pts[c - 1]) / seg[c - 1]
        u_out = (pts[c + 1] - v) / seg[c]
        curve = None
        rc = r[c - 1]
        for _ in range(6):
            if rc <= 1e-9:
                break
            a = v - rc * u_in
            b = v + rc * u_out
            cand = _corner_curve(a, v, b, degree, samples)
            if checker.path_free(np.vstack([last, cand])):
                curve = cand
                break
            rc *= 0.5
        if curve is None:
            curve = v[None, :]
        pieces.append(curve)
        last = curve[-1]
    pieces.append(pts[-1:])
    path = np.vstack(pieces)
    # Drop consecutive duplicates, then sample the straight parts.
    keep = np.ones(path.shape[0], dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(path, axis=0), axis=1) > 1e-12
    return densify(path[keep], spacing or radius / 4)


def densify(points: np.ndarray, spacing: float) -> np.ndarray:
    """Insert points along each segment so no two consecutive points are over `spacing` apart."""
    pts = np.ascontiguousarray(points, dtype=np.float64)
    if pts.shape[0] < 2 or spacing <= 0:
        return pts.copy()
    return _subdivide(pts, spacing)


def smooth_path(
    points: np.ndarray,
    checker: BoxChecker,
    resolution: float,
    margin: float | None = None,
    degree: int = 3,
) -> np.ndarray:
    """The whole final smoothing: prune, tighten (against boxes grown by `margin`), round.

    Falls back stage by stage, so the result is always clear of `checker`'s boxes when the input is.
    """
    margin = 0.15 * resolution if margin is None else margin
    pts = np.ascontiguousarray(points, dtype=np.float64)
    roomy = checker.grown(margin)
    base = prune(pts, roomy) if roomy.path_free(pts) else prune(pts, checker)
    taut = tighten(base, roomy if roomy.path_free(base) else checker, resolution)
    if not checker.path_free(taut):
        taut = base
    # Corner radius: the curve cuts a corner of turning angle phi by r * sin(phi / 2) / 2, so with
    # r = 2 * margin the cut stays within the margin the taut path left (0.71 margin at 90 deg).
    rounded = round_corners(
        taut, checker, radius=2.0 * margin, degree=degree, spacing=resolution / 4
    )
    if checker.path_free(rounded):
        return rounded
    return densify(taut, resolution / 4)


# The taut final path (docs/algorithm.md, "The final path"): the corridor's shortest path around
# the boxes grown by a small margin, then rounded within that margin.
TAUT_MARGIN = 0.01  # times the grid spacing: the room the rounded corners use (0.1 mm at 1 cm)
CORRIDORS = 3  # distinct candidate corridors pulled taut, the colony's best first (~1 ms each)
# The clearances the Eq. 2 objective chooses among, in grid spacings (beyond TAUT_MARGIN).
CLEARANCE_STEPS = (0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0, 1.25, 1.5, 2.0)


def taut_final(
    candidates: list,
    checker: BoxChecker,
    resolution: float,
    clearance_weight: float = 0.0,
    degree: int = 3,
    bounds=None,
    margin: float | None = None,
) -> tuple[np.ndarray, dict]:
    """ESACO's final path with `final = "taut"`: each candidate (clear polylines, the colony's
    best first) is pulled taut (core.taut), the shortest corridor is kept, widened by the margin
    the Eq. 2 objective chooses (minimise length - clearance_weight * margin; with weight 0 the
    smallest margin, TAUT_MARGIN), and its corners are rounded within that margin.

    Bends stay inside `bounds` ((lo, hi) of the workspace); `margin` (metres) replaces the
    smallest margin, TAUT_MARGIN grid spacings (core.anyangle's planners: a fixed one). Returns (dense path, info) with
    info's keys for the run's JSON. Never returns a path that touches `checker`'s boxes when the
    first candidate is clear."""
    from core import taut

    # One candidate per side signature (which side of each box it passes), in the given order.
    # (A candidate may come pulled taut already: a core.taut.Taut.)
    distinct: list = []
    seen: set[bytes] = set()
    for c in candidates:
        sig = taut.side_signature(c.points if isinstance(c, taut.Taut) else c, checker.boxes)
        if sig not in seen and len(distinct) < CORRIDORS:
            seen.add(sig)
            distinct.append(c)
    pulled = [
        c if isinstance(c, taut.Taut) else taut.pull_taut(c, checker, resolution, bounds)
        for c in distinct
    ]
    shortest = min(range(len(pulled)), key=lambda i: pulled[i].length)
    margins = [TAUT_MARGIN * resolution if margin is None else margin]
    if clearance_weight > 0:
        margins += [s * resolution for s in CLEARANCE_STEPS]
    # Eq. 2 as a weighted objective: length - weight * margin over every corridor and margin
    # (with weight 0, the shortest corridor at the smallest margin).
    scored = []
    for i in range(len(pulled)) if clearance_weight > 0 else [shortest]:
        for m in margins:
            w = taut.widen(pulled[i], checker, m, bounds)
            if w is None:
                break  # the grown boxes close this corridor; larger margins will too
            scored.append((w.length - clearance_weight * m, i, m, w))
    info = {"corridors": len(pulled), "corridor": shortest}
    if not scored:  # no room at all beside the taut path: keep its corners sharp
        info["clearance_margin_cm"] = 0.0
        return densify(pulled[shortest].points, resolution / 4), info
    _, chosen, margin, wide = min(scored, key=lambda s: s[0])
    info["corridor"] = chosen
    info["clearance_margin_cm"] = round(margin * 100, 6)
    rounded = round_corners(
        wide.points, checker, radius=2.0 * margin, degree=degree, spacing=resolution / 4
    )
    if checker.path_free(rounded):
        return rounded, info
    return densify(wide.points, resolution / 4), info
