"""The declared interfaces between the planning stages (docs/architecture.md; OMPL's shape).

scenario -> `Problem` (grid + an injected `ValidityChecker`) -> a `Planner`'s `PlanResult` ->
final path -> `ArmTrajectory` (t in s, q in rad) -> `Motion` (what the board runs).

`ValidityChecker` and `Planner` are protocols: any object with these members fits (the gripper
point's `core.collision.BoxChecker`, the arm-aware checker of `core.arm.mask`, a test's own).
`ArmTrajectory` and `Motion` are frozen values with read-only arrays, SI units inside.

A `Motion` exists only if the pipeline's verification built it: its constructor checks a private
token that only `core.arm.motion.verify` passes, so no face can hand the board a motion that was
not checked (the whole arm against the scene at every sample and in between, the board's joint
and speed limits, approach and return included).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from core.planners import PlanResult, Problem
    from core.scenario import PlannerConfig

Progress = Callable[[int, int, float], None]  # (iteration, of, best length in metres or inf)
Cancel = Callable[[], bool]


@runtime_checkable
class ValidityChecker(Protocol):
    """Point and segment queries against the obstacles (workspace frame, metres).

    `boxes` (B, 6: min xyz, max xyz) and `tol` (the touch tolerance) are what the compiled fast
    path (core.colony's ants, core.smoothing) reads directly; every other caller uses the methods.
    """

    boxes: np.ndarray
    tol: float

    def points_free(self, points: np.ndarray) -> np.ndarray: ...

    def segments_free(self, p: np.ndarray, q: np.ndarray) -> np.ndarray: ...

    def segment_free(self, p, q) -> bool: ...

    def path_free(self, points: np.ndarray) -> bool: ...

    def first_collision(self, points: np.ndarray) -> tuple[int, str] | None: ...


@runtime_checkable
class Planner(Protocol):
    """One planning algorithm. `solve` never reports success for a path that touches an obstacle
    (`core.planners.finish` checks the final path exactly)."""

    name: str

    def solve(
        self,
        problem: Problem,
        seed: int,
        config: PlannerConfig | None = None,
        progress: Progress | None = None,
        cancel: Cancel | None = None,
    ) -> PlanResult: ...


@runtime_checkable
class ArmCollider(Protocol):
    """The whole arm against one scene's obstacles (base frame, metres), made by
    `Arm.collision`. A distance the collision library answers that is negative or not finite is
    a contact (fail closed), never a clearance."""

    def sweep(self, q: np.ndarray, stop: bool = True, delta: np.ndarray | None = None) -> tuple:
        """Clearances of the configurations q (K, n), in order: (clearances (K,), the index of
        the first that touches or None, its hit or None); with `stop`, the clearances stop
        before the first that touches. `delta` (K - 1,), how far any point of the arm can move
        between neighbours, lets a checker leave a clearance as a lower bound where it cannot
        change which intervals `core.arm.pipeline.check_path` halves nor the least clearance."""
        ...

    def hits(self, q: np.ndarray, todo: np.ndarray) -> np.ndarray:
        """Whether the arm touches at each configuration of q (K, n) where `todo` (K,) (False
        elsewhere); the allowed-cell mask's query."""
        ...

    def probe(self, q: np.ndarray) -> tuple:
        """(hit or None, clearance) at one configuration (clearance 0 with a hit)."""
        ...

    def check(self, q: np.ndarray):
        """The hit at one configuration, or None."""
        ...


@runtime_checkable
class Arm(Protocol):
    """One arm: a kinematic chain with its limits, IK, motion bound, collision geometry and
    dynamics (MoveIt's RobotModel with a kinematics plug-in). Base frame, SI units; n joints.

    Every stage takes an `Arm` and nothing else of it: the allowed-cell mask (`ik_batch`,
    `collision` with a margin), the tool boxes (`tool_bodies`), the arm stage (`solve_path`,
    `fk`, `collision`, `torques`), the grasp check (`jaws`, `max_load`), the board motion
    (`actuators`, the limits). `core.arm.preset.ArmPreset` (a D-H table, its analytic
    spherical-wrist IK and capsule envelopes) and `core.arm.urdf.UrdfArm` (pinocchio's model of
    a URDF, its numerical IK, the URDF's collision elements) implement it."""

    name: str
    source: str
    joint_names: tuple[str, ...]
    lower: np.ndarray  # (n,) rad
    upper: np.ndarray
    max_speed: np.ndarray  # (n,) rad/s
    max_accel: np.ndarray  # (n,) rad/s^2
    home: tuple[float, ...]  # rad
    working_radius: float  # m: no TCP farther from the base origin (Eqs. 7-8)
    max_tcp_speed: float
    max_tcp_accel: float
    max_energy: float  # J, E_max of Eq. 5
    max_load: float  # kg
    actuators: str  # the board's actuator profile (a path), "" for none

    @property
    def dof(self) -> int: ...

    @property
    def jaws(self):
        """The gripper's jaws for the grasp check (jaw_min, jaw_max, grip_force, friction,
        mass...), or None when the arm's file gives none."""
        ...

    def fk(self, q) -> np.ndarray:
        """TCP poses (..., 4, 4) for q (..., n)."""
        ...

    def within_limits(self, q) -> np.ndarray: ...

    def ik_nearest(self, T: np.ndarray, ref) -> np.ndarray | None:
        """A solution within the limits for the TCP pose T (4x4), the one nearest `ref`."""
        ...

    def ik_batch(self, R: np.ndarray, p: np.ndarray, ref) -> tuple[np.ndarray, np.ndarray]:
        """`ik_nearest` for K poses (rotations (K, 3, 3), positions (K, 3)): (q (K, n), ok (K,))."""
        ...

    def solve_path(self, points: np.ndarray, rots) -> tuple:
        """Joint configurations along TCP points with orientations `rots` on one continuous
        branch: (u (M,) positions along the points' index, q (M, n), index of the first point
        it cannot follow or None)."""
        ...

    def motion_bound(self) -> np.ndarray:
        """rho (n,): a change dq moves no point of the arm by more than sum_i |dq_i| rho_i."""
        ...

    def link_points(self, q) -> np.ndarray:
        """Points along the chain (..., K, 3), base frame: the arm drawn as a line strip."""
        ...

    def display_meshes(self) -> list:
        """(name, vertices, faces) to draw the arm with, or [] (then `link_points`)."""
        ...

    def reach_at(self, q) -> np.ndarray:
        """r (n,): no point of the arm is farther than r_j from joint j's axis at any of the
        configurations q (F, n) (the executed-motion check's tolerance)."""
        ...

    def collision(self, scene, margin: float = 0.0) -> ArmCollider:
        """The arm against `scene`'s obstacles; `margin` grows the links (not the parts fixed to
        the tool, which the tool boxes keep clear) for the allowed-cell mask."""
        ...

    def tool_bodies(self) -> dict[str, np.ndarray]:
        """Corners (8, 3) of each part rigidly fixed to the tool, in the TCP frame (the tool
        boxes of core.arm.mask)."""
        ...

    def torques(self, q, qd, qdd, payload_kg: float = 0.0) -> np.ndarray:
        """Joint torques (K, n) by inverse dynamics, the payload a point mass at the TCP."""
        ...

    def with_limits(self, lower, upper, max_speed) -> Arm:
        """The same arm with these joint ranges and speed limits (the board's, when tighter)."""
        ...

    def cache_inputs(self) -> tuple:
        """Everything the arm is made from, for core.cache keys."""
        ...


def _frozen_array(a, dtype=np.float64) -> np.ndarray:
    out = np.array(a, dtype=dtype, copy=True)
    out.setflags(write=False)
    return out


JOINT_NAMES = ("q1", "q2", "q3", "q4", "q5", "q6")


@dataclass(frozen=True, eq=False)
class ArmTrajectory:
    """A timed joint trajectory: sample i is q[i] (rad) at t[i] (s, from 0, increasing)."""

    t: np.ndarray  # (N,) s
    q: np.ndarray  # (N, n_joints) rad
    joint_names: tuple[str, ...] = ()  # default: q1, q2, ... one per column of q

    def __post_init__(self) -> None:
        t = _frozen_array(self.t)
        q = _frozen_array(self.q)
        if not self.joint_names and q.ndim == 2:
            object.__setattr__(self, "joint_names", tuple(f"q{i + 1}" for i in range(q.shape[1])))
        if t.ndim != 1 or len(t) < 2:
            raise ValueError(f"ArmTrajectory: t must be (N,) with N >= 2, got shape {t.shape}")
        if q.ndim != 2 or q.shape != (len(t), len(self.joint_names)):
            raise ValueError(
                f"ArmTrajectory: q must be (N, {len(self.joint_names)}) matching t (N = {len(t)}), "
                f"got {q.shape}"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q))):
            raise ValueError("ArmTrajectory: t and q must be finite")
        if np.any(np.diff(t) <= 0):
            raise ValueError("ArmTrajectory: t must be strictly increasing")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "joint_names", tuple(self.joint_names))

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    def __len__(self) -> int:
        return len(self.t)

    def q_deg(self) -> np.ndarray:
        """Degrees, for the edges (CLI JSON, display, recording labels)."""
        return np.degrees(self.q)

    def to_json(self) -> dict:
        """The CLI's `joint_trajectory` (docs/cli.md): `t_s` and `q_deg` (one angle per joint
        per sample)."""
        return {
            "t_s": [round(float(v), 9) for v in self.t],
            "q_deg": [[round(math.degrees(float(a)), 6) for a in row] for row in self.q],
        }

    @classmethod
    def from_json(cls, jt: dict) -> ArmTrajectory:
        """Back from `joint_trajectory` (t_s, q_deg); ValueError/KeyError/TypeError on bad input."""
        return cls(np.asarray(jt["t_s"], dtype=float), np.radians(np.asarray(jt["q_deg"], float)))


_VERIFIED = object()  # the token only core.arm.motion.verify passes to Motion (module docstring)


class UnverifiedMotion(TypeError):
    """Raised when anything but the pipeline's verification tries to build a `Motion`."""


@dataclass(frozen=True, eq=False)
class Motion:
    """What the board runs, every sample verified (build one with `core.pipeline.run`).

    `trajectory` holds every sample the board is sent, on the board's segment grid (one sample per
    servo frame), time from 0: the approach from the current pose, the planned path, the return.
    `path` is the slice of samples that is the planned path (its duration is the plan's
    `duration_s`). The board moves linearly in joint space between samples; that is what was
    checked.
    """

    trajectory: ArmTrajectory
    path: slice  # samples of the planned path: trajectory.t[path][0] .. [-1]
    min_clearance: float  # m: least whole-arm clearance over the whole motion (sampled and between)
    path_min_clearance: float  # m: the same over the planned path's part only
    stretch: float  # time scale the board's limits needed beyond the plan's timing (1 = none)
    profile: str  # the actuator profile whose limits were applied (a file path)
    home: tuple[float, ...]  # rad: where the approach starts and the return ends
    hold: tuple[float, ...] = ()  # rad: the board's joint channels beyond the arm's, at rest
    _token: object = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if self._token is not _VERIFIED:
            raise UnverifiedMotion(
                "a Motion is built only by the pipeline's verification (core.pipeline.run)"
            )

    @property
    def duration(self) -> float:
        return self.trajectory.duration

    def board_q(self) -> np.ndarray:
        """(N, board joints) rad: the arm's joints on the board's first channels, the others
        held (`hold`): the angles the board is sent."""
        q = self.trajectory.q
        if not self.hold:
            return q
        return np.hstack([q, np.broadcast_to(np.asarray(self.hold), (len(q), len(self.hold)))])

    @property
    def path_duration(self) -> float:
        t = self.trajectory.t[self.path]
        return float(t[-1] - t[0])

    @property
    def approach_duration(self) -> float:
        return float(self.trajectory.t[self.path.start] - self.trajectory.t[0])

    @property
    def return_duration(self) -> float:
        return float(self.trajectory.t[-1] - self.trajectory.t[self.path.stop - 1])

    def parts(self) -> tuple[tuple[str, slice], ...]:
        """("approach" | "path" | "return", samples), in order, each at rest at both ends;
        consecutive parts share their boundary sample. A part with no motion is left out."""
        n = len(self.trajectory)
        out = []
        for name, sl in (
            ("approach", slice(0, self.path.start + 1)),
            ("path", self.path),
            ("return", slice(self.path.stop - 1, n)),
        ):
            if sl.stop - sl.start >= 2:
                out.append((name, sl))
        return tuple(out)

    def to_json(self) -> dict:
        """Keys beside the CLI's plan keys (seconds, centimetres; docs/architecture.md)."""
        return {
            "motion_duration_s": round(self.duration, 6),
            "approach_s": round(self.approach_duration, 6),
            "return_s": round(self.return_duration, 6),
            "motion_min_clearance_cm": round(self.min_clearance * 100, 6),
            "motion_samples": len(self.trajectory),
            "actuator_stretch": round(self.stretch, 6),
        }
