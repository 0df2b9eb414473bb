"""The collision checker passed to every planner (OMPL-style: injected, not reached for).

`BoxChecker` tests the gripper point and straight segments against the obstacles inflated by the
workspace clearance, exactly (slab test), with the touch convention of `core.geometry`.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np

from core import geometry
from core.scenario import Scenario


def touching(points, boxes, tol: float = geometry.TOUCH_TOL) -> np.ndarray:
    """(P,) index of the first box each point touches, -1 for none: the closed box grown by `tol`
    (the touch convention of core.geometry). The one rule for a point: the grid's free cells and
    the scenario's start and goal validation both use it."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 6)
    out = np.full(pts.shape[0], -1, dtype=np.int64)
    for i in range(b.shape[0] - 1, -1, -1):  # the last write wins: the first box touched
        inside = np.all((pts >= b[i, :3] - tol) & (pts <= b[i, 3:] + tol), axis=1)
        out[inside] = i
    return out


@dataclass(frozen=True, eq=False)
class BoxChecker:
    boxes: np.ndarray  # (B, 6) inflated boxes, metres
    names: tuple[str, ...] = ()
    tol: float = geometry.TOUCH_TOL

    @classmethod
    def for_scenario(cls, scenario: Scenario, extra_margin: float = 0.0) -> BoxChecker:
        m = scenario.workspace.clearance + extra_margin
        pairs = [b.inflated(m) for b in scenario.obstacles]
        return cls(geometry.boxes_array(pairs), tuple(b.name for b in scenario.obstacles))

    def grown(self, margin: float) -> BoxChecker:
        """The same obstacles grown by a further margin (metres)."""
        b = self.boxes.copy()
        b[:, :3] -= margin
        b[:, 3:] += margin
        return BoxChecker(b, self.names, self.tol)

    def points_free(self, points: np.ndarray) -> np.ndarray:
        return touching(points, self.boxes, self.tol) < 0

    def segments_free(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        return geometry.segments_free_np(
            np.asarray(p, float), np.asarray(q, float), self.boxes, self.tol
        )

    def segment_free(self, p, q) -> bool:
        from core.geometry_jit import segment_free  # compiled: one segment in a microsecond

        return bool(
            segment_free(np.asarray(p, np.float64), np.asarray(q, np.float64), self.boxes, self.tol)
        )

    def path_free(self, points: np.ndarray) -> bool:
        return not geometry.path_collides(points, self.boxes, self.tol)

    def first_collision(self, points: np.ndarray) -> tuple[int, str] | None:
        """(segment index, obstacle name) of the first touching segment, or None."""
        pts = np.asarray(points, dtype=np.float64)
        if pts.shape[0] < 2:
            return None
        compiled = sys.modules.get("core.geometry_jit")
        if compiled is not None and compiled.polyline_free(
            np.ascontiguousarray(pts), np.ascontiguousarray(self.boxes, np.float64), self.tol
        ):
            # Where the kernels are loaded already (a planning process; never `esaco check`):
            # the same slab test compiled, a dense path's thousand segments in microseconds.
            return None
        ok = self.segments_free(pts[:-1], pts[1:])
        if ok.all():
            return None
        i = int(np.argmin(ok))
        for b, box in enumerate(self.boxes):
            if not geometry.segments_free_np(
                pts[i : i + 1], pts[i + 1 : i + 2], box[None, :], self.tol
            )[0]:
                return i, self.names[b] if b < len(self.names) else f"box {b}"
        return i, "?"
