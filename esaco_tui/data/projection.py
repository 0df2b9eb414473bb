"""Orthographic projections of the cell onto character cells: top (XY) and sides (XZ, YZ).

Plain data: `project` returns rows of (character, style) pairs that a widget paints. A cell shows
an obstacle when the box covers the cell's centre on the two projected axes (every box is shown
whatever its depth: a projection, not a slice); the path is drawn on top, then start and goal.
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
        )

    def key(self) -> tuple:
        """Equal keys draw the same picture."""
        path = None if self.path is None else (self.path.shape, self.path.tobytes())
        return (self.lo, self.hi, self.boxes, self.start, self.goal, path)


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
    if scene.path is not None and len(scene.path) > 1:
        pts = _dense(scene.path[:, [a, b]], min(du, dv) / 2)
        for u, v in pts:
            grid[row(v)][col(u)] = Cell("•", PATH)
    for p, ch, style in ((scene.start, "S", START), (scene.goal, "G", GOAL)):
        grid[row(p[b])][col(p[a])] = Cell(ch, style)
    return grid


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
