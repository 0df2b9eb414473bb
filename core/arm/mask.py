"""The cells the planner may use once it knows the arm (`allowed_k`; Eqs. 7-8; docs/algorithm.md).

A grid cell is allowed when the gripper can take it: inside the working radius R_max (distance
of the TCP from the base origin), an IK solution within the joint ranges exists (the branch
nearest the preset's home pose, the one the trajectory will use), and the whole arm in that pose
misses every obstacle, its links' envelopes grown by half a space diagonal of the grid. The parts
rigidly fixed to the gripper (body, flange, wrist housing) are also kept clear, exactly along any
move, by the tool's configuration-space boxes that `arm_checker` adds to the planner's obstacles. The gripper's orientation at a cell is the start-to-goal slerp at the
cell's relative position, d(S, c) / (d(S, c) + d(c, G)) (exact when both ends share their
orientation, as in the paper's scenes).

Computed once per scenario geometry and preset: kept in the process and on disk under
`$ESACO_CACHE` (default `.esaco-cache/` in the current folder), keyed by core.cache from
everything it is computed from (the clearance among them: it decides which cells are free).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from core import cache
from core.arm import kinematics
from core.scenario import grid_shape

ORIENTATION_WINDOW = 0.15  # see tool_boxes
MASK_VERSION = 6  # bump when the meaning of the mask changes (6: every arm, URDF IK by ik_batch)


@dataclass(frozen=True, eq=False)
class ArmMask:
    allowed: np.ndarray  # (N,) bool over the grid's cells
    reason: np.ndarray  # (N,) int8: 0 allowed, else a key of REASONS
    seconds: float  # time it took to compute (0 if loaded)
    from_disk: bool


REASONS = {
    1: "beyond the working radius",
    2: "no joint solution within the ranges",
    3: "the arm collides",
    4: "the gripper point is not free",
}

_MEMORY = cache.Memo(8)


def cache_dir() -> Path:
    return cache.cache_dir()


def _key(scene, coords: np.ndarray, free: np.ndarray) -> str:
    """Everything the mask is computed from: the scene's geometry with the arm (core.cache), the
    lattice and its free cells."""
    inputs = cache.scene_inputs(scene.scenario, scene.arm)
    return cache.key("arm-mask", MASK_VERSION, inputs, coords, free)


def cell_orientations(scenario, coords: np.ndarray):
    s = np.asarray(scenario.start.position)
    g = np.asarray(scenario.goal.position)
    ds = np.linalg.norm(coords - s, axis=1)
    dg = np.linalg.norm(coords - g, axis=1)
    frac = ds / np.maximum(ds + dg, 1e-12)
    return kinematics.orientations(
        scenario.start.orientation_rpy, scenario.goal.orientation_rpy, frac
    )


MASK_CHUNK = 16384  # cells solved at once: bounds the mask's memory (docs/limits.md)


def compute(scene, coords: np.ndarray, candidates: np.ndarray) -> np.ndarray:
    """Reason codes (see REASONS) for the cells `candidates` (indices into coords)."""
    reason = np.full(len(coords), 4, np.int8)
    # The links are grown by half the longest move (a space diagonal), so that they stay clear
    # between two allowed cells too (the parts fixed to the tool are the tool boxes' business).
    margin = scene.workspace.resolution * np.sqrt(3) / 2
    col = scene.arm.collision(scene, margin=margin)
    for i in range(0, len(candidates), MASK_CHUNK):
        chunk = candidates[i : i + MASK_CHUNK]
        reason[chunk] = _reasons(scene, col, coords[chunk])
    return reason


def _reasons(scene, col, cells: np.ndarray) -> np.ndarray:
    arm = scene.arm
    out = np.zeros(len(cells), np.int8)
    pts = scene.to_base(cells)
    rots = cell_orientations(scene.scenario, cells).as_matrix()
    far = np.linalg.norm(pts, axis=1) > arm.working_radius
    q, ok = arm.ik_batch(rots, pts, np.asarray(arm.home))
    hit = col.hits(q, ok & ~far)
    for k in range(len(cells)):
        if far[k]:
            out[k] = 1
        elif not ok[k]:
            out[k] = 2
        elif hit[k]:
            out[k] = 3
    return out


def arm_mask(scene, coords: np.ndarray, free: np.ndarray) -> ArmMask:
    """The allowed cells of a grid with lattice `coords` (N, 3) whose free cells are `free`."""
    key = _key(scene, coords, free)
    if key in _MEMORY:
        return _MEMORY.get(key)
    path = cache_dir() / f"{key}.npy"
    reason = None
    if path.is_file():
        try:
            reason = np.load(path)
            if reason.shape != (len(coords),):
                reason = None
        except (OSError, ValueError):
            reason = None
    if reason is not None:
        m = ArmMask(reason == 0, reason, 0.0, True)
    else:
        t0 = time.perf_counter()
        reason = compute(scene, coords, np.nonzero(free)[0])
        m = ArmMask(reason == 0, reason, time.perf_counter() - t0, False)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(f".{os.getpid()}.tmp")
            with open(tmp, "wb") as f:
                np.save(f, reason)
            os.replace(tmp, path)
        except OSError:
            pass  # a read-only folder: the in-process cache still works
    return _MEMORY.put(key, m)


def grid_mask(scene, checker) -> tuple[np.ndarray | None, float]:
    """(allowed mask over the scene's grid lattice, seconds spent); (None, 0) without an arm."""
    if scene.arm is None:
        return None, 0.0
    ws = scene.workspace
    lo = np.asarray(ws.min)
    shape = grid_shape(ws.min, ws.max, ws.resolution)
    ii, jj, kk = np.meshgrid(*(np.arange(n) for n in shape), indexing="ij")
    coords = lo + ws.resolution * np.stack([ii.ravel(), jj.ravel(), kk.ravel()], axis=1)
    m = arm_mask(scene, coords, checker.points_free(coords))
    return m.allowed, m.seconds


def tool_boxes(scene, samples: int = 5) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Configuration-space boxes of the tool: where the gripper point must not go so that the
    parts rigidly fixed to it (`Arm.tool_bodies`: the gripper body, flange, wrist housing of the
    paper's arm; the last joint's elements and the gripper body of a URDF arm) miss an obstacle.

    For a tool that only translates, the set of TCP positions where a body hits box B is the
    Minkowski sum of B and the body reflected through the TCP; its axis-aligned hull is B grown
    by the body's extent relative to the TCP. Taken over `samples` orientations of the
    start-to-goal slerp (exact for the paper's scenes, where both ends point down), then inflated
    by the workspace clearance like every obstacle. Workspace frame, metres.
    """
    scenario = scene.scenario
    bodies = scene.arm.tool_bodies()
    c = scenario.workspace.clearance
    s_pos = np.asarray(scenario.start.position)
    g_pos = np.asarray(scenario.goal.position)
    out = []
    for b in scenario.obstacles:
        # The orientations the gripper may have near this box: the slerp around the box's
        # relative position between start and goal (all of them are the same when both ends
        # share their orientation, as in the paper's scenes).
        centre = (np.asarray(b.min) + np.asarray(b.max)) / 2
        ds, dg = np.linalg.norm(centre - s_pos), np.linalg.norm(centre - g_pos)
        f = ds / max(ds + dg, 1e-12)
        fr = np.linspace(
            max(0.0, f - ORIENTATION_WINDOW), min(1.0, f + ORIENTATION_WINDOW), samples
        )
        if scenario.start.orientation_rpy == scenario.goal.orientation_rpy:
            # One orientation all along: its matrix without scipy.spatial (kinematics.rpy_matrix;
            # bit for bit what the slerp gives for the default downward gripper).
            rots = kinematics.rpy_matrix(scenario.start.orientation_rpy)[None].repeat(samples, 0)
        else:
            rots = kinematics.orientations(
                scenario.start.orientation_rpy, scenario.goal.orientation_rpy, fr
            ).as_matrix()
        for name, corners in bodies.items():
            world = np.einsum("kij,nj->kni", rots, corners).reshape(-1, 3)
            lo_off, hi_off = world.min(axis=0), world.max(axis=0)
            # TCP + body point in B  <=>  TCP in B - body point
            lo = np.asarray(b.min) - hi_off - c
            hi = np.asarray(b.max) - lo_off + c
            out.append((f"{b.name} ({name})", lo, hi))
    return out


def arm_checker(scene, checker):
    """The planner's checker with the tool's configuration-space boxes added (see `tool_boxes`);
    `checker` unchanged when the scene has no arm."""
    from core.collision import BoxChecker

    if scene.arm is None:
        return checker
    scenario = scene.scenario
    extra = tool_boxes(scene)
    ws_lo, ws_hi = np.asarray(scenario.workspace.min), np.asarray(scenario.workspace.max)
    extra = [e for e in extra if np.all(e[1] <= ws_hi) and np.all(e[2] >= ws_lo)]
    if not extra:
        return checker
    base = getattr(checker, "base", checker)  # a MeshChecker keeps its meshes (core.mesh)
    boxes = np.vstack([base.boxes] + [np.r_[lo, hi][None, :] for _, lo, hi in extra])
    names = tuple(base.names) + tuple(n for n, _, _ in extra)
    if hasattr(checker, "with_boxes"):
        return checker.with_boxes(boxes, names)
    return BoxChecker(boxes, names, checker.tol)
