"""Any-angle planners beside the colony (docs/algorithm.md, "Any-angle planners and the default").

- `astar-taut`: the grid's shortest path (core.planners.GridOptimumPlanner's search) pulled taut
  by the project's own final stage (`core.smoothing.taut_final`, as ESACO's final path is made).
- `lazy-theta`: 3D Lazy Theta* (Nash, Koenig and Tovey, AAAI 2010) on the same grid and moves,
  its line of sight the exact segment test against the same inflated boxes.
- `esaco-fast`, the default: the shortest path of the box edges' visibility graph (the start, the
  goal and points along every free piece of every inflated box's edges; A*, each segment
  tested when it would improve a node), pulled taut by the same final stage. It sees every
  corridor the boxes leave, which the grid's optimum (one corridor) and the colony (the corridors
  its ants happen to walk) do not. Where the obstacles are not boxes (meshes) it is A* + the
  paper's smoothing. With `[planner] budget_s` the ESACO colony searches on after it for the
  rest of the budget (`AntColonyPlanner`, anytime), never returning a longer path.

The kernels are plain `numba.njit(cache=True)` with their own slab test, so they share no
compiled code with the other kernel modules (numba caches a kernel on its own file alone).
"""

from __future__ import annotations

import heapq
import math
import time
from collections.abc import Callable

import numba
import numpy as np
from scipy.sparse.csgraph import dijkstra  # loaded with the module, not on a planner's clock

from core.collision import BoxChecker
from core.geometry import path_length
from core.interfaces import Progress
from core.scenario import PlannerConfig

# Points placed along each free piece of a box edge, its two ends included (the visibility graph's
# nodes); the taut stage then slides each bend to its optimum along the edge, so this sets which
# corridor is picked, not how short it is. 4 found the optimum's corridor on the shipped scenes
# but not on 6 of 300 random two-box scenes (the property test); 10 on all of them.
EDGE_SAMPLES = 6
# How far above an edge the graph's nodes sit (metres): out of the touch tolerance (1e-9 m).
NODE_LIFT = 1e-6
# ... and no two nearer than the workspace's diagonal over this.
NODE_SPACING = 60.0
# The room the final path's rounded corners use (metres; ESACO's is 1 % of the grid spacing):
# fixed, so the excess over the optimum it costs (about 0.02 %) does not grow with the spacing.
FINAL_MARGIN = 5e-5
# The largest visibility graph the default builds (nodes); beyond it, A* + taut.
MAX_NODES = 20000
# Other corridors: through nodes whose best path is within this fraction of the shortest, at
# most CORRIDOR_CANDIDATES corridors in all.
VIA_SLACK = 0.005
CORRIDOR_CANDIDATES = 3


@numba.njit(cache=True, inline="always")
def _seg_free(p0, p1, p2, q0, q1, q2, boxes, tol):
    """Segment p -> q misses every closed box grown by tol (slab test, as core.geometry's)."""
    for b in range(boxes.shape[0]):
        t0 = 0.0
        t1 = 1.0
        hit = True
        for a in range(3):
            pa = p0 if a == 0 else (p1 if a == 1 else p2)
            qa = q0 if a == 0 else (q1 if a == 1 else q2)
            lo = boxes[b, a] - tol
            hi = boxes[b, 3 + a] + tol
            d = qa - pa
            if abs(d) < 1e-300:
                if pa < lo or pa > hi:
                    hit = False
                    break
            else:
                ta = (lo - pa) / d
                tb = (hi - pa) / d
                if ta > tb:
                    ta, tb = tb, ta
                if ta > t0:
                    t0 = ta
                if tb < t1:
                    t1 = tb
                if t0 > t1:
                    hit = False
                    break
        if hit:
            return False
    return True


@numba.njit(cache=True)
def _free(pts, i, j, boxes, tol):
    return _seg_free(pts[i, 0], pts[i, 1], pts[i, 2], pts[j, 0], pts[j, 1], pts[j, 2], boxes, tol)


@numba.njit(cache=True)
def _dist(pts, i, j):
    x = pts[i, 0] - pts[j, 0]
    y = pts[i, 1] - pts[j, 1]
    z = pts[i, 2] - pts[j, 2]
    return math.sqrt(x * x + y * y + z * z)


@numba.njit(cache=True, inline="always")
def _tangent(nodes, nrm, u, v):
    """Can a shortest path bend at node u (on a box edge) and go on to v? Only if the segment's
    line touches the box at u without entering it (taut): not when it leaves into the quadrant
    beyond both faces that meet at the edge (d . n1 > 0 and d . n2 > 0), where a path would be
    shorter cutting past the edge. nrm[u] holds the two faces' outward normals; zeros (the start,
    the goal, the ends of a piece) allow every segment."""
    a = 0.0
    b = 0.0
    for k in range(3):
        d = nodes[v, k] - nodes[u, k]
        a += d * nrm[u, k]
        b += d * nrm[u, 3 + k]
    return not (a > 1e-12 and b > 1e-12)


@numba.njit(cache=True)
def visibility_search(nodes, nrm, boxes, tol, src, dst, slack):
    """Shortest paths from nodes[src] on the complete graph of `nodes` whose edges are the clear,
    taut segments (`_tangent`): A* toward nodes[dst] with the straight-line heuristic, a segment
    tested only when it would improve its end's cost and could still lead to a path within
    (1 + slack) of the best to dst so far; after dst it goes on until the queue's least cost
    passes (1 + slack) times dst's, so the distance of every node whose best path src -> node ->
    dst is that short is exact. (A lazy variant, testing a segment when its end leaves the
    queue and repairing, was 3-12x slower on the paper scenes with the arm's tool boxes: most
    first guesses were blocked.) Returns (parent, dist): dist inf where not settled, parent[dst]
    < 0 when dst is not reached."""
    n = nodes.shape[0]
    g = np.full(n, np.inf)
    h = np.empty(n)
    for i in range(n):
        h[i] = _dist(nodes, i, dst)
    parent = np.full(n, -1, np.int64)
    closed = np.zeros(n, np.bool_)
    g[src] = 0.0
    heap = [(h[src], np.int64(src))]
    grow = 1.0 + slack
    while len(heap) > 0:
        f, u = heapq.heappop(heap)
        if closed[u] or f != g[u] + h[u]:
            continue  # stale entry
        if f > g[dst] * grow:
            break  # every node that can lie on a path this short is settled
        closed[u] = True
        gu = g[u]
        for v in range(n):
            if closed[v]:
                continue
            c = gu + _dist(nodes, u, v)
            if (
                c < g[v]
                and c + h[v] <= g[dst] * grow
                and _tangent(nodes, nrm, u, v)
                and _tangent(nodes, nrm, v, u)
                and _free(nodes, u, v, boxes, tol)
            ):
                g[v] = c
                parent[v] = u
                heapq.heappush(heap, (c + h[v], v))
    for i in range(n):
        if not closed[i]:
            g[i] = np.inf
    if not closed[dst]:
        parent[dst] = -1
    return parent, g


@numba.njit(cache=True)
def lazy_theta(neighbors, step_length, coords, start, goal, boxes, tol):
    """3D Lazy Theta* on the grid (its free cells and moves), line of sight the exact segment test
    against `boxes` grown by `tol`. Returns parent (N,): follow it from `goal` to `start`
    (parent[goal] < 0 when not reached)."""
    n = coords.shape[0]
    g = np.full(n, np.inf)
    h = np.empty(n)
    for i in range(n):
        x = coords[i, 0] - coords[goal, 0]
        y = coords[i, 1] - coords[goal, 1]
        z = coords[i, 2] - coords[goal, 2]
        h[i] = math.sqrt(x * x + y * y + z * z)
    parent = np.full(n, -1, np.int64)
    closed = np.zeros(n, np.bool_)
    g[start] = 0.0
    parent[start] = start
    heap = [(h[start], np.int64(start))]
    m = neighbors.shape[1]
    while len(heap) > 0:
        f, s = heapq.heappop(heap)
        if closed[s] or f != g[s] + h[s]:
            continue
        p = parent[s]
        if p != s and not _free(coords, p, s, boxes, tol):
            # SetVertex: no line of sight to the assumed parent; the best closed neighbour.
            best = np.inf
            bp = -1
            for d in range(m):
                w = np.int64(neighbors[s, d])
                if w >= 0 and closed[w]:
                    c = g[w] + step_length[d]
                    if c < best:
                        best = c
                        bp = w
            g[s] = best
            parent[s] = bp
            if bp < 0:
                continue
            if best + h[s] > f:
                heapq.heappush(heap, (best + h[s], s))
                continue
        closed[s] = True
        if s == goal:
            break
        ps = parent[s]
        for d in range(m):
            v = np.int64(neighbors[s, d])
            if v < 0 or closed[v]:
                continue
            # Path 2 (assumed: line of sight from the parent, checked when v is expanded).
            c = g[ps] + _dist(coords, ps, v)
            if c < g[v]:
                g[v] = c
                parent[v] = ps
                heapq.heappush(heap, (c + h[v], v))
    if not closed[goal]:
        parent[goal] = -1
    return parent


_NODES: dict = {}


def edge_nodes(boxes: np.ndarray, tol: float, bounds) -> tuple:
    """The visibility graph's nodes on the boxes: EDGE_SAMPLES points along every free piece of
    every box edge inside `bounds` (core.taut's pieces, lifted taut.LIFT off the box, cut where
    they run inside another box or leave the workspace), those clear of every box; and the piece
    each lies on, and its edge's two face normals (zeros at a piece's ends). They depend on the boxes and the workspace alone: kept for a few scenes."""
    from core import taut

    key = (np.ascontiguousarray(boxes, np.float64).tobytes(), float(tol), repr(bounds))
    hit = _NODES.get(key)
    if hit is not None:
        return hit
    edges = taut._edges_of(boxes, taut.LIFT, bounds)
    # Per piece: EDGE_SAMPLES points, fewer on a short piece (at least its two ends), so that no
    # two are nearer than 1/NODE_SPACING of the workspace's diagonal.
    lo, hi = (np.zeros(3), np.ones(3)) if bounds is None else map(np.asarray, bounds)
    spacing = float(np.linalg.norm(np.asarray(hi, float) - np.asarray(lo, float))) / NODE_SPACING
    lengths = np.linalg.norm(edges.d, axis=1)
    counts = np.clip(np.ceil(lengths / spacing).astype(np.int64) + 1, 2, EDGE_SAMPLES)
    piece = np.repeat(np.arange(edges.a.shape[0]), counts)
    start = np.cumsum(counts) - counts
    k = np.arange(piece.shape[0]) - np.repeat(start, counts)
    s = k / (counts[piece] - 1.0) if piece.shape[0] else np.zeros(0)
    pts = edges.a[piece] + s[:, None] * edges.d[piece]
    # The outward normals of the two faces meeting at each interior sample's edge (_tangent).
    nrm = np.zeros((pts.shape[0], 6))
    inner = (k > 0) & (k < counts[piece] - 1) if piece.shape[0] else np.zeros(0, bool)
    for i in np.flatnonzero(inner):
        _, axis, code = edges.ids[piece[i]]
        nrm[i, (axis + 1) % 3] = 1.0 if code & 1 else -1.0
        nrm[i, 3 + (axis + 2) % 3] = 1.0 if code & 2 else -1.0
    keep = BoxChecker(boxes, (), tol).points_free(pts) if pts.shape[0] else np.zeros(0, bool)
    out = (np.ascontiguousarray(pts[keep]), piece[keep], np.ascontiguousarray(nrm[keep]))
    for a in out:
        a.setflags(write=False)
    if len(_NODES) >= 8:
        _NODES.pop(next(iter(_NODES)))
    _NODES[key] = out
    return out


def visibility_path(start, goal, checker: BoxChecker, bounds):
    """The shortest clear polyline from start to goal through the visibility graph's nodes and the
    edge pieces its bends lie on: (points, pieces), or None (no path, or more than MAX_NODES)."""
    found = _graph(start, goal, checker, bounds)
    if found is None:
        return None
    nodes, piece, parent, _, _ = found
    chain = [1]
    while chain[-1] != 0:
        chain.append(int(parent[chain[-1]]))
    chain = chain[::-1]
    return nodes[chain], [int(piece[c]) for c in chain[1:-1]]


def _graph(start, goal, checker: BoxChecker, bounds, slack: float = 0.0):
    """(nodes, piece of each node (-1 for the ends), parents and distances from the start, the
    nodes' face normals) or None."""
    boxes = np.ascontiguousarray(checker.boxes, np.float64)
    pts, piece, nrm = edge_nodes(boxes, checker.tol, bounds)
    if pts.shape[0] + 2 > MAX_NODES:
        return None
    nodes = np.vstack([np.asarray(start, float), np.asarray(goal, float), pts])
    nrm = np.vstack([np.zeros((2, 6)), nrm])
    parent, dist = visibility_search(nodes, nrm, boxes, float(checker.tol), 0, 1, slack)
    if parent[1] < 0:
        return None
    return nodes, np.r_[-1, -1, piece], parent, dist, nrm


def corridors(start, goal, checker: BoxChecker, bounds) -> list[tuple[np.ndarray, list[int]]]:
    """Up to CORRIDOR_CANDIDATES polylines through the visibility graph in distinct corridors
    (core.taut.side_signature), shortest first: the graph's shortest path, then the shortest
    path through each node whose best path through it is within VIA_SLACK of the shortest (the
    sampled graph ranks two corridors within its sampling error either way; pulled taut, the
    shorter wins): the distances from the start (the first search, gone on past the goal) and
    from the goal (the same search the other way). Only segments that can lie on a path that
    short are tested."""
    from core import taut

    found = _graph(start, goal, checker, bounds, VIA_SLACK)
    if found is None:
        return []
    nodes, piece, p0, d0, nrm = found
    chain = [1]
    while chain[-1] != 0:
        chain.append(int(p0[chain[-1]]))
    chain = chain[::-1]
    first = nodes[chain]
    out = [(first, [int(piece[c]) for c in chain[1:-1]])]
    bound = d0[1] * (1.0 + VIA_SLACK)
    boxes = np.ascontiguousarray(checker.boxes, np.float64)
    # The same search from the goal: p1 leads each node on toward the goal.
    p1, d1 = visibility_search(nodes, nrm, boxes, float(checker.tol), 1, 0, VIA_SLACK)
    via = d0 + d1
    seen = {taut.side_signature(first, boxes)}
    for v in np.argsort(via, kind="stable"):
        if len(out) >= CORRIDOR_CANDIDATES or not via[v] <= bound:
            break
        if v < 2:
            continue
        a = [int(v)]
        while a[-1] != 0:
            a.append(int(p0[a[-1]]))
        b = [int(v)]
        while b[-1] != 1:
            b.append(int(p1[b[-1]]))
        idx = a[::-1] + b[1:]
        pts = nodes[idx]
        sig = taut.side_signature(pts, boxes)
        if sig in seen:
            continue
        seen.add(sig)
        out.append((pts, [int(piece[i]) for i in idx[1:-1]]))
    return out


def pulled(start, goal, pieces: list[int], checker: BoxChecker, bounds):
    """The taut path on this sequence of edge pieces (core.taut's exact solve and local moves;
    the visibility graph's bends are on the pieces already, so no slide is needed), or None."""
    from core import taut

    edges = taut._edges_of(checker.boxes, taut.LIFT, bounds)
    seq: list[int] = []
    for e in pieces:
        if not seq or seq[-1] != e:
            seq.append(e)
    if not seq:
        line = np.vstack([start, goal])
        return taut.Taut(line, (), path_length(line), True)
    seq, pts, length, ok = taut._refine(start, goal, edges, seq, checker)
    return taut.Taut(pts, tuple(seq), length, True) if ok else None


# ------------------------------------------------------------------------------------------
# Planners


def _grid_search(problem):
    """The grid's shortest path (cells), by scipy's Dijkstra from the start, as `astar` gets it."""
    grid = problem.grid
    _, pred = dijkstra(
        grid.graph, directed=True, indices=problem.start_cell, return_predecessors=True
    )
    cells = [problem.goal_cell]
    while cells[-1] != problem.start_cell:
        cells.append(int(pred[cells[-1]]))
    return np.array(cells[::-1], dtype=np.int64)


def _final(problem, candidates: list[np.ndarray], cfg: PlannerConfig) -> tuple[np.ndarray, dict]:
    """ESACO's final stage on these clear polylines: taut (box obstacles) or the paper's."""
    from core import smoothing

    grid = problem.grid
    if isinstance(problem.checker, BoxChecker):
        ws = problem.scenario.workspace
        path, info = smoothing.taut_final(
            candidates,
            problem.checker,
            grid.resolution,
            cfg.clearance_weight,
            bounds=(ws.min, ws.max),
            margin=FINAL_MARGIN,
        )
        return path, dict(final="taut", **info)
    return smoothing.smooth_path(candidates[0], problem.checker, grid.resolution), {
        "final": "paper"
    }


def _prepare(problem, graph: bool) -> float:
    """Per-scene work off the clock, as the colony's (`Grid.reachable`): the reachable set and,
    for the grid searches, the grid's sparse graph, for the visibility graph the boxes' edge
    pieces and nodes; the kernels loaded. Returns its seconds (`prepare_s` in the JSON)."""
    t = time.perf_counter()
    warm_up()
    problem.grid.reachable(problem.start_cell, compiled=True)
    if graph:
        problem.grid.graph  # noqa: B018 (a cached property: built once per grid)
    elif isinstance(problem.checker, BoxChecker):
        # The scene's edge pieces and their nodes (kept per boxes and workspace, like the grid)
        ws = problem.scenario.workspace
        edge_nodes(problem.checker.boxes, problem.checker.tol, (ws.min, ws.max))
    return time.perf_counter() - t


def _no_path(name, seed, t0):
    from core.planners import failure

    return failure(
        name,
        seed,
        "no path: the goal cannot be reached from the start on the grid",
        time.perf_counter() - t0,
    )


class AStarTautPlanner:
    """`astar-taut`: the grid's shortest path, pulled taut by ESACO's final stage."""

    name = "astar-taut"

    def solve(
        self,
        problem,
        seed: int,
        config: PlannerConfig | None = None,
        progress: Progress | None = None,
        cancel: Callable[[], bool] | None = None,
    ):
        from core.planners import finish

        cfg = config or problem.scenario.planner
        prep = _prepare(problem, graph=True)
        t0 = time.perf_counter()
        if not problem.grid.connected(problem.start_cell, problem.goal_cell):
            return _no_path(self.name, seed, t0)
        waypoints = problem.attach_ends(_grid_search(problem))
        path, info = _final(problem, [waypoints], cfg)
        runtime = time.perf_counter() - t0
        if progress is not None:
            progress(1, 1, path_length(path))
        info["prepare_s"] = round(prep, 6)
        return finish(
            problem,
            self.name,
            seed,
            waypoints,
            path,
            runtime,
            1,
            np.array([path_length(path)]),
            info,
        )


class LazyThetaPlanner:
    """`lazy-theta`: 3D Lazy Theta* on the grid; its path as found (no smoothing)."""

    name = "lazy-theta"

    def solve(
        self,
        problem,
        seed: int,
        config: PlannerConfig | None = None,
        progress: Progress | None = None,
        cancel: Callable[[], bool] | None = None,
    ):
        from core import smoothing
        from core.planners import failure, finish

        prep = _prepare(problem, graph=False)
        t0 = time.perf_counter()
        grid = problem.grid
        if not grid.connected(problem.start_cell, problem.goal_cell):
            return _no_path(self.name, seed, t0)
        if not isinstance(problem.checker, BoxChecker):
            return failure(
                self.name,
                seed,
                "lazy-theta needs box obstacles (its line of sight is the box test)",
                time.perf_counter() - t0,
            )
        parent = lazy_theta(
            grid.neighbors,
            np.ascontiguousarray(grid.step_length, np.float64),
            grid.coords,
            problem.start_cell,
            problem.goal_cell,
            np.ascontiguousarray(problem.checker.boxes, np.float64),
            float(problem.checker.tol),
        )
        cells = [problem.goal_cell]
        while cells[-1] != problem.start_cell:
            cells.append(int(parent[cells[-1]]))
        waypoints = problem.attach_ends(np.array(cells[::-1], dtype=np.int64))
        path = smoothing.densify(waypoints, grid.resolution / 4)
        runtime = time.perf_counter() - t0
        if progress is not None:
            progress(1, 1, path_length(path))
        return finish(
            problem,
            self.name,
            seed,
            waypoints,
            path,
            runtime,
            1,
            np.array([path_length(path)]),
            {"prepare_s": round(prep, 6)},
        )


class FastPlanner:
    """`esaco-fast`, the default planner: the visibility graph's corridor pulled taut (box
    obstacles), else A* + the paper's smoothing; with a budget, the ESACO colony after it."""

    name = "esaco-fast"

    def solve(
        self,
        problem,
        seed: int,
        config: PlannerConfig | None = None,
        progress: Progress | None = None,
        cancel: Callable[[], bool] | None = None,
    ):
        cfg = config or problem.scenario.planner
        if cfg.budget_s > 0:
            from core.planners import AntColonyPlanner

            colony = AntColonyPlanner("esaco")
            result = colony.solve(problem, seed, cfg, progress, cancel)
            return _renamed(result, self.name)
        return first_answer(problem, seed, cfg, self.name, progress)


def _length(c) -> float:
    return c.length if hasattr(c, "length") else path_length(c)


def _renamed(result, name: str):
    from dataclasses import replace

    return replace(result, algorithm=name)


def first_answer(problem, seed: int, cfg: PlannerConfig, name: str, progress=None):
    """The default's answer (`esaco-fast` without a budget; the anytime colony's first one)."""
    from core.planners import finish

    box = isinstance(problem.checker, BoxChecker)
    prep = _prepare(problem, graph=not box)
    t0 = time.perf_counter()
    grid = problem.grid
    if not grid.connected(problem.start_cell, problem.goal_cell):
        return _no_path(name, seed, t0)
    waypoints = None
    how = "visibility"
    if box:
        ws = problem.scenario.workspace
        bounds = (ws.min, ws.max)
        found = corridors(problem.start, problem.goal, problem.checker, bounds)
        candidates = []
        for pts, pieces in found:
            taut = pulled(problem.start, problem.goal, pieces, problem.checker, bounds)
            # (the local moves can stop in a longer sequence than the graph's: then the slide)
            ok = taut is not None and taut.length <= path_length(pts)
            candidates.append(taut if ok else pts)
        if found:
            waypoints = found[0][0]
            # the shortest first: taut_final keeps one per corridor and picks the shortest
            candidate = sorted(candidates, key=_length)
    if waypoints is None:
        how = "astar"  # (the grid's graph is built here when the scene has boxes: rare)
        waypoints = problem.attach_ends(_grid_search(problem))
        candidate = [waypoints]
    path, info = _final(problem, candidate, cfg)
    runtime = time.perf_counter() - t0
    if progress is not None:
        progress(1, 1, path_length(path))
    info.update(corridor_from=how, prepare_s=round(prep, 6))
    return finish(
        problem, name, seed, waypoints, path, runtime, 1, np.array([path_length(path)]), info
    )


_WARM = False


def warm_up() -> None:
    """Load this module's kernels and the final stage's (numba's disk cache) before any clock
    starts: a first run in a process costs what the next ones do."""
    global _WARM
    if _WARM:
        return
    _WARM = True
    from core import planners, smoothing

    planners.warm_up()  # the colony's, the taut stage's and the slab test's kernels
    boxes = np.array([[0.4, 0.4, 0.4, 0.6, 0.6, 0.6]])
    nodes = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [0.39, 0.39, 0.61]])
    visibility_search(nodes, np.zeros((3, 6)), boxes, 1e-9, 0, 1, 0.01)
    nb = np.array([[1, -1], [0, 2], [1, -1]], dtype=np.int32)
    lazy_theta(nb, np.ones(2), nodes[[0, 2, 1]], 0, 2, boxes, 1e-9)
    smoothing.densify(nodes, 0.5)
