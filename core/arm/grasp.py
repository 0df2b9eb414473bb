"""The grasp check: the paper's constraints 3 and 4 (the part fits the jaws), 6 (its mass is
within the maximum load) and that it does not slip out of the jaws along the trajectory.

Slip is decided by a 2-D rigid-body simulation with pymunk (Chipmunk): the part's cross-section
(a square of the part's size) between two jaw pads, one fixed and one on a slide pushed by the
gripper's force, with Coulomb friction at both pads. The jaws close first; then the part is
loaded, along the pads, by gravity plus the trajectory's peak gripper acceleration (the worst
case: the peak acceleration pointing the way gravity does). The part holds when it moves less
than `SLIP_TOL` along the pads in `HOLD_S` seconds. (For this model the answer is the Coulomb
bound 2 mu F >= m (g + a); the simulation is the check a reader can extend to other jaw shapes.)
pymunk runs in millimetres so that Chipmunk's default contact slop (0.1 units) is 0.1 mm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

G = 9.81
SLIP_TOL = 1e-3  # m
HOLD_S = 0.5  # s of simulated hold under the peak load
STEP = 1 / 2000


@dataclass(frozen=True)
class GraspResult:
    ok: bool
    message: str
    slip_m: float | None = None  # how far the part slid along the pads (simulated)


def simulate_slip(
    size: float, mass: float, grip_force: float, friction: float, accel: float
) -> float:
    """Distance (m) the part slides along the pads under gravity + `accel` (m/s^2)."""
    import pymunk

    mm = 1000.0
    w = size * mm
    pad_t, pad_h = 10.0, max(2 * w, 20.0)
    space = pymunk.Space()
    space.iterations = 60
    space.gravity = (0.0, 0.0)
    left = pymunk.Poly(
        space.static_body,
        [
            (-w / 2 - pad_t, -pad_h / 2),
            (-w / 2, -pad_h / 2),
            (-w / 2, pad_h / 2),
            (-w / 2 - pad_t, pad_h / 2),
        ],
    )
    left.friction = friction
    part_body = pymunk.Body(mass, pymunk.moment_for_box(mass, (w, w)))
    part = pymunk.Poly.create_box(part_body, (w, w), radius=0.0)
    part.friction = 1.0
    jaw_body = pymunk.Body(0.2, float("inf"))
    jaw_body.position = (w / 2 + pad_t / 2 + 0.5, 0.0)
    jaw = pymunk.Poly.create_box(jaw_body, (pad_t, pad_h))
    jaw.friction = friction
    slide = pymunk.GrooveJoint(
        space.static_body, jaw_body, (0.0, 0.0), (10 * w + 100, 0.0), (0.0, 0.0)
    )
    space.add(part_body, part, jaw_body, jaw, slide, left)
    push = (-grip_force * mm, 0.0)  # N -> kg mm / s^2

    def step() -> None:
        jaw_body.apply_force_at_local_point(push, (0.0, 0.0))
        space.step(STEP)

    for _ in range(int(0.1 / STEP)):  # close the jaws
        step()
    part_body.velocity = (0.0, 0.0)
    y0 = part_body.position.y
    space.gravity = (0.0, -(G + accel) * mm)
    for _ in range(int(HOLD_S / STEP)):
        step()
    return abs(part_body.position.y - y0) / mm


@dataclass(frozen=True)
class Jaws:
    """What the grasp check needs of a gripper (SI): its jaw range (Eqs. 3, 4), the force each
    jaw presses with, the Coulomb friction of its pads. A D-H preset's gripper has these; a URDF
    arm file gives them in its [grasp] table."""

    jaw_min: float
    jaw_max: float
    grip_force: float  # N, each jaw
    friction: float


def check_size_and_mass(arm, size: float, mass: float) -> GraspResult | None:
    """Eqs. 3, 4 and 6: the failure, or None when the part fits the jaws and the load."""
    g = arm.jaws
    if not (math.isfinite(size) and math.isfinite(mass)):  # fail closed
        return GraspResult(False, f"the part's size {size!r} m or mass {mass!r} kg is not finite")
    if size > g.jaw_max:
        return GraspResult(
            False,
            f"part too wide for the gripper: {size * 100:g} cm > jaw range {g.jaw_max * 100:g} cm (Eq. 4)",
        )
    if size < g.jaw_min:
        return GraspResult(
            False,
            f"part too small for the gripper: {size * 100:g} cm < jaw range {g.jaw_min * 100:g} cm (Eq. 3)",
        )
    if mass > arm.max_load:
        return GraspResult(
            False, f"part too heavy: {mass:g} kg > maximum load {arm.max_load:g} kg (Eq. 6)"
        )
    return None


def check_grasp(arm, size: float, mass: float, peak_accel: float) -> GraspResult:
    """The three checks, in order, for any arm with jaws (`Arm.jaws`); the message names the
    first that fails."""
    bad = check_size_and_mass(arm, size, mass)
    if bad is not None:
        return bad
    g = arm.jaws
    if not math.isfinite(peak_accel):
        return GraspResult(False, f"the peak gripper acceleration {peak_accel!r} is not finite")
    slip = simulate_slip(size, mass, g.grip_force, g.friction, peak_accel)
    if not slip <= SLIP_TOL:  # NaN (a simulation gone wrong) is a slip: fail closed
        need = mass * (G + peak_accel)
        hold = 2 * g.friction * g.grip_force
        return GraspResult(
            False,
            f"part slips in the jaws at the peak gripper acceleration {peak_accel:.1f} m/s^2: "
            f"it needs {need:.1f} N of friction, the jaws give {hold:.1f} N (slid {slip * 1000:.1f} mm)",
            slip,
        )
    return GraspResult(True, "part held", slip)
