"""Orthographic projections of the cell onto character cells: top (XY) and sides (XZ, YZ).

Plain data: `project` returns rows of (character, style) pairs that a widget paints. A cell shows
an obstacle when the box covers the cell's centre on the two projected axes (every box is shown
whatever its depth: a projection, not a slice); a mesh obstacle shows in the cells whose centre
one of its projected triangles covers (its occupied cells, so a ring shows its hole); the path is
drawn on top, then start and goal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

VIEWS = {"xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}
TITLES = {"xy": "top XY", "xz": "side XZ", "yz": "side YZ"}

EMPTY, OBSTACLE, LABEL, PATH, START, GOAL = "empty", "obstacle", "label", "path", "start", "goal"


@dataclass(frozen=True)
class Cell:
    char: str
    style: str
    index: int = -1  # obstacle index for OBSTACLE/LABEL cells


@dataclass(frozen=True)
class Scene:
    """What is drawn, in metres: workspace bounds, named boxes, start, goal, optional path."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    boxes: tuple[tuple[str, tuple[float, ...], tuple[float, ...]], ...]
    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    path: np.ndarray | None = None
    # mesh obstacles: (name, vertices (V, 3) m in the workspace frame, faces (F, 3))
    meshes: tuple[tuple[str, np.ndarray, np.ndarray], ...] = ()

    @classmethod
    def of(cls, scenario, path: np.ndarray | None = None) -> Scene:
        ws = scenario.workspace
        return cls(
            ws.min,
            ws.max,
            tuple((b.name, b.min, b.max) for b in scenario.obstacles),
            scenario.start.position,
            scenario.goal.position,
            None if path is None or len(path) == 0 else np.asarray(path, dtype=float),
            tuple(_placed_mesh(m) for m in getattr(scenario, "meshes", ())),
        )

    def key(self) -> tuple:
        """Equal keys draw the same picture."""
        path = None if self.path is None else (self.path.shape, self.path.tobytes())
        meshes = tuple((n, v.tobytes(), f.tobytes()) for n, v, f in self.meshes)
        return (self.lo, self.hi, self.boxes, self.start, self.goal, path, meshes)


def _placed_mesh(mo) -> tuple[str, np.ndarray, np.ndarray]:
    m = mo.mesh()  # core.mesh: placed in the workspace frame (loaded once per file)
    return mo.name, np.asarray(m.vertices, dtype=float), np.asarray(m.faces, dtype=np.int64)


def project(scene: Scene, view: str, width: int, height: int) -> list[list[Cell]]:
    """The scene seen along the third axis, `width` x `height` cells; row 0 is the top."""
    a, b = VIEWS[view]
    width, height = max(1, width), max(1, height)
    lo_u, hi_u = scene.lo[a], scene.hi[a]
    lo_v, hi_v = scene.lo[b], scene.hi[b]
    du = (hi_u - lo_u) / width
    dv = (hi_v - lo_v) / height
    grid = [
        [Cell("·" if c % 4 == 0 and r % 2 == 0 else " ", EMPTY) for c in range(width)]
        for r in range(height)
    ]
    us = lo_u + (np.arange(width) + 0.5) * du
    vs = hi_v - (np.arange(height) + 0.5) * dv

    def col(u: float) -> int:
        return int(min(width - 1, max(0, (u - lo_u) / du + 1e-9)))

    def row(v: float) -> int:
        return int(min(height - 1, max(0, (hi_v - v) / dv + 1e-9)))

    for k, (name, bmin, bmax) in enumerate(scene.boxes):
        cols = np.nonzero((us >= bmin[a]) & (us <= bmax[a]))[0]
        rows = np.nonzero((vs >= bmin[b]) & (vs <= bmax[b]))[0]
        if len(cols) == 0:  # thinner than a cell: still show it
            cols = np.array([col((bmin[a] + bmax[a]) / 2)])
        if len(rows) == 0:
            rows = np.array([row((bmin[b] + bmax[b]) / 2)])
        for r in rows:
            for c in cols:
                grid[r][c] = Cell("▒", OBSTACLE, k)
        # the name, centred, when it fits inside the box's cells
        r = int(rows[len(rows) // 2])
        if len(name) <= len(cols):
            c0 = int(cols[0]) + (len(cols) - len(name)) // 2
            for i, ch in enumerate(name):
                grid[r][c0 + i] = Cell(ch, LABEL, k)
    for k, (name, verts, faces) in enumerate(scene.meshes, start=len(scene.boxes)):
        occupied = _covered(verts[:, [a, b]], faces, us, vs)
        for u, v in verts[:, [a, b]]:  # a mesh thinner than a cell still shows
            occupied[row(v), col(u)] = True
        rows, cols = np.nonzero(occupied)
        for r, c in zip(rows, cols):
            grid[r][c] = Cell("▓", OBSTACLE, k)
        run = _longest_run(occupied)  # the name goes on the mesh, never into a hole
        if run is not None and run[2] - run[1] >= len(name):
            r, c_lo, c_hi = run
            c0 = c_lo + (c_hi - c_lo - len(name)) // 2
            for i, ch in enumerate(name):
                grid[r][c0 + i] = Cell(ch, LABEL, k)
    if scene.path is not None and len(scene.path) > 1:
        pts = _dense(scene.path[:, [a, b]], min(du, dv) / 2)
        for u, v in pts:
            grid[row(v)][col(u)] = Cell("•", PATH)
    for p, ch, style in ((scene.start, "S", START), (scene.goal, "G", GOAL)):
        grid[row(p[b])][col(p[a])] = Cell(ch, style)
    return grid


def _longest_run(occupied: np.ndarray) -> tuple[int, int, int] | None:
    """(row, first col, end col) of the longest run of occupied cells in a row, middle rows first
    among equals; None when nothing is occupied."""
    best, mid = None, occupied.shape[0] / 2
    for r in np.argsort(np.abs(np.arange(occupied.shape[0]) - mid), kind="stable"):
        padded = np.r_[False, occupied[r], False].astype(np.int8)
        edges = np.flatnonzero(np.diff(padded))
        for c0, c1 in zip(edges[::2], edges[1::2]):
            if best is None or c1 - c0 > best[2] - best[1]:
                best = (int(r), int(c0), int(c1))
    return best


def _covered(uv: np.ndarray, faces: np.ndarray, us: np.ndarray, vs: np.ndarray) -> np.ndarray:
    """(len(vs), len(us)) bool: the cell centres that a projected triangle covers (edges included).

    Written here rather than with a polygon library: a few numpy lines per triangle over only the
    centres inside its bounding box, and the app stays free of matplotlib at start-up."""
    out = np.zeros((len(vs), len(us)), dtype=bool)
    for f in faces:
        p0, p1, p2 = uv[f[0]], uv[f[1]], uv[f[2]]
        lo, hi = np.minimum(np.minimum(p0, p1), p2), np.maximum(np.maximum(p0, p1), p2)
        ci = np.nonzero((us >= lo[0]) & (us <= hi[0]))[0]
        ri = np.nonzero((vs >= lo[1]) & (vs <= hi[1]))[0]
        if len(ci) == 0 or len(ri) == 0:
            continue
        e1, e2 = p1 - p0, p2 - p0
        det = e1[0] * e2[1] - e1[1] * e2[0]
        if abs(det) < 1e-18:  # seen edge-on: its vertices and edges are marked by the caller
            continue
        du = us[ci][None, :] - p0[0]
        dv = vs[ri][:, None] - p0[1]
        s = (du * e2[1] - dv * e2[0]) / det
        t = (dv * e1[0] - du * e1[1]) / det
        inside = (s >= -1e-9) & (t >= -1e-9) & (s + t <= 1 + 1e-9)
        out[np.ix_(ri, ci)] |= inside
    return out


def _dense(pts: np.ndarray, step: float) -> np.ndarray:
    out = [pts[:1]]
    for p, q in zip(pts[:-1], pts[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(q - p) / max(step, 1e-12))))
        t = np.linspace(0, 1, n + 1)[1:, None]
        out.append(p + t * (q - p))
    return np.vstack(out)


def to_text(cells: list[list[Cell]]) -> str:
    """The projection as plain text (tests and debugging)."""
    return "\n".join("".join(c.char for c in r) for r in cells)
