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

import math
from dataclasses import dataclass

import numpy as np

from core.arm import kinematics
from core.arm.preset import ArmPreset
from core.arm.scene import DEFAULT_ORIGIN_IN_BASE, origin_in_base  # noqa: F401 (their old home)


@dataclass(frozen=True)
class Hit:
    body: str
    obstacle: str
    why: str = ""  # when set: the collision library's failure, counted as a hit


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
        self._obstacle_index = {}
        self._obstacle_list = []
        objs = []
        for name, lo, hi in boxes:
            lo, hi = np.asarray(lo, float), np.asarray(hi, float)
            geom = fcl.Box(*(hi - lo))
            objs.append(fcl.CollisionObject(geom, fcl.Transform(np.eye(3), (lo + hi) / 2)))
            self._obstacle_names[id(geom)] = name
            self._obstacle_index[id(geom)] = len(self._obstacle_list)
            self._obstacle_list.append(name)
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
        self._obj_list = [self._objs[k] for k in self.BODIES]
        self.body = fcl.DynamicAABBTreeCollisionManager()
        self.body.registerObjects(self._obj_list)
        self.body.setup()
        self._request = fcl.CollisionRequest(num_max_contacts=1, enable_contact=True)
        # room for every contact of every envelope with every box: to name a hit (`_hit_of`)
        self._every = fcl.CollisionRequest(
            num_max_contacts=max(1, 16 * len(self.BODIES) * len(objs)), enable_contact=False
        )
        self._body_index = {id(geoms[k]): i for i, k in enumerate(self.BODIES)}
        # `_placement`'s constants: the lower ends of the base column and the shoulder (the
        # shoulder's foot at height d1), and how far along z6 the gripper body's centre lies from
        # o6 and the finger rod's from the TCP o7 (its rounded tip ending exactly at the TCP)
        self._foot = np.zeros((7, 3))
        self._foot[:2, 2] = lk[0].d
        self._along = np.array(
            [
                [(g.length - g.finger_length) / 2],
                [-(g.finger_radius + (g.finger_length - g.finger_radius) / 2)],
            ]
        )

    # Where each envelope's axes and centre come from, in the order of `BODIES`. A segment along
    # frame i's x axis takes a rotation whose z axis is that x axis: frame i's columns
    # (y, z, x). The base column and the wrist sphere keep the base's axes (frame 0 is the
    # identity). Centres are segment middles (p + p') / 2 between frame origins; the base column
    # runs from the floor (frame 0's origin) to the shoulder's foot at height d1, and the
    # wrist sphere sits at o4 = (o4 + o4) / 2 exactly.
    _ROT_FRAME = np.array([0, 1, 2, 3, 3, 0, 5, 6, 6])[:, None, None]
    _ROT_COLS = np.array([[0, 1, 2]] + [[1, 2, 0]] * 3 + [[0, 1, 2]] * 5)[:, None, :]
    _MID = (np.array([0, 1, 1, 2, 3, 4, 5]), np.array([0, 0, 2, 3, 4, 4, 6]))
    _ROT_ROWS = np.arange(3)[None, :, None]
    _MOVING = [1, 2, 3, 4, 6, 7, 8]  # the envelopes that move (the wrist sphere only slides)

    def _placement(self, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(rotations (..., 9, 3, 3), centres (..., 9, 3)) of the envelopes for frames F."""
        rot = F[..., self._ROT_FRAME, self._ROT_ROWS, self._ROT_COLS]
        o = F[..., :3, 3]
        centre = np.empty(F.shape[:-3] + (9, 3))
        # (o0 + o0 + foot) / 2 = foot / 2, (o1 + o0 + foot) / 2 = (foot + o1) / 2: o0 is exactly 0
        centre[..., :7, :] = (o[..., self._MID[0], :] + o[..., self._MID[1], :] + self._foot) / 2
        centre[..., 7:, :] = o[..., 6:8, :] + F[..., 6, None, :3, 2] * self._along
        return rot, centre

    def poses(self, F: np.ndarray) -> np.ndarray:
        """Rotation and centre of every envelope for frames F (..., 8, 4, 4): (..., 9, 3, 4),
        in the order of `BODIES`. Each segment lies along an axis of a D-H frame, so the
        envelope's z axis is that frame axis (no cross products; vectorised over configurations:
        a few gathers whatever their number).
        """
        F = np.asarray(F)
        rot, centre = self._placement(F)
        out = np.empty(F.shape[:-3] + (9, 3, 4))
        out[..., :3] = rot
        out[..., 3] = centre
        return out

    def set_poses(self, P: np.ndarray) -> None:
        """Move the envelopes to one configuration's `poses` (9, 3, 4)."""
        for obj, Pk in zip(self._obj_list, P):
            obj.setRotation(Pk[:, :3])
            obj.setTranslation(Pk[:, 3])
        self.body.update()

    def place(self, F: np.ndarray) -> None:
        """Move the envelopes to the frames F (8, 4, 4) of one configuration."""
        self.set_poses(self.poses(F))

    def sweep(self, q, stop: bool = True, delta=None) -> tuple[np.ndarray, int | None, Hit | None]:
        """The clearance at each configuration of q (K, 6), in order, as `clearance` gives it
        (0 where an envelope touches or enters an obstacle): (clearances (K,), the index of the
        first that touches or None, its `Hit` or None). With `stop` it ends at the first that
        touches and the clearances stop before it.
        (`delta` is the interface's, core.interfaces.ArmCollider: every clearance here is exact.)

        The frames and placements of all K are computed at once (`kinematics.frames`,
        `_placement`); the loop only moves the fcl objects and queries them (collision, then
        distance: the queries of `place`, `hit` and `distance`). The base column never moves
        and the wrist sphere never turns, whatever the configuration (`_placement`): they are
        set here once and stay."""
        F = kinematics.frames(self.arm, np.asarray(q, dtype=np.float64).reshape(-1, 6))
        rot, centre = self._placement(F)
        dist = np.zeros(len(F))
        first, first_hit = None, None
        if not len(F):
            return dist, first, first_hit
        base, wrist = self._obj_list[0], self._obj_list[5]
        base.setRotation(rot[0, 0])
        base.setTranslation(centre[0, 0])
        wrist.setRotation(rot[0, 5])
        moving = [self._obj_list[i] for i in self._MOVING]
        rot, slide, centre = rot[:, self._MOVING], centre[:, 5], centre[:, self._MOVING]
        body, obstacles, request, fcl = self.body, self.obstacles, self._request, self._fcl
        for k in range(len(F)):
            for obj, Rk, ck in zip(moving, rot[k], centre[k]):
                obj.setRotation(Rk)
                obj.setTranslation(ck)
            wrist.setTranslation(slide[k])
            body.update()
            cd = fcl.CollisionData(request=request)
            body.collide(obstacles, cd, fcl.defaultCollisionCallback)
            if cd.result.is_collision:
                if first is None:
                    first, first_hit = k, self._hit_of(cd)
                if stop:
                    return dist[:k], first, first_hit
                continue  # clearance 0
            dd = fcl.DistanceData()
            body.distance(obstacles, dd, fcl.defaultDistanceCallback)
            d = dd.result.min_distance
            if not 0.0 <= d < math.inf:  # fail closed: a negative or non-finite distance hits
                if first is None:
                    first, first_hit = k, self._hit_of_distance(dd.result)
                if stop:
                    return dist[:k], first, first_hit
                continue
            dist[k] = d
        return dist, first, first_hit

    def _hit_of_distance(self, r) -> Hit:
        a = self._body_names.get(id(r.o1)) or self._body_names.get(id(r.o2), "?")
        b = self._obstacle_names.get(id(r.o2)) or self._obstacle_names.get(id(r.o1), "?")
        return Hit(a, b)

    def hit(self) -> Hit | None:
        """The first contact in the current placement, or None."""
        fcl = self._fcl
        cd = fcl.CollisionData(request=self._request)
        self.body.collide(self.obstacles, cd, fcl.defaultCollisionCallback)
        if not cd.result.is_collision:
            return None
        return self._hit_of(cd)

    def _hit_of(self, cd) -> Hit:
        """The contact to name for a placement that touches: the first envelope in `BODIES`
        order (from the base out) that touches an obstacle, and the first such obstacle in the
        scene's order. fcl's first contact depends on its tree's history (the broad phase
        rebalances as the arm moves), so with two envelopes touching at once the name would
        depend on what was checked before; this does not. Only asked where `cd` has a contact."""
        fcl = self._fcl
        every = fcl.CollisionData(request=self._every)
        self.body.collide(self.obstacles, every, fcl.defaultCollisionCallback)
        pairs = []
        for c in every.result.contacts or cd.result.contacts:
            for g1, g2 in ((c.o1, c.o2), (c.o2, c.o1)):
                if id(g1) in self._body_index and id(g2) in self._obstacle_index:
                    pairs.append((self._body_index[id(g1)], self._obstacle_index[id(g2)]))
        if not pairs:
            return Hit("?", "?")
        i, j = min(pairs)
        return Hit(self.BODIES[i], self._obstacle_list[j])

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

    def hits(self, q, todo) -> np.ndarray:
        """Whether an envelope touches at each configuration of q (K, 6) where `todo` (False
        elsewhere): every configuration placed at once (`poses`), then one query each."""
        q = np.asarray(q, dtype=np.float64)
        out = np.zeros(len(q), dtype=bool)
        poses = self.poses(kinematics.frames(self.arm, q))
        for k in np.nonzero(todo)[0]:
            self.set_poses(poses[k])
            out[k] = self.hit() is not None
        return out

    def probe(self, q) -> tuple[Hit | None, float]:
        """(hit or None, clearance) at one configuration: the queries of `place`, `hit` and
        `distance`."""
        self.place(kinematics.frames(self.arm, q))
        h = self.hit()
        if h is not None:
            return h, 0.0
        return None, self.distance()[0]

    def clearance(self, q) -> float:
        """Clearance at q; 0 when some envelope touches or enters an obstacle (or fcl gives a
        negative or non-finite distance: fail closed)."""
        self.place(kinematics.frames(self.arm, q))
        if self.hit() is not None:
            return 0.0
        d = self.distance()[0]
        return d if 0.0 <= d < math.inf else 0.0


def obstacles_in_base(scenario) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """The scenario's boxes (and each mesh obstacle's bounding box) in the arm's base frame:
    `core.arm.scene.Scene.boxes`, for tests and scripts (the stages take the run's Scene)."""
    from core.arm.scene import scene_of

    return list(scene_of(scenario, with_arm=False).boxes)
