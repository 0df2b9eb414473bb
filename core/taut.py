"""The shortest path in a corridor, in continuous space (docs/algorithm.md, "The taut final path").

Among axis-aligned boxes, a locally shortest path is a polyline whose bends lie on box *edges* (a
geodesic crosses a face straight, and a box vertex is an end of its edges). So once the sequence
of edges a corridor wraps around is known, the shortest path through it is the convex problem

    minimise  sum_i |Q_{i+1} - Q_i|,   Q_i = A_i + t_i (B_i - A_i),   0 <= t_i <= 1

(a sum of norms of affine functions of t), solved here by a projected Newton iteration (`_bends_newton`).
`pull_taut` finds the edge sequence from a clear path of the corridor (slid taut first by
`core.smoothing.tighten`, whose bends then sit next to the edges they wrap), solves the problem,
lets a bend that stops at a box vertex move onto the neighbouring edges, drops bends the path
does not need, and keeps the result only if the exact checker finds it clear. Bends are placed a
hair (`LIFT`, 1 µm) outside the edge, so the path never touches a box under the touch convention
of core.geometry; the result is the corridor's shortest path to within a few LIFT per bend plus
the optimiser's tolerance (1e-9 m), which `tests/property/test_shortest_path.py` measures against
an independent visibility-graph optimum.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.collision import BoxChecker
from core.geometry import path_length, segment_hits_box
from core.jit import njit

SMOOTH = 1e-9  # metres: see _bends_newton
LIFT = 1e-6  # metres: bends sit this far outside the edge they wrap, in both of its normals
# The rough slide that finds the edges a corridor wraps: at most this many rounds, segments split
# to this many grid spacings, stopping when a round gains less than this many grid spacings.
TIGHTEN_ROUNDS = 12
TIGHTEN_SEG = 1.0
TIGHTEN_GAIN = 1e-3


def box_edges(boxes: np.ndarray, lift: float = LIFT) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The 12 edges of each box, moved `lift` outward along both faces that meet at the edge.

    Returns (A, B, ids): A, B (E, 3) the ends of each edge, ids (E, 3) = (box, axis, corner code)
    where the corner code's bits say which of the two other axes sit at the box's max."""
    a_list, b_list, ids = [], [], []
    for bi, box in enumerate(np.asarray(boxes, dtype=np.float64)):
        lo, hi = box[:3], box[3:]
        for axis in range(3):
            o1, o2 = (axis + 1) % 3, (axis + 2) % 3
            for code in range(4):
                p = np.empty(3)
                p[o1] = hi[o1] + lift if code & 1 else lo[o1] - lift
                p[o2] = hi[o2] + lift if code & 2 else lo[o2] - lift
                a, b = p.copy(), p.copy()
                a[axis], b[axis] = lo[axis], hi[axis]
                a_list.append(a)
                b_list.append(b)
                ids.append((bi, axis, code))
    if not a_list:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3), np.int64)
    return np.array(a_list), np.array(b_list), np.array(ids, dtype=np.int64)


def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from point p to each segment a[e] -> b[e]."""
    out = np.empty(a.shape[0])
    _segment_distances(
        np.ascontiguousarray(p, np.float64),
        np.ascontiguousarray(a, np.float64),
        np.ascontiguousarray(b, np.float64),
        out,
    )
    return out


@njit(cache=True, inline="always")
def _distance_to(p0, p1, p2, a, b, e):
    """Distance from point (p0, p1, p2) to segment a[e] -> b[e]: the projection clipped to the
    segment. Sums are taken in the order numpy's einsum and norm take them here (x0 + x2) + x1
    and (x0 + x1) + x2, so the result is the numpy formula's bit for bit on this machine
    (it was that formula, called per point: its per-call cost was most of the final path's)."""
    d0 = b[e, 0] - a[e, 0]
    d1 = b[e, 1] - a[e, 1]
    d2 = b[e, 2] - a[e, 2]
    w0 = p0 - a[e, 0]
    w1 = p1 - a[e, 1]
    w2 = p2 - a[e, 2]
    t = ((w0 * d0 + w2 * d2) + w1 * d1) / ((d0 * d0 + d2 * d2) + d1 * d1)
    t = min(max(t, 0.0), 1.0)
    x0 = a[e, 0] + t * d0 - p0
    x1 = a[e, 1] + t * d1 - p1
    x2 = a[e, 2] + t * d2 - p2
    return np.sqrt((x0 * x0 + x1 * x1) + x2 * x2)


@njit(cache=True)
def _segment_distances(p, a, b, out):
    for e in range(a.shape[0]):
        out[e] = _distance_to(p[0], p[1], p[2], a, b, e)


@njit(cache=True)
def _nearest_edges(points, a, b, out):
    """For each point, the segment a[e] -> b[e] nearest to it (the first on ties, as argmin)."""
    for i in range(points.shape[0]):
        best = np.inf
        k = 0
        for e in range(a.shape[0]):
            dist = _distance_to(points[i, 0], points[i, 1], points[i, 2], a, b, e)
            if dist < best:
                best = dist
                k = e
        out[i] = k


@njit(cache=True)
def _solve_bends(start, goal, ea, ed, idx, pts):
    """`optimise_bends` on the edges ea[idx] + t ed[idx] (t from 0.5), its points written to
    `pts` (n + 2, 3); returns (t, the lengths of its segments as core.geometry.path_length
    takes them, bit for bit: their numpy sum is its length). One call for what was a dozen numpy
    calls per edge sequence."""
    n = idx.shape[0]
    a = np.empty((n, 3))
    d = np.empty((n, 3))
    for i in range(n):
        for ax in range(3):
            a[i, ax] = ea[idx[i], ax]
            d[i, ax] = ed[idx[i], ax]
    t = np.full(n, 0.5)
    _bends_newton(start, goal, a, d, t, 100)
    for ax in range(3):
        pts[0, ax] = start[ax]
        pts[n + 1, ax] = goal[ax]
    for i in range(n):
        for ax in range(3):
            pts[i + 1, ax] = a[i, ax] + t[i] * d[i, ax]
    seg = np.empty(n + 1)
    for j in range(n + 1):
        x0 = pts[j + 1, 0] - pts[j, 0]
        x1 = pts[j + 1, 1] - pts[j, 1]
        x2 = pts[j + 1, 2] - pts[j, 2]
        seg[j] = np.sqrt((x0 * x0 + x1 * x1) + x2 * x2)
    return t, seg


@njit(cache=True)
def _bends_newton(start, goal, a, d, t, iters):
    """Projected Newton on the convex sum of segment lengths over t in [0, 1]^n (in place).

    Hand-written rather than scipy's L-BFGS-B: this is called tens of times per plan on 2-8
    variables, where scipy's per-call and per-evaluation overhead (about 5 ms a solve, measured)
    would exceed the whole colony's budget; here a solve takes microseconds. The Hessian of
    |x| is (I - u u^T) / |x|, so the Hessian in t is tridiagonal; it is factored densely (n <= a
    few dozen). Each length |s| is taken as sqrt(|s|^2 + SMOOTH^2), so the objective stays smooth
    where a segment shrinks to nothing (two bends meeting at a box vertex); that moves the optimum
    by less than SMOOTH per segment. Returns the number of iterations used."""
    n = t.shape[0]
    eps2 = SMOOTH * SMOOTH
    q = np.empty((n + 2, 3))
    u = np.empty((n + 1, 3))
    ln = np.empty(n + 1)
    g = np.empty(n)
    h = np.empty((n, n))
    cand = np.empty(n)
    best_t = np.empty(n)
    w = np.empty(3)
    for it in range(iters):
        # (component by component, into buffers made once: the vector expressions' arithmetic
        # without their small arrays)
        for k in range(3):
            q[0, k] = start[k]
            q[n + 1, k] = goal[k]
        for i in range(n):
            for k in range(3):
                q[i + 1, k] = a[i, k] + t[i] * d[i, k]
        f = 0.0
        for j in range(n + 1):
            s0 = q[j + 1, 0] - q[j, 0]
            s1 = q[j + 1, 1] - q[j, 1]
            s2 = q[j + 1, 2] - q[j, 2]
            ln[j] = np.sqrt(s0 * s0 + s1 * s1 + s2 * s2 + eps2)
            f += ln[j]
            u[j, 0] = s0 / ln[j]
            u[j, 1] = s1 / ln[j]
            u[j, 2] = s2 / ln[j]
        for i in range(n):
            for k in range(3):
                w[k] = u[i, k] - u[i + 1, k]
            g[i] = np.dot(d[i], w)
        h[:, :] = 0.0
        for j in range(n + 1):
            inv = 1.0 / ln[j]
            # segment j joins bend j (index j-1) and bend j+1 (index j)
            for i in (j - 1, j):
                if i < 0 or i >= n:
                    continue
                for k in (j - 1, j):
                    if k < 0 or k >= n:
                        continue
                    di = d[i]
                    dk = d[k]
                    val = (np.dot(di, dk) - np.dot(di, u[j]) * np.dot(dk, u[j])) * inv
                    sign = 1.0 if i == k else -1.0
                    h[i, k] += sign * val
        # Free variables: not held at a bound by the gradient.
        free = np.ones(n, np.bool_)
        pg = 0.0
        for i in range(n):
            if (t[i] <= 0.0 and g[i] > 0.0) or (t[i] >= 1.0 and g[i] < 0.0):
                free[i] = False
            else:
                pg = max(pg, abs(g[i]))
        if pg < 1e-12:  # metres of length per unit t: converged
            return it
        idx = np.where(free)[0]
        m = idx.shape[0]
        hf = np.empty((m, m))
        gf = np.empty(m)
        for r in range(m):
            gf[r] = g[idx[r]]
            for c in range(m):
                hf[r, c] = h[idx[r], idx[c]]
            hf[r, r] += 1e-12 + 1e-9 * abs(hf[r, r])
        newton = np.linalg.solve(hf, -gf)
        moved = False
        gain = 0.0
        # The Newton step first; where the Hessian is singular (a segment of zero length, or
        # an edge along its segment: the length is not smooth there) it can overshoot, so then
        # a steepest-descent step of at most the whole edge, both with backtracking (Armijo).
        gnorm = np.sqrt(np.dot(gf, gf))
        for attempt in range(2):
            if attempt == 0:
                # No component beyond its edge's length: a near-singular Hessian (a kink of the
                # length) gives huge ones there, which must not freeze the other components.
                step = np.minimum(1.0, np.maximum(-1.0, newton))
            else:
                step = -gf / gnorm
            alpha = 1.0
            for _ls in range(45):
                cand[:] = t
                for r in range(m):
                    cand[idx[r]] = min(1.0, max(0.0, t[idx[r]] + alpha * step[r]))
                fc = 0.0
                p0, p1, p2 = start[0], start[1], start[2]
                for i in range(n):
                    c0 = a[i, 0] + cand[i] * d[i, 0]
                    c1 = a[i, 1] + cand[i] * d[i, 1]
                    c2 = a[i, 2] + cand[i] * d[i, 2]
                    s0, s1, s2 = c0 - p0, c1 - p1, c2 - p2
                    fc += np.sqrt(s0 * s0 + s1 * s1 + s2 * s2 + eps2)
                    p0, p1, p2 = c0, c1, c2
                s0, s1, s2 = goal[0] - p0, goal[1] - p1, goal[2] - p2
                fc += np.sqrt(s0 * s0 + s1 * s1 + s2 * s2 + eps2)
                dec = 0.0
                for i in range(n):
                    dec += g[i] * (cand[i] - t[i])
                if fc <= f + 1e-4 * dec and fc < f:
                    best_t[:] = cand
                    moved = True
                    gain = f - fc
                    break
                alpha *= 0.5
            if moved:
                break
        if not moved:
            return it
        t[:] = best_t
        if gain < 1e-13:  # metres: far below anything the path's length can show
            return it + 1
    return iters


def optimise_bends(
    start: np.ndarray, goal: np.ndarray, a: np.ndarray, b: np.ndarray, t0: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The shortest polyline start -> Q_1 .. Q_n -> goal with Q_i on segment a[i] -> b[i].

    Convex (module docstring), so the Newton iteration's answer is the global optimum for this
    edge sequence. Returns (t, points) with points (n + 2, 3) including the ends."""
    n = a.shape[0]
    if n == 0:
        return np.zeros(0), np.vstack([start, goal])
    d = np.ascontiguousarray(b - a)
    t = np.full(n, 0.5) if t0 is None else np.clip(np.asarray(t0, np.float64), 0.0, 1.0)
    _bends_newton(
        np.ascontiguousarray(start, np.float64),
        np.ascontiguousarray(goal, np.float64),
        np.ascontiguousarray(a, np.float64),
        d,
        t,
        100,
    )
    return t, np.vstack([start, a + t[:, None] * d, goal])


_EDGES: dict[tuple[bytes, float], _Edges] = {}


def _edges_of(boxes: np.ndarray, lift: float, bounds=None) -> _Edges:
    """`_Edges` of these boxes inside `bounds` ((lo, hi) of the workspace, or None), built once per
    process for the few most recent sets of boxes."""
    key = (np.ascontiguousarray(boxes, np.float64).tobytes(), lift, repr(bounds))
    e = _EDGES.get(key)
    if e is None:
        if len(_EDGES) >= 32:
            _EDGES.pop(next(iter(_EDGES)))
        e = _EDGES[key] = _Edges(boxes, lift, bounds)
    return e


class _Edges:
    """The lifted edges of a checker's boxes, cut where they run inside another box (a path cannot
    bend there; where boxes overlap, the free pieces are the union's convex edges), and, for a
    box vertex, the pieces that meet there.

    Per piece: ends `a`, `b`; `ids` (box, axis, corner code); `span` the piece's parameter interval
    on its whole edge (0 and 1 are box vertices)."""

    def __init__(self, boxes: np.ndarray, lift: float, bounds=None):
        boxes = np.asarray(boxes, dtype=np.float64)
        ea, eb, eids = box_edges(boxes, lift)
        a_list, b_list, ids, spans = [], [], [], []
        for e in range(ea.shape[0]):
            p, d = ea[e], eb[e] - ea[e]
            cuts = []
            if bounds is not None:
                # Outside the workspace is no room for a bend (a box standing on the floor has
                # no free bottom edge): the workspace is convex, so a path whose bends are inside
                # it stays inside it.
                lo, hi = np.asarray(bounds[0], float), np.asarray(bounds[1], float)
                t0, t1 = _interval_inside(p, d, np.r_[lo, hi], 0.0)
                if t0 > t1:
                    continue
                cuts += [(-1.0, t0), (t1, 2.0)]
            for o in range(boxes.shape[0]):
                if o == eids[e, 0]:
                    continue
                # Cut `lift` short of the other box too, so a bend there stays clear of it.
                t0, t1 = _interval_inside(p, d, boxes[o], lift)
                if t0 <= t1:
                    cuts.append((t0, t1))
            lo = 0.0
            for t0, t1 in sorted(cuts) + [(1.0, 1.0)]:
                if t0 > lo and (t0 - lo) * np.linalg.norm(d) > 1e-9:
                    a_list.append(p + lo * d)
                    b_list.append(p + min(t0, 1.0) * d)
                    ids.append(eids[e])
                    spans.append((lo, min(t0, 1.0)))
                lo = max(lo, t1)
                if lo >= 1.0:
                    break
        self.a = np.array(a_list).reshape(-1, 3)
        self.b = np.array(b_list).reshape(-1, 3)
        self.d = self.b - self.a
        self.ids = np.array(ids, dtype=np.int64).reshape(-1, 3)
        self.span = np.array(spans).reshape(-1, 2)
        self.index = {}
        for k in range(self.ids.shape[0]):
            box, axis, code = self.ids[k].tolist()
            if self.span[k, 0] == 0.0:
                self.index[(box, axis, code, 0)] = k
            if self.span[k, 1] == 1.0:
                self.index[(box, axis, code, 1)] = k

    def at_vertex(self, e: int, end: int) -> list[int]:
        """The pieces of the two other edges of the same box meeting at end `end` (0: a, 1: b)
        of piece e, when that end is a free box vertex."""
        if self.span[e, end] != float(end):
            return []
        box, axis, code = self.ids[e].tolist()
        o1, o2 = (axis + 1) % 3, (axis + 2) % 3
        bits = {o1: code & 1, o2: (code >> 1) & 1, axis: end}
        out = []
        for ax in (o1, o2):
            p1, p2 = (ax + 1) % 3, (ax + 2) % 3
            k = self.index.get((box, ax, bits[p1] | (bits[p2] << 1), bits[ax]))
            if k is not None:
                out.append(k)
        return out

    def like(self, other: _Edges, e: int, point: np.ndarray) -> int | None:
        """The piece of this set that is piece `e` of `other` (the same edge, nearest `point`)."""
        same = np.nonzero(np.all(self.ids == other.ids[e], axis=1))[0]
        if same.size == 0:
            return None
        return int(same[np.argmin(_point_segment_distance(point, self.a[same], self.b[same]))])


def _interval_inside(p: np.ndarray, d: np.ndarray, box: np.ndarray, tol: float):
    """The parameter interval of segment p + t d, t in [0, 1], inside the closed box grown by
    tol (t0 > t1 when it misses)."""
    t0, t1 = 0.0, 1.0
    for ax in range(3):
        lo, hi = box[ax] - tol, box[3 + ax] + tol
        if abs(d[ax]) < 1e-300:
            if p[ax] < lo or p[ax] > hi:
                return 1.0, 0.0
            continue
        ta, tb = sorted(((lo - p[ax]) / d[ax], (hi - p[ax]) / d[ax]))
        t0, t1 = max(t0, ta), min(t1, tb)
    return t0, t1


def _solve(start, goal, edges: _Edges, seq: list[int]):
    if not seq:
        pts = np.vstack([start, goal])
        return np.zeros(0), pts, path_length(pts)
    pts = np.empty((len(seq) + 2, 3))
    t, seg = _solve_bends(start, goal, edges.a, edges.d, np.array(seq, np.int64), pts)
    return t, pts, float(seg.sum())


@njit(cache=True)
def _first_hit_nb(pts, boxes, tol):
    for i in range(pts.shape[0] - 1):
        for b in range(boxes.shape[0]):
            if segment_hits_box(pts[i], pts[i + 1], boxes[b], tol):
                return i, b
    return -1, -1


def _first_hit(pts: np.ndarray, checker: BoxChecker) -> tuple[int, int] | None:
    """(segment, box) of the first segment of the polyline that touches a box, or None."""
    i, b = _first_hit_nb(np.ascontiguousarray(pts, np.float64), checker.boxes, checker.tol)
    return None if i < 0 else (int(i), int(b))


def _nearest_edge(p, q, edges: _Edges, checker: BoxChecker, box: int, skip) -> int | None:
    """The edge of `box` nearest to the middle of the part of segment p -> q inside it (the
    edge the segment should wrap instead of cutting through), other than those in `skip`."""
    ids = np.nonzero(edges.ids[:, 0] == box)[0]
    ids = ids[~np.isin(ids, list(skip))]
    if ids.size == 0:
        return None
    return int(
        ids[
            _nearest_edge_nb(
                np.ascontiguousarray(p, np.float64),
                np.ascontiguousarray(q, np.float64),
                checker.boxes,
                float(checker.tol),
                box,
                edges.a,
                edges.b,
                np.ascontiguousarray(ids, np.int64),
            )
        ]
    )


@njit(cache=True)
def _nearest_edge_nb(p, q, boxes, tol, box, a, b, ids):
    """`_nearest_edge`'s arithmetic (it was numpy's, a dozen calls): 65 samples of p -> q, the
    mean of those inside the box grown by tol (or the segment's middle when none is), and the
    position in `ids` of the edge nearest to it. The mean is numpy's (sums in sample order, then
    the division), the distances `_distance_to`'s: the same answer bit for bit."""
    acc = np.zeros(3)
    k = 0
    for i in range(65):
        t = i * (1.0 / 64.0)
        inside = True
        s = np.empty(3)
        for ax in range(3):
            s[ax] = p[ax] + t * (q[ax] - p[ax])
            if not (s[ax] >= boxes[box, ax] - tol and s[ax] <= boxes[box, 3 + ax] + tol):
                inside = False
        if inside:
            for ax in range(3):
                acc[ax] = s[ax] if k == 0 else acc[ax] + s[ax]
            k += 1
    x = np.empty(3)
    for ax in range(3):
        x[ax] = acc[ax] / k if k > 0 else 0.5 * (p[ax] + q[ax])
    best = np.inf
    pick = 0
    for r in range(ids.shape[0]):
        dist = _distance_to(x[0], x[1], x[2], a, b, ids[r])
        if dist < best:
            best = dist
            pick = r
    return pick


def _repair(start, goal, edges: _Edges, seq: list[int], checker: BoxChecker):
    """Solve the edge sequence; while a segment of the solution touches a box, add a bend on
    that box's edge nearest to the segment, between the segment's two bends, and solve again."""
    t, pts, length = _solve(start, goal, edges, seq)
    for _ in range(2 * len(seq) + 8):
        hit = _first_hit(pts, checker)
        if hit is None:
            return seq, t, pts, length, True
        i, box = hit
        e = _nearest_edge(pts[i], pts[i + 1], edges, checker, box, seq[max(0, i - 1) : i + 1])
        if e is None:
            break
        seq = seq[:i] + [e] + seq[i:]
        t, pts, length = _solve(start, goal, edges, seq)
    return seq, t, pts, length, False


def _refine(start, goal, edges: _Edges, seq: list[int], checker: BoxChecker, rounds: int = 12):
    """Make an edge sequence clear (`_repair`), then improve it locally: bends whose neighbours
    see each other are dropped, and a bend stopped at a box vertex tries the edges meeting there.
    Returns (sequence, points, length, clear)."""
    seq, t, pts, length, ok = _repair(start, goal, edges, list(seq), checker)
    if not ok:
        return seq, pts, length, False
    for _ in range(rounds):
        improved = False
        # Drop a bend the path does not need (the straight line past it is clear).
        for i in range(len(seq)):
            cand = seq[:i] + seq[i + 1 :]
            ct, cp, cl = _solve(start, goal, edges, cand)
            if cl <= length + 1e-12 and checker.path_free(cp):
                seq, t, pts, length, improved = cand, ct, cp, cl, True
                break
        if improved:
            continue
        # A bend at the end of its edge may belong on one of the edges meeting at that vertex.
        for i, ti in enumerate(t):
            if 1e-6 < ti < 1.0 - 1e-6:
                continue
            for e2 in edges.at_vertex(seq[i], 1 if ti > 0.5 else 0):
                for cand in (
                    seq[:i] + [e2] + seq[i + 1 :],
                    seq[: i + 1] + [e2] + seq[i + 1 :],
                    seq[:i] + [e2] + seq[i:],
                ):
                    ct, cp, cl = _solve(start, goal, edges, cand)
                    if cl < length - 1e-10 and checker.path_free(cp):
                        seq, t, pts, length, improved = cand, ct, cp, cl, True
                        break
                if improved:
                    break
            if improved:
                break
        if not improved:
            break
    return seq, pts, length, True


@dataclass(frozen=True, eq=False)
class Taut:
    """A corridor pulled taut: its polyline (clear of the checker it was pulled against), the
    edges its bends wrap (indices into `box_edges` of those boxes) and its length (metres)."""

    points: np.ndarray
    edges: tuple[int, ...]
    length: float
    exact: bool  # False when the edge solution failed and `points` is only slid taut


def pull_taut(points: np.ndarray, checker: BoxChecker, resolution: float, bounds=None) -> Taut:
    """The shortest path in the corridor of `points` (a clear polyline) against `checker`'s boxes,
    its bends inside `bounds` ((lo, hi) of the workspace; None: anywhere).

    The result is clear of `checker` and has the ends of `points`; when the edge solution is not
    clear (it should not happen), `points` slid taut by `core.smoothing.tighten` is returned."""
    from core.smoothing import _tighten

    pts = np.ascontiguousarray(points, dtype=np.float64)
    start, goal = pts[0], pts[-1]
    if checker.segment_free(start, goal):
        line = np.vstack([start, goal])
        return Taut(line, (), path_length(line), True)
    # A rough slide is enough to read off the edges (the exact solve does the rest).
    slid = (
        _tighten(
            pts,
            checker.boxes,
            checker.tol,
            TIGHTEN_SEG * resolution,
            TIGHTEN_ROUNDS,
            TIGHTEN_GAIN * resolution,
        )
        if pts.shape[0] >= 3
        else pts
    )
    if not checker.path_free(slid):
        slid = pts
    edges = _edges_of(checker.boxes, LIFT, bounds)
    if edges.a.shape[0] == 0:
        return Taut(slid, (), path_length(slid), False)
    # Each interior bend of the slid path wraps its nearest edge; runs on one edge are one bend.
    seq: list[int] = []
    nearest = np.empty(max(0, slid.shape[0] - 2), np.int64)
    _nearest_edges(np.ascontiguousarray(slid[1:-1], np.float64), edges.a, edges.b, nearest)
    for e in nearest.tolist():
        if not seq or seq[-1] != e:
            seq.append(e)
    seq, taut, length, ok = _refine(start, goal, edges, seq, checker)
    if not (ok and length <= path_length(slid) + 1e-12):
        return Taut(slid, (), path_length(slid), False)
    return Taut(taut, tuple(seq), length, True)


def widen(taut: Taut, checker: BoxChecker, margin: float, bounds=None) -> Taut | None:
    """The same corridor around `checker`'s boxes grown by `margin` (metres): the room rounded
    corners may use, or the clearance the Eq. 2 objective asks for. None when the grown boxes
    close the corridor or swallow an end."""
    if margin <= 0.0 or not taut.exact:
        return taut
    start, goal = taut.points[0], taut.points[-1]
    roomy = checker.grown(margin)
    if not roomy.points_free(np.vstack([start, goal])).all():
        return None
    wide = _edges_of(roomy.boxes, LIFT, bounds)
    exact = _edges_of(checker.boxes, LIFT, bounds)
    seq = [wide.like(exact, e, q) for e, q in zip(taut.edges, taut.points[1:-1])]
    seq, pts, length, ok = _refine(start, goal, wide, [e for e in seq if e is not None], roomy)
    if not ok:
        return None
    return Taut(pts, tuple(seq), length, True)


def side_signature(points: np.ndarray, boxes: np.ndarray) -> bytes:
    """Which side of each box a polyline passes, as `ant_signatures` reads it for ant paths: for
    every box, the region (below, across or above it on each axis) of the polyline's vertex
    nearest to the box's centre."""
    b = np.ascontiguousarray(boxes, np.float64)
    out = np.empty((b.shape[0], 3), np.int8)
    _side_codes(np.ascontiguousarray(points, np.float64), b, out)
    return out.tobytes()


@njit(cache=True)
def _side_codes(pts, boxes, out):
    """`side_signature`'s codes (it was numpy's: the norms of every vertex to every centre, the
    first nearest, the comparisons), the distances summed as numpy's norm sums them."""
    for bx in range(boxes.shape[0]):
        c0 = 0.5 * (boxes[bx, 0] + boxes[bx, 3])
        c1 = 0.5 * (boxes[bx, 1] + boxes[bx, 4])
        c2 = 0.5 * (boxes[bx, 2] + boxes[bx, 5])
        best = np.inf
        near = 0
        for i in range(pts.shape[0]):
            x0 = pts[i, 0] - c0
            x1 = pts[i, 1] - c1
            x2 = pts[i, 2] - c2
            dist = np.sqrt((x0 * x0 + x1 * x1) + x2 * x2)
            if dist < best:
                best = dist
                near = i
        for ax in range(3):
            v = pts[near, ax]
            out[bx, ax] = (1 if v > boxes[bx, 3 + ax] else 0) - (1 if v < boxes[bx, ax] else 0)


@njit(cache=True)
def ant_signatures(steps, axes, start_ijk, boxes, ant_dirs, ant_moves):
    """`side_signature` of every ant's path of an iteration, as one integer each (0: no path):
    for every box, the region (below, across or above it on each axis) of the path's cell
    nearest to the box's centre, in base 3. Paths through different corridors almost always
    differ in it; the ants of one corridor mostly share it.

    A path is followed on the lattice's indices (`steps[d]`: move d's step on each axis, from
    the start's indices `start_ijk`), and a cell's coordinates are read from the lattice's axes
    (`axes[a, i]`, the grid's coordinates, which it builds axis by axis): three small tables
    instead of the grid's (N, 3) coordinates, which the walks have pushed out of the caches by
    the time this runs."""
    ants = ant_moves.shape[0]
    nb = boxes.shape[0]
    out = np.zeros(ants, np.int64)
    best = np.empty(nb)
    at = np.empty((nb, 3), np.int64)
    centre = np.empty((nb, 3))
    for b in range(nb):
        for ax in range(3):
            centre[b, ax] = 0.5 * (boxes[b, ax] + boxes[b, 3 + ax])
    ijk = np.empty(3, np.int64)
    for k in range(ants):
        m = ant_moves[k]
        if m == 0:
            continue
        for b in range(nb):
            best[b] = np.inf
        for ax in range(3):
            ijk[ax] = start_ijk[ax]
        for i in range(m + 1):
            if i > 0:
                d = ant_dirs[k, i - 1]
                for ax in range(3):
                    ijk[ax] += steps[d, ax]
            x0 = axes[0, ijk[0]]
            x1 = axes[1, ijk[1]]
            x2 = axes[2, ijk[2]]
            for b in range(nb):
                c = centre[b, 0] - x0
                dist = 0.0 + c * c
                c = centre[b, 1] - x1
                dist += c * c
                c = centre[b, 2] - x2
                dist += c * c
                if dist < best[b]:
                    best[b] = dist
                    for ax in range(3):
                        at[b, ax] = ijk[ax]
        code = 1
        for b in range(nb):
            for ax in range(3):
                x = axes[ax, at[b, ax]]
                r = 0 if x < boxes[b, ax] else (2 if x > boxes[b, 3 + ax] else 1)
                code = code * 3 + r
        out[k] = code
    return out


class Corridors:
    """The candidate corridors of a colony run: for every distinct `ant_signatures` value (which
    side of each box the path passes), the shortest ant path seen with it.

    `offer` is called once per iteration with the colony's per-ant arrays (after the pheromone
    update, which does not change them)."""

    def __init__(self, grid, start: int, boxes: np.ndarray):
        axes, steps, start_ijk = grid.lattice(start)
        self.args = (steps, axes, start_ijk, np.ascontiguousarray(boxes, np.float64))
        self.paths: dict[int, tuple[float, bytes]] = {}

    def offer(self, ant_len: np.ndarray, ant_moves: np.ndarray, ant_dirs: np.ndarray) -> None:
        sig = ant_signatures(*self.args, ant_dirs, ant_moves)
        # The shortest ant of each signature (the lowest index on ties), in plain Python: a few
        # dozen ants, where numpy's per-call cost was most of the time.
        shortest: dict[int, int] = {}
        lengths = ant_len.tolist()
        for k, code in enumerate(sig.tolist()):
            if code != 0 and (code not in shortest or lengths[k] < lengths[shortest[code]]):
                shortest[code] = k
        for code, k in shortest.items():
            old = self.paths.get(code)
            if old is None or lengths[k] < old[0]:
                self.paths[code] = (lengths[k], ant_dirs[k, : ant_moves[k]].tobytes())

    def best(self, k: int) -> list[np.ndarray]:
        """The moves (int8 arrays) of the k shortest corridors' paths, shortest first."""
        kept = sorted(self.paths.values())[:k]
        return [np.frombuffer(dirs, dtype=np.int8) for _, dirs in kept]
