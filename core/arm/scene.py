"""The planning scene: the arm and the obstacles in its base frame, built once per run.

MoveIt builds its planning scene once and hands it down; so does `core.pipeline`: `scene_of`
resolves the scenario's arm (`arm_of`: the arm file, limited by its actuator profile) and places
the obstacles in the arm's base frame, and every stage below the pipeline (the allowed-cell
mask, the tool boxes, the arm stage, the board motion, the executed-motion check, exports)
takes the `Scene` instead of re-deriving them from the scenario. Its whole-arm checkers are made
on first use and kept (`collider`), so the ends' check, the path's and the motion's share one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from core.interfaces import Arm, ArmCollider

# The default placement of the workspace origin in the base frame: in front of the arm on the
# floor it stands on, centred on the base's x axis for the paper's 30 cm-wide scenes. Chosen so
# that every free cell of the three paper scenes is reachable with the gripper pointing down
# (tests/arm/test_placement.py); docs/arm.md shows the search.
DEFAULT_ORIGIN_IN_BASE = (0.20, -0.15, 0.0)


def origin_in_base(scenario) -> tuple[float, float, float]:
    """Where the workspace origin sits in the arm's base frame (metres)."""
    o = scenario.workspace.origin_in_base
    return DEFAULT_ORIGIN_IN_BASE if o is None else o


def arm_of(scenario) -> Arm | None:
    """The scenario's arm (an `core.interfaces.Arm`; the default preset when it has no [arm]
    table); None for `preset = "none"`.

    When the arm file names the board's actuator profile, this is the arm with the tighter of the
    two sets of limits (core.arm.actuators.limited): everything downstream (the allowed-cell mask,
    IK, timing, energy, the motion) sees the limits of the motion the board runs. Called once per
    run, by `scene_of`."""
    from core.arm import actuators

    arm = load_arm(scenario.arm, scenario.source)
    return None if arm is None else actuators.limited(arm, actuators.profile_of(arm))


def load_arm(cfg, source=None) -> Arm | None:
    """The arm a scenario's [arm] table names (core.scenario.ArmConfig; None: the default
    preset), as its file gives it (not yet limited by its board); None for "none"."""
    from core.arm.preset import NONE, load_preset

    spec = getattr(cfg, "urdf", None)  # an inline [arm] table naming a URDF (core.arm.urdf)
    if spec is not None:
        from core.arm import urdf

        return urdf.load(spec)
    name = cfg.preset if cfg is not None else "paper-6dof"
    return None if name == NONE else load_preset(name, relative_to=source)


@dataclass(frozen=True, eq=False)
class Scene:
    """The scene one run plans in (base frame, metres): the scenario it came from, its arm (None
    for the gripper point alone), the workspace origin in the base frame and the obstacles there.

    `boxes`: every box obstacle, and each mesh obstacle's bounding box, as (name, lo, hi): what
    an envelope model checks (conservative for meshes). `fcl_obstacles`: the same obstacles as
    exact fcl geometry (meshes as BVHs), for arms whose collision geometry is exact."""

    scenario: object  # core.scenario.Scenario
    arm: Arm | None  # None: the gripper point alone
    origin: np.ndarray  # (3,) the workspace origin in the base frame
    boxes: tuple  # ((name, lo (3,), hi (3,)), ...) in the base frame
    _colliders: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def start(self):
        return self.scenario.start

    @property
    def goal(self):
        return self.scenario.goal

    @property
    def part(self):
        return self.scenario.part

    @property
    def workspace(self):
        return self.scenario.workspace

    def to_base(self, p) -> np.ndarray:
        """Workspace-frame points (..., 3) in the base frame."""
        return np.asarray(p, dtype=np.float64) + self.origin

    @cached_property
    def fcl_obstacles(self) -> list:
        """The obstacles as (name, fcl geometry, pose, [bounds]) in the base frame, meshes exact
        (core.mesh.fcl_obstacles)."""
        from core.arm.urdf import box_obstacles

        out = box_obstacles(
            [(b.name, np.asarray(b.min) + self.origin, np.asarray(b.max) + self.origin)
             for b in self.scenario.obstacles]
        )  # fmt: skip
        meshes = getattr(self.scenario, "meshes", ())
        if meshes:
            from core.mesh import fcl_obstacles

            out += fcl_obstacles(meshes, self.origin)
        return out

    def collider(self, margin: float = 0.0) -> ArmCollider:
        """The arm's whole-arm checker against this scene (`Arm.collision`), made once per
        margin and kept: the ends, the path and the motion share it."""
        col = self._colliders.get(margin)
        if col is None:
            col = self._colliders[margin] = self.arm.collision(self, margin)
        return col

    def cache_inputs(self) -> tuple:
        """What the scene's obstacles are made from, for core.cache keys."""
        meshes = getattr(self.scenario, "meshes", ())
        return (self.origin, self.boxes, tuple(meshes))


def scene_of(scenario, arm=None, *, with_arm: bool = True) -> Scene:
    """The scene of a scenario: its arm (`arm_of`, unless `arm` is given or `with_arm` is
    False) and its obstacles in the arm's base frame."""
    if with_arm and arm is None:
        arm = arm_of(scenario)
    if not with_arm:
        arm = None
    o = np.asarray(origin_in_base(scenario), dtype=np.float64)
    boxes = [(b.name, np.asarray(b.min) + o, np.asarray(b.max) + o) for b in scenario.obstacles]
    for mo in getattr(scenario, "meshes", ()):
        lo, hi = mo.bounds
        boxes.append((mo.name, lo + o, hi + o))
    return Scene(scenario, arm, o, tuple(boxes))
