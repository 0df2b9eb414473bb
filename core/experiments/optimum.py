"""The exact-optimum reference of the benchmark (offline; docs/results.md, "Distance to the limit").

The shortest path of the gripper point among the inflated boxes, inside the workspace, is a
polyline whose bends lie on box edges. This tool finds it the textbook way, sharing no code with
the planners (so it can judge them): a visibility graph on the start, the goal and points densely
spaced along every box edge (the parts inside the workspace and outside the other boxes),
searched with scipy's Dijkstra, whose bends are then slid along their edges to the optimum with
scipy's L-BFGS-B (for a fixed sequence of edges the length is convex in the positions along
them). Bends sit on the closed boxes' edges, so the result is the infimum of the lengths of clear
paths: a planner can come as close as it likes, never below. An upper bound on the optimum (any
clear path's length: the grid optimum's) limits the graph to the ellipsoid of points p with
|s - p| + |p - g| <= bound (nothing outside it can lie on a shorter path), which keeps the large
cell's graph small. Cost: seconds per scene; results are kept per scene in memory.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

SAMPLES_PER_EDGE = 24
_CACHE: dict = {}


def _blocked(p: np.ndarray, q: np.ndarray, lo: np.ndarray, hi: np.ndarray, eps: float):
    """Segments p[i] -> q[i] through the *open* box (lo, hi) shrunk by eps."""
    d = q - p
    t_in = np.zeros(len(p))
    t_out = np.ones(len(p))
    for a in range(3):
        lo_a, hi_a = lo[a] + eps, hi[a] - eps
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (lo_a - p[:, a]) / d[:, a]
            t2 = (hi_a - p[:, a]) / d[:, a]
        flat = np.abs(d[:, a]) < 1e-15
        inside = (p[:, a] > lo_a) & (p[:, a] < hi_a)
        t1 = np.where(flat, np.where(inside, -np.inf, np.inf), t1)
        t2 = np.where(flat, np.inf, t2)
        t_in = np.maximum(t_in, np.minimum(t1, t2))
        t_out = np.minimum(t_out, np.maximum(t1, t2))
    return t_in < t_out


def _edge_pieces(boxes, lo_ws, hi_ws) -> list[tuple[np.ndarray, np.ndarray]]:
    """Every box edge, less the parts inside another open box or outside the workspace."""
    out = []
    t = np.linspace(0.0, 1.0, 4001)
    for k, (lo, hi) in enumerate(boxes):
        corners = [np.array([(lo, hi)[(c >> a) & 1][a] for a in range(3)]) for c in range(8)]
        for i in range(8):
            for a in range(3):
                j = i | (1 << a)
                if j == i:
                    continue
                p, q = corners[i], corners[j]
                x = p + t[:, None] * (q - p)
                bad = np.any((x < lo_ws - 1e-12) | (x > hi_ws + 1e-12), axis=1)
                for m, (lo2, hi2) in enumerate(boxes):
                    if m != k:
                        bad |= np.all((x > lo2) & (x < hi2), axis=1)
                free = np.flatnonzero(~bad)
                if free.size == 0:
                    continue
                for r in np.split(free, np.flatnonzero(np.diff(free) > 1) + 1):
                    out.append((x[r[0]], x[r[-1]]))
    return out


def exact_optimum(start, goal, boxes, bounds, upper: float = math.inf) -> tuple[float, np.ndarray]:
    """(length, polyline) of the shortest path from start to goal that enters no open box of
    `boxes` ((B, 6) lo and hi, the inflated boxes) and stays inside `bounds` ((lo, hi)), in the
    boxes' units; `upper`, any clear path's length, prunes the graph. (inf, empty) when none."""
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    b = np.asarray(boxes, float).reshape(-1, 6)
    pairs = [(r[:3], r[3:]) for r in b]
    lo_ws, hi_ws = np.asarray(bounds[0], float), np.asarray(bounds[1], float)
    key = (start.tobytes(), goal.tobytes(), b.tobytes(), lo_ws.tobytes(), hi_ws.tobytes())
    if key in _CACHE:
        return _CACHE[key]
    slack = upper * (1 + 1e-9) if math.isfinite(upper) else math.inf
    nodes, edge_of, edges = [start, goal], [-1, -1], []
    s = np.linspace(0.0, 1.0, SAMPLES_PER_EDGE + 1)
    for a, e in _edge_pieces(pairs, lo_ws, hi_ws):
        x = a + s[:, None] * (e - a)
        keep = np.linalg.norm(x - start, axis=1) + np.linalg.norm(x - goal, axis=1) <= slack
        if not keep.any():
            continue
        edges.append((a, e))
        for p in x[keep]:
            nodes.append(p)
            edge_of.append(len(edges) - 1)
    nodes = np.array(nodes)
    edge_of = np.array(edge_of)
    n = len(nodes)
    ds = np.linalg.norm(nodes - start, axis=1)
    dg = np.linalg.norm(nodes - goal, axis=1)
    rows, cols, wts = [], [], []
    for i0 in range(n):
        j = np.arange(i0 + 1, n)
        w = np.linalg.norm(nodes[j] - nodes[i0], axis=1)
        ok = (np.minimum(ds[i0] + dg[j], ds[j] + dg[i0]) + w <= slack) & (w > 0)
        j, w = j[ok], w[ok]
        if j.size == 0:
            continue
        p = np.broadcast_to(nodes[i0], (j.size, 3))
        free = np.ones(j.size, bool)
        for lo, hi in pairs:
            free &= ~_blocked(p, nodes[j], lo, hi, 1e-12)
        rows.append(np.full(int(free.sum()), i0))
        cols.append(j[free])
        wts.append(w[free])
    if not rows:
        return math.inf, np.zeros((0, 3))
    g = csr_matrix(
        (np.concatenate(wts), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    )
    dist, pred = dijkstra(g, directed=False, indices=0, return_predecessors=True)
    if not math.isfinite(dist[1]):
        return math.inf, np.zeros((0, 3))
    chain = [1]
    while chain[-1] != 0:
        chain.append(int(pred[chain[-1]]))
    chain = chain[::-1][1:-1]
    graph_path = np.vstack([start, nodes[chain], goal]) if chain else np.vstack([start, goal])
    seq, t0 = [], []
    for c in chain:
        e = int(edge_of[c])
        if not seq or seq[-1] != e:
            a, z = edges[e]
            seq.append(e)
            t0.append(np.dot(nodes[c] - a, z - a) / np.dot(z - a, z - a))
    result = (float(dist[1]), graph_path)
    if seq:
        a = np.array([edges[e][0] for e in seq])
        d = np.array([edges[e][1] - edges[e][0] for e in seq])

        def length(t):
            pts = np.vstack([start, a + t[:, None] * d, goal])
            return np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()

        res = minimize(
            length,
            np.array(t0),
            method="L-BFGS-B",
            bounds=[(0.0, 1.0)] * len(seq),
            options={"ftol": 1e-15, "gtol": 1e-12},
        )
        pts = np.vstack([start, a + res.x[:, None] * d, goal])
        ok = all(not _blocked(pts[:-1], pts[1:], lo, hi, 1e-9).any() for lo, hi in pairs)
        if ok and res.fun < result[0]:
            result = (float(res.fun), pts)
    _CACHE[key] = result
    return result


def scene_optimum(scenario, upper: float = math.inf) -> float:
    """The exact optimum of a scenario's gripper point, metres (its boxes inflated by the
    workspace clearance; mesh obstacles are not handled: nan)."""
    if getattr(scenario, "meshes", ()):
        return math.nan
    c = scenario.workspace.clearance
    boxes = np.array([np.r_[np.array(b.min) - c, np.array(b.max) + c] for b in scenario.obstacles])
    ws = scenario.workspace
    length, _ = exact_optimum(
        scenario.start.position,
        scenario.goal.position,
        boxes.reshape(-1, 6),
        (ws.min, ws.max),
        upper,
    )
    return length
