"""Mesh obstacles: `[[obstacles]] mesh = "fixture.stl"` (STL, OBJ, PLY, read by trimesh) placed
by `position`, `rpy_deg` and `scale`, and the validity checker that knows them.

`MeshChecker` is the `BoxChecker` of the scene's boxes with its meshes added, behind the same
methods (points_free, segments_free, segment_free, path_free, first_collision, grown), so the
grid's cells and moves, the smoother's corner checks and the final exact check all ask one
checker. For a mesh, a point is free when it is outside the closed mesh and the sphere of the
clearance around it keeps more than the touch tolerance from the surface; a segment when its
first point is outside and the capsule it sweeps with the clearance keeps that distance from the
surface (python-fcl's distance query against the mesh's BVH): touching counts as a collision, as
for boxes. A segment that starts outside and never comes near the surface cannot enter a closed
mesh, which is why meshes must be closed (watertight).

The compiled fast paths that take plain boxes (`checker.boxes`: the colony's in-walk shortcuts,
the smoother's prune and tighten) see each mesh as its bounding box grown by the clearance: they
never cut through a mesh, only keep further from it than they need to; every result they give is
checked again by the exact methods.

Mesh coordinates are in the scenario's `units`, times `scale`.
"""

from __future__ import annotations

import errno
import hashlib
import math
import os
import stat
import warnings
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from core import geometry

EXTENSIONS = (".stl", ".obj", ".ply")
_R0 = 1e-9  # m, the radius of the sphere that stands for a point in fcl distance queries


class MeshError(ValueError):
    """A mesh file that cannot be an obstacle; the message is one line naming the file."""


@dataclass(frozen=True)
class MeshObstacle:
    """A closed mesh placed in the workspace: vertices' = R(rpy) (scale * v) + position (m)."""

    name: str
    file: str = field(compare=False)  # as the scenario writes it (relative to its folder)
    path: Path = field(compare=False)  # resolved against the scenario's folder
    position: tuple[float, float, float]
    rpy: tuple[float, float, float]  # rad
    scale: tuple[float, float, float]  # metres per mesh unit on each axis
    digest: str  # of the file's bytes (cache keys change when the file does)

    def mesh(self):
        """The placed mesh (a trimesh.Trimesh in the workspace frame, metres)."""
        return _placed(self.path, self.digest, self.position, self.rpy, self.scale)

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        b = self.mesh().bounds
        return b[0].copy(), b[1].copy()


# Bounds on a mesh file, checked before trimesh reads it (docs/limits.md). A binary STL of
# MAX_MESH_TRIANGLES is 25 MB; trimesh and fcl's BVH take about 1 kB a triangle at their peak.
MAX_MESH_BYTES = 32 * 1024**2  # one mesh file (an obstacle's or a link's)
MAX_MESH_TRIANGLES = 500_000  # one mesh file
MAX_SCENE_TRIANGLES = 1_000_000  # every mesh of a scenario: its obstacles' and its arm's links'
MIN_MESH_SIZE_M = 1e-6  # a placed mesh is at least this large on its largest axis

_SPECIAL = (
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def file_problem(p: Path, what: str, limit: int) -> str | None:
    """Why `p` cannot be read as a regular file of at most `limit` bytes (one phrase, without
    the file's name), or None: no such file, a symbolic link loop, a directory, a FIFO or a
    device (which would block or never end), too large."""
    try:
        st = os.stat(p)
    except FileNotFoundError:
        return "no such file" if not os.path.islink(p) else "a symbolic link to no file"
    except OSError as e:
        if e.errno == errno.ELOOP:
            return "is a symbolic link loop"
        return f"cannot be read: {e.strerror}"
    if stat.S_ISDIR(st.st_mode):
        return f"is a directory, not {what}"
    for test, kind in _SPECIAL:
        if test(st.st_mode):
            return f"is {kind}, not a regular file"
    if not stat.S_ISREG(st.st_mode):
        return "is not a regular file"
    if st.st_size > limit:
        return f"is {st.st_size:,} bytes, larger than {limit:,}, the most {what} may be"
    return None


def _stl_triangles(p: Path) -> int | None:
    """The triangle count a binary STL's header declares (None for ASCII STL or other files)."""
    if p.suffix.lower() != ".stl":
        return None
    with open(p, "rb") as f:
        head = f.read(84)
    if len(head) < 84:
        return None
    n = int.from_bytes(head[80:84], "little")
    return n if 84 + 50 * n == os.path.getsize(p) else None


def read_mesh(path: str | Path, solid: bool = True):
    """A mesh file read with trimesh after its bounds are checked (regular file, at most
    MAX_MESH_BYTES and MAX_MESH_TRIANGLES), with finite vertices (checked before trimesh's own
    processing, which would quietly drop the faces of a NaN vertex) and a surface of non-zero
    area. `solid`: its inside must be defined (an obstacle): watertight, consistently wound,
    enclosing a volume (trimesh's `is_volume`), one shell or shells whose bounds do not
    overlap (a nested or intersecting shell leaves the inside ambiguous). MeshError (one line
    naming the file) otherwise."""
    import trimesh

    p = Path(path)
    if p.suffix.lower() not in EXTENSIONS + (() if solid else (".dae",)):
        raise MeshError(f"{p}: not a mesh file (expected {', '.join(EXTENSIONS)})")
    why = file_problem(p, "a mesh file", MAX_MESH_BYTES)
    if why is not None:
        raise MeshError(f"{p}: {why}")
    n = _stl_triangles(p)
    if n is not None and n > MAX_MESH_TRIANGLES:
        raise MeshError(f"{p}: {n:,} triangles; at most {MAX_MESH_TRIANGLES:,} are supported")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            m = trimesh.load(p, force="mesh", process=False)
    except Exception as e:  # trimesh raises many kinds for a malformed file
        msg = " ".join(str(e).split())[:200]
        raise MeshError(f"{p}: cannot be read as a mesh ({type(e).__name__}: {msg})") from None
    if not isinstance(m, trimesh.Trimesh) or len(m.faces) == 0 or len(m.vertices) < 3:
        raise MeshError(f"{p}: the mesh is empty (no triangles)")
    if len(m.faces) > MAX_MESH_TRIANGLES:
        raise MeshError(
            f"{p}: {len(m.faces):,} triangles; at most {MAX_MESH_TRIANGLES:,} are supported"
        )
    v = np.asarray(m.vertices, dtype=np.float64)
    if not np.all(np.isfinite(v)):
        raise MeshError(f"{p}: the mesh has a vertex that is not finite")
    if np.max(np.abs(v)) > 1e12:
        raise MeshError(f"{p}: the mesh has a vertex beyond 1e12 (in its own units)")
    f = np.asarray(m.faces)
    if f.min() < 0 or f.max() >= len(v):
        raise MeshError(f"{p}: a triangle names a vertex the mesh does not have")
    m.process()
    if not m.area > 0:
        raise MeshError(f"{p}: the mesh is degenerate (its triangles have no area)")
    if solid:
        if not m.is_watertight:
            raise MeshError(
                f"{p}: the mesh is not closed (watertight): its inside is not defined, so it "
                "cannot be an obstacle"
            )
        if not m.is_volume:
            raise MeshError(
                f"{p}: the mesh does not enclose a volume (its triangles are not wound "
                "consistently): its inside is not defined, so it cannot be an obstacle"
            )
        if m.body_count > 1 and _shells_overlap(m):
            raise MeshError(
                f"{p}: the mesh has shells whose bounds overlap (nested or intersecting "
                "shells): its inside cannot be told, so it cannot be an obstacle"
            )
    return m


def _shells_overlap(m) -> bool:
    """Whether two of a mesh's shells (connected parts) have overlapping bounds."""
    parts = m.split(only_watertight=False)
    b = [p.bounds for p in parts]
    for i in range(len(b)):
        for j in range(i):
            if np.all(b[i][0] <= b[j][1]) and np.all(b[j][0] <= b[i][1]):
                return True
    return False


def load_mesh(path: str | Path):
    """An obstacle's mesh file (`read_mesh` with `solid`), kept in memory by path, modification
    time and size (twenty obstacles on one file read it once). Not to be modified."""
    p = Path(path)
    try:
        st = os.stat(p)
    except OSError:
        return read_mesh(p, solid=True)  # the one-line message of what is wrong
    return _load_mesh_at(p, st.st_mtime_ns, st.st_size)


@lru_cache(maxsize=16)
def _load_mesh_at(p: Path, _mtime_ns: int, _size: int):
    return read_mesh(p, solid=True)


def digest(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


@lru_cache(maxsize=32)
def _placed(path: Path, _digest: str, position, rpy, scale):
    from scipy.spatial.transform import Rotation

    m = load_mesh(path).copy()
    R = Rotation.from_euler("xyz", rpy).as_matrix()
    v = (np.asarray(m.vertices) * np.asarray(scale)) @ R.T + np.asarray(position)
    m.vertices = v
    if m.volume < 0:  # a mirroring scale turns the faces inside out
        m.invert()
    return m


def _bvh(vertices: np.ndarray, faces: np.ndarray):
    """An fcl.BVHModel (ValueError for vertices that are not finite: fcl would answer finite,
    wrong distances for them)."""
    import fcl

    if not np.all(np.isfinite(vertices)):
        raise ValueError("a mesh vertex is not finite")

    b = fcl.BVHModel()
    b.beginModel(len(vertices), len(faces))
    b.addSubModel(np.asarray(vertices, np.float64), np.asarray(faces, np.int64))
    b.endModel()
    return b


def fcl_obstacles(meshes, offset=(0.0, 0.0, 0.0)) -> list:
    """The meshes as (name, fcl.BVHModel, pose, (lo, hi)) obstacles, moved by `offset` (for the
    arm's base frame: the workspace origin in the base); (lo, hi) are the mesh's bounds in its
    own frame (core.arm.urdf.UrdfCollision's stand-ins)."""
    out = []
    for mo in meshes:
        m = mo.mesh()
        T = np.eye(4)
        T[:3, 3] = offset
        v = np.asarray(m.vertices, np.float64)
        out.append((mo.name, _bvh(v, m.faces), T, (v.min(axis=0), v.max(axis=0))))
    return out


def _along_z(d: np.ndarray) -> np.ndarray:
    """A rotation whose z axis is the unit vector d."""
    z0, z1, z2 = d / math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    # x = a x z with a = e_x or e_y, written out (numpy.cross is slow on 3-vectors)
    x = (0.0, -z2, z1) if abs(z0) < 0.9 else (z2, 0.0, -z0)
    n = math.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2])
    x0, x1, x2 = x[0] / n, x[1] / n, x[2] / n
    y = (z1 * x2 - z2 * x1, z2 * x0 - z0 * x2, z0 * x1 - z1 * x0)
    return np.array([[x0, y[0], z0], [x1, y[1], z1], [x2, y[2], z2]])


@dataclass(frozen=True, eq=False)
class MeshChecker:
    """The scene's boxes (a BoxChecker) and its meshes, inflated by `clearance`."""

    base: object  # core.collision.BoxChecker of the boxes
    meshes: tuple[MeshObstacle, ...]
    clearance: float

    def __post_init__(self) -> None:
        import fcl

        objs = []
        for mo in self.meshes:
            m = mo.mesh()
            objs.append((mo.name, m, fcl.CollisionObject(_bvh(m.vertices, m.faces))))
        object.__setattr__(self, "_objs", objs)
        object.__setattr__(self, "_memo", [{} for _ in objs])  # point bytes -> surface distance
        lo = [m.bounds[0] - self.clearance for _, m, _ in objs]
        hi = [m.bounds[1] + self.clearance for _, m, _ in objs]
        object.__setattr__(self, "_lo", np.array(lo).reshape(-1, 3))
        object.__setattr__(self, "_hi", np.array(hi).reshape(-1, 3))

    @classmethod
    def for_scenario(cls, scenario, extra_margin: float = 0.0):
        from core.collision import BoxChecker

        return cls(
            BoxChecker.for_scenario(scenario, extra_margin),
            tuple(scenario.meshes),
            scenario.workspace.clearance + extra_margin,
        )

    # -- the fast path's view: boxes ----------------------------------------------------------

    @property
    def tol(self) -> float:
        return self.base.tol

    @property
    def boxes(self) -> np.ndarray:
        """The boxes, then each mesh's bounding box grown by the clearance (conservative)."""
        return np.vstack([self.base.boxes.reshape(-1, 6), np.hstack([self._lo, self._hi])])

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.base.names) + tuple(mo.name for mo in self.meshes)

    def grown(self, margin: float) -> MeshChecker:
        return MeshChecker(self.base.grown(margin), self.meshes, self.clearance + margin)

    def with_boxes(self, boxes: np.ndarray, names: tuple[str, ...]) -> MeshChecker:
        """The same meshes with another set of boxes (core.arm.mask adds the tool's)."""
        from core.collision import BoxChecker

        return MeshChecker(BoxChecker(boxes, names, self.tol), self.meshes, self.clearance)

    # -- exact queries ------------------------------------------------------------------------

    def _near(self, lo: np.ndarray, hi: np.ndarray, k: int) -> np.ndarray:
        """Which of the AABBs [lo, hi] (N, 3) overlap mesh k's grown bounding box."""
        t = self.tol
        return np.all((hi >= self._lo[k] - t) & (lo <= self._hi[k] + t), axis=1)

    def _surface_distance(self, k: int, points: np.ndarray) -> np.ndarray:
        """Distance from each point to mesh k's surface (python-fcl, a point as a sphere of
        radius zero), negative for points inside the closed mesh (trimesh's ray test)."""
        import fcl

        _, m, obj = self._objs[k]
        memo = self._memo[k]
        keys = [p.tobytes() for p in points]
        todo = [i for i, key in enumerate(keys) if key not in memo]
        if todo:
            pts = points[todo]
            d = np.empty(len(pts))
            for i, p in enumerate(pts):
                s = fcl.CollisionObject(fcl.Sphere(_R0), fcl.Transform(p))
                d[i] = self._distance(s, obj) + _R0
            inside = m.contains(pts)
            d[inside] = -np.abs(d[inside]) - 1e-300
            if len(memo) > 500_000:  # the grid's cells are asked many times; bound the memory
                memo.clear()
            memo.update(zip((keys[i] for i in todo), d.tolist()))
        return np.array([memo[key] for key in keys])

    @staticmethod
    def _distance(a, b) -> float:
        """fcl's distance between two objects (<= 0 when they overlap)."""
        import fcl

        return float(fcl.distance(a, b, fcl.DistanceRequest(), fcl.DistanceResult()))

    def points_free(self, points: np.ndarray) -> np.ndarray:
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        free = self.base.points_free(pts)
        for k in range(len(self._objs)):
            test = free & self._near(pts, pts, k)
            if test.any():
                free[test] = self._surface_distance(k, pts[test]) > self.clearance + self.tol
        return free

    def _capsules_free(self, k: int, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Exact test of each segment against mesh k: its first point outside, and the capsule
        it sweeps with the clearance farther than the touch tolerance from the surface. Written
        so most segments are decided from their ends' distances: the distance to the surface
        changes by at most the distance moved, so a segment of length L whose ends are both
        outside and farther than clearance + tol + L/2 from the surface is clear; only the
        others need the capsule query."""
        import fcl

        _, _, obj = self._objs[k]
        ends, inv = np.unique(np.vstack([p, q]), axis=0, return_inverse=True)
        d = self._surface_distance(k, ends)
        dp, dq = d[inv[: len(p)]], d[inv[len(p) :]]
        half = 0.5 * np.linalg.norm(q - p, axis=1)
        free = (dp > 0) & (dq > 0) & (np.minimum(dp, dq) > self.clearance + self.tol + half)
        r = max(self.clearance, 1e-12)
        for i in np.nonzero(~free & (dp > 0))[0]:
            dvec = q[i] - p[i]
            n = float(np.linalg.norm(dvec))
            if n < 1e-12:
                geom, R = fcl.Sphere(r), np.eye(3)
            else:
                geom, R = fcl.Capsule(r, n), _along_z(dvec)
            s = fcl.CollisionObject(geom, fcl.Transform(R, (p[i] + q[i]) / 2))
            free[i] = self._distance(s, obj) > self.tol
        return free

    def segments_free(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        p = np.asarray(p, dtype=np.float64).reshape(-1, 3)
        q = np.asarray(q, dtype=np.float64).reshape(-1, 3)
        free = np.asarray(self.base.segments_free(p, q), dtype=bool).copy()
        lo, hi = np.minimum(p, q), np.maximum(p, q)
        for k in range(len(self._objs)):
            test = free & self._near(lo, hi, k)
            if test.any():
                free[test] = self._capsules_free(k, p[test], q[test])
        return free

    def segment_free(self, p, q) -> bool:
        return bool(self.segments_free(np.asarray(p)[None, :], np.asarray(q)[None, :])[0])

    def path_free(self, points: np.ndarray) -> bool:
        pts = np.asarray(points, dtype=np.float64)
        if len(pts) == 1:
            return bool(self.points_free(pts)[0])
        return bool(np.all(self.segments_free(pts[:-1], pts[1:])))

    def first_collision(self, points: np.ndarray) -> tuple[int, str] | None:
        pts = np.asarray(points, dtype=np.float64)
        if pts.shape[0] < 2:
            return None
        hit = self.base.first_collision(pts)
        n_box = hit[0] if hit is not None else len(pts) - 1
        for i in range(n_box):  # the first segment that touches a mesh before the first box hit
            for k, (name, _, _) in enumerate(self._objs):
                lo, hi = np.minimum(pts[i], pts[i + 1]), np.maximum(pts[i], pts[i + 1])
                if (
                    self._near(lo[None], hi[None], k)[0]
                    and not self._capsules_free(k, pts[i : i + 1], pts[i + 1 : i + 2])[0]
                ):
                    return i, name
        return hit


def relocated(meshes, folder: str | Path) -> tuple[MeshObstacle, ...]:
    """The meshes with each `file` written relative to `folder` (where a scenario is being saved),
    so the saved file still finds them."""
    import dataclasses
    import os

    out = []
    for mo in meshes:
        rel = os.path.relpath(Path(mo.path).resolve(), Path(folder).resolve())
        out.append(dataclasses.replace(mo, file=Path(rel).as_posix()))
    return tuple(out)


def checker_for(scenario, extra_margin: float = 0.0):
    """The scene's validity checker: a BoxChecker, or a MeshChecker when it has meshes."""
    from core.collision import BoxChecker

    if getattr(scenario, "meshes", ()):
        return MeshChecker.for_scenario(scenario, extra_margin)
    return BoxChecker.for_scenario(scenario, extra_margin)


def obstacle_from_table(table: dict, name: str, source, per_m: float) -> MeshObstacle:
    """A MeshObstacle from the already type-checked keys of an [[obstacles]] table (mesh,
    position in file units, rpy_deg, scale); MeshError names the file."""
    file = table["mesh"]
    p = Path(file)
    if not p.is_absolute() and source is not None:
        p = Path(source).parent / p
    m = load_mesh(p)
    sc = table.get("scale", 1.0)
    scale = (sc, sc, sc) if isinstance(sc, (int, float)) else tuple(sc)
    pos = table["position"]
    rpy = table.get("rpy_deg", (0.0, 0.0, 0.0))
    # The placed mesh within the coordinate bound (whatever its turn: the ball around the
    # position of its farthest scaled vertex) and not vanishingly small.
    from core.scenario import MAX_COORD_M

    # (in Python floats: an astronomic scale gives inf, not numpy's overflow warning)
    far = float(np.max(np.abs(m.vertices))) * max(abs(float(x)) for x in scale) * math.sqrt(3)
    reach = far / per_m + max(abs(float(x)) for x in pos) * math.sqrt(3) / per_m
    if not math.isfinite(reach) or reach > MAX_COORD_M:
        raise MeshError(
            f"{p}: scaled by {_g(scale)} it reaches {reach:.3g} m from the origin, beyond the "
            f"±{MAX_COORD_M:g} m coordinate bound"
        )
    size = max(float(e) * abs(float(x)) for e, x in zip(m.extents, scale)) / per_m
    if not size >= MIN_MESH_SIZE_M:
        raise MeshError(
            f"{p}: scaled by {_g(scale)} it is {size:.3g} m across, below {MIN_MESH_SIZE_M:g} m"
        )
    return MeshObstacle(
        name=name,
        file=file,
        path=p,
        position=tuple(float(v) / per_m for v in pos),  # type: ignore[arg-type]
        rpy=tuple(math.radians(float(a)) for a in rpy),  # type: ignore[arg-type]
        scale=tuple(float(s) / per_m for s in scale),  # type: ignore[arg-type]
        digest=digest(p),
    )


def _g(scale) -> str:
    return (
        f"{scale[0]:g}" if len(set(scale)) == 1 else "[" + ", ".join(f"{v:g}" for v in scale) + "]"
    )


def triangles(meshes) -> int:
    """The triangles of a scenario's mesh obstacles (for MAX_SCENE_TRIANGLES)."""
    return sum(len(load_mesh(mo.path).faces) for mo in meshes)


def inside_or_within(mo: MeshObstacle, point, clearance: float) -> str | None:
    """'inside' / 'within the clearance of' when the point is so for this mesh, else None."""
    m = mo.mesh()
    pt = np.asarray(point, dtype=np.float64)[None, :]
    if m.contains(pt)[0]:
        return "inside"
    lo, hi = mo.bounds
    if np.any(pt[0] < lo - clearance - geometry.TOUCH_TOL) or np.any(pt[0] > hi + clearance):
        return None
    checker = MeshChecker(_NoBoxes(), (mo,), clearance)
    return None if checker.points_free(pt)[0] else "within the clearance of"


class _NoBoxes:
    """A box checker with no boxes (for questions about meshes alone)."""

    tol = geometry.TOUCH_TOL
    boxes = np.zeros((0, 6))
    names: tuple[str, ...] = ()

    def points_free(self, points):
        return np.ones(len(points), dtype=bool)

    def segments_free(self, p, q):
        return np.ones(len(p), dtype=bool)

    def first_collision(self, points):
        return None
