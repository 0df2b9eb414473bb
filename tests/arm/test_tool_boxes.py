"""Property: a gripper point outside the tool's configuration-space boxes keeps the parts fixed
to the gripper (body, flange, wrist) clear of the obstacle, by fcl's own test."""

from __future__ import annotations

import fcl
import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from core import scenario as sc
from core.arm import kinematics
from core.arm.collision import ArmCollision, origin_in_base
from core.arm.mask import tool_boxes
from core.arm.preset import load_preset
from core.arm.scene import scene_of
from core.geometry import TOUCH_TOL

ARM = load_preset()
coord = st.floats(0.0, 0.3, allow_nan=False)
size = st.floats(0.005, 0.12, allow_nan=False)
TOOL_PARTS = {"wrist": 5, "flange": 6, "gripper": 7}  # indices into ArmCollision.BODIES


def _scene(lo, hi, p):
    return sc.Scenario(
        name="t",
        workspace=sc.Workspace((0.0, 0.0, 0.0), (0.3, 0.3, 0.3), 0.01, 0.0),
        start=sc.Pose(tuple(p)),
        goal=sc.Pose((0.15, 0.15, 0.29)),
        obstacles=(sc.Box("B", tuple(lo), tuple(hi)),),
    )


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(st.tuples(coord, coord, coord), st.tuples(size, size, size), st.tuples(coord, coord, coord))
def test_outside_the_tool_boxes_the_tool_misses_the_obstacle(corner, dims, tcp):
    lo = np.array(corner)
    hi = lo + np.array(dims)
    s = _scene(lo, hi, tcp)
    boxes = tool_boxes(scene_of(s, ARM))
    # outside as the planner tests it: the closed boxes grown by the touch tolerance (a point
    # on a face, or an ulp beyond it, touches: the body then touches the obstacle, for fcl a hit)
    tol = TOUCH_TOL
    outside = all(
        np.any((np.array(tcp) < b_lo - tol) | (np.array(tcp) > b_hi + tol))
        for _, b_lo, b_hi in boxes
    )
    assume(outside)  # the property speaks of points outside the tool boxes only
    o = np.asarray(origin_in_base(s))
    T = kinematics.pose(np.array(tcp) + o, kinematics.rotation_of(None))
    q = kinematics.ik_nearest(ARM, T, ARM.home)
    assume(q is not None)  # (a pose the arm cannot take says nothing about the boxes)
    col = ArmCollision(ARM, [])
    P = col.poses(kinematics.frames(ARM, q))
    box = fcl.CollisionObject(fcl.Box(*(hi - lo)), fcl.Transform(np.eye(3), (lo + hi) / 2 + o))
    for name, k in TOOL_PARTS.items():
        part = fcl.CollisionObject(col._geoms[name], fcl.Transform(P[k][:, :3], P[k][:, 3]))
        result = fcl.CollisionResult()
        assert fcl.collide(part, box, fcl.CollisionRequest(), result) == 0, name
