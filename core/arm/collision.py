"""Whole-arm collision and clearance (Eq. 2) with python-fcl.

The arm is a chain of envelopes (the paper's Fig. 2 cylinders, as capsules so the joint housings
are covered by the rounded ends): the base column, the shoulder, the upper arm (radius r1), the
elbow and forearm (r2), a sphere round the wrist centre, the flange, the gripper body as a box and
the fingers as a thin rod ending at the TCP. Obstacles are the scenario's real boxes (not
inflated: the inflation is the gripper point's margin, the arm's envelopes carry their own size),
in the arm's base frame. Both sets live in fcl `DynamicAABBTreeCollisionManager`s, and every query
is one manager-against-manager call (broad phase, then fcl's exact narrow phase).

Not modelled: self-collision of the arm, the floor, the part held in the jaws (docs/arm.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.arm import kinematics
from core.arm.preset import ArmPreset


@dataclass(frozen=True)
class Hit:
    body: str
    obstacle: str


class ArmCollision:
    """The arm's envelopes against a fixed set of boxes (base frame, metres)."""

    BODIES = (
        "base",
        "shoulder",
        "upper arm",
        "elbow",
        "forearm",
        "wrist",
        "flange",
        "gripper",
        "fingers",
    )

    def __init__(
        self, arm: ArmPreset, boxes: list[tuple[str, np.ndarray, np.ndarray]], margin: float = 0.0
    ):
        """`margin` grows the links' envelopes (base to forearm; the allowed-cell mask uses it so
        the links stay clear between neighbouring cells too, see core.arm.mask)."""
        import fcl

        self._fcl = fcl
        self.arm = arm
        lk = arm.links
        g = arm.gripper
        self._obstacle_names = {}
        objs = []
        for name, lo, hi in boxes:
            lo, hi = np.asarray(lo, float), np.asarray(hi, float)
            geom = fcl.Box(*(hi - lo))
            objs.append(fcl.CollisionObject(geom, fcl.Transform(np.eye(3), (lo + hi) / 2)))
            self._obstacle_names[id(geom)] = name
        self.obstacles = fcl.DynamicAABBTreeCollisionManager()
        self.obstacles.registerObjects(objs)
        self.obstacles.setup()
        self._obstacle_objs = objs  # keep the geometry alive (fcl holds raw pointers)
        m = margin
        mt = 0.0  # the parts fixed to the tool are covered by the tool's C-space boxes
        geoms = {
            "base": fcl.Cylinder(arm.base_radius + m, lk[0].d + 2 * m),
            "shoulder": fcl.Capsule(lk[0].radius + m, lk[0].a),
            "upper arm": fcl.Capsule(lk[1].radius + m, lk[1].a),
            "elbow": fcl.Capsule(lk[2].radius + m, lk[2].a),
            "forearm": fcl.Capsule(lk[3].radius + m, lk[3].d),
            "wrist": fcl.Sphere(lk[4].radius + mt),
            "flange": fcl.Cylinder(lk[5].radius + mt, lk[5].d + 2 * mt),
            "gripper": fcl.Box(
                g.body_size[0] + 2 * mt,
                g.body_size[1] + 2 * mt,
                g.length - g.finger_length + 2 * mt,
            ),
            "fingers": fcl.Capsule(g.finger_radius, g.finger_length - g.finger_radius),
        }
        self._geoms = geoms
        self._body_names = {id(v): k for k, v in geoms.items()}
        self._objs = {k: fcl.CollisionObject(v, fcl.Transform()) for k, v in geoms.items()}
        self.body = fcl.DynamicAABBTreeCollisionManager()
        self.body.registerObjects(list(self._objs.values()))
        self.body.setup()

    def poses(self, F: np.ndarray) -> np.ndarray:
        """Rotation and centre of every envelope for frames F (..., 8, 4, 4): (..., 9, 3, 4),
        in the order of `BODIES`. Each segment lies along an axis of a D-H frame, so the
        envelope's z axis is that frame axis (no cross products; vectorised over configurations).
        """
        F = np.asarray(F)
        R = F[..., :3, :3]
        o = F[..., :3, 3]
        g = self.arm.gripper
        out = np.empty(F.shape[:-3] + (9, 3, 4))

        def along_x(Ri):  # a rotation whose z axis is Ri's x axis: columns (y, z, x)
            return np.stack([Ri[..., :, 1], Ri[..., :, 2], Ri[..., :, 0]], axis=-1)

        foot = np.zeros_like(o[..., 0, :])
        foot[..., 2] = self.arm.links[0].d
        out[..., 0, :, :3] = np.eye(3)
        out[..., 0, :, 3] = foot / 2
        out[..., 1, :, :3] = along_x(R[..., 1, :, :])
        out[..., 1, :, 3] = (foot + o[..., 1, :]) / 2
        out[..., 2, :, :3] = along_x(R[..., 2, :, :])
        out[..., 2, :, 3] = (o[..., 1, :] + o[..., 2, :]) / 2
        out[..., 3, :, :3] = along_x(R[..., 3, :, :])
        out[..., 3, :, 3] = (o[..., 2, :] + o[..., 3, :]) / 2
        out[..., 4, :, :3] = R[..., 3, :, :]
        out[..., 4, :, 3] = (o[..., 3, :] + o[..., 4, :]) / 2
        out[..., 5, :, :3] = np.eye(3)
        out[..., 5, :, 3] = o[..., 4, :]
        out[..., 6, :, :3] = R[..., 5, :, :]
        out[..., 6, :, 3] = (o[..., 5, :] + o[..., 6, :]) / 2
        z6 = R[..., 6, :, 2]
        out[..., 7, :, :3] = R[..., 6, :, :]
        out[..., 7, :, 3] = o[..., 6, :] + z6 * ((g.length - g.finger_length) / 2)
        # The finger rod: its rounded tip ends exactly at the TCP.
        out[..., 8, :, :3] = R[..., 6, :, :]
        out[..., 8, :, 3] = o[..., 7, :] - z6 * (
            g.finger_radius + (g.finger_length - g.finger_radius) / 2
        )
        return out

    def set_poses(self, P: np.ndarray) -> None:
        """Move the envelopes to one configuration's `poses` (9, 3, 4)."""
        fcl = self._fcl
        for name, Pk in zip(self.BODIES, P):
            self._objs[name].setTransform(fcl.Transform(Pk[:, :3], Pk[:, 3]))
        self.body.update()

    def place(self, F: np.ndarray) -> None:
        """Move the envelopes to the frames F (8, 4, 4) of one configuration."""
        self.set_poses(self.poses(F))

    def hit(self) -> Hit | None:
        """The first contact in the current placement, or None."""
        fcl = self._fcl
        cd = fcl.CollisionData(
            request=fcl.CollisionRequest(num_max_contacts=1, enable_contact=True)
        )
        self.body.collide(self.obstacles, cd, fcl.defaultCollisionCallback)
        if not cd.result.is_collision:
            return None
        c = cd.result.contacts[0]
        a = self._body_names.get(id(c.o1)) or self._body_names.get(id(c.o2), "?")
        b = self._obstacle_names.get(id(c.o2)) or self._obstacle_names.get(id(c.o1), "?")
        return Hit(a, b)

    def distance(self) -> tuple[float, str, str]:
        """Minimum distance between the arm and the obstacles (placement must be free)."""
        fcl = self._fcl
        dd = fcl.DistanceData()
        self.body.distance(self.obstacles, dd, fcl.defaultDistanceCallback)
        r = dd.result
        a = self._body_names.get(id(r.o1)) or self._body_names.get(id(r.o2), "?")
        b = self._obstacle_names.get(id(r.o2)) or self._obstacle_names.get(id(r.o1), "?")
        return float(r.min_distance), a, b

    def check(self, q) -> Hit | None:
        self.place(kinematics.frames(self.arm, q))
        return self.hit()

    def clearance(self, q) -> float:
        """Clearance at q; 0 when some envelope touches or enters an obstacle."""
        self.place(kinematics.frames(self.arm, q))
        if self.hit() is not None:
            return 0.0
        return self.distance()[0]


def obstacles_in_base(scenario) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """The scenario's real boxes in the arm's base frame, and each mesh obstacle's bounding box
    (core.mesh: the envelope model checks meshes conservatively; URDF arms check them exactly)."""
    o = np.asarray(origin_in_base(scenario))
    out = [(b.name, np.asarray(b.min) + o, np.asarray(b.max) + o) for b in scenario.obstacles]
    for mo in getattr(scenario, "meshes", ()):
        lo, hi = mo.bounds
        out.append((mo.name, lo + o, hi + o))
    return out


# The default placement of the workspace origin in the base frame (DESIGN section 3): in front of
# the arm on the floor it stands on, centred on the base's x axis for the paper's 30 cm-wide
# scenes. Chosen so that every free cell of the three paper scenes is reachable with the gripper
# pointing down (tests/arm/test_placement.py); docs/arm.md shows the search.
DEFAULT_ORIGIN_IN_BASE = (0.20, -0.15, 0.0)


def origin_in_base(scenario) -> tuple[float, float, float]:
    o = scenario.workspace.origin_in_base
    return DEFAULT_ORIGIN_IN_BASE if o is None else o
