"""Joint torques by inverse dynamics (pinocchio's RNEA) and the motor energy of a trajectory.

The pinocchio model is built from the preset's D-H table: joint i turns about the z axis of frame
i-1, and the next joint sits at Tz(d_i) Tx(a_i) Rx(alpha_i) from it. Each link is a solid
cylinder of the preset's mass and envelope radius along its D-H segment (a sphere where the
segment has no length); the gripper is a cylinder along z6 and the part a point mass at the TCP.
Gravity is -9.81 m/s^2 along the base's z. Friction, motor inertia and gear losses are not
modelled, so the energy is the mechanical work the joints do.

Energy (Eq. 5) = integral of sum_i |tau_i * qdot_i| dt (motors doing negative work are counted
as spending energy too: no regeneration), by the trapezoidal rule over the trajectory's samples.
"""

from __future__ import annotations

import numpy as np

from core.arm.preset import ArmPreset


def _cylinder_inertia(mass: float, radius: float, axis: np.ndarray, length: float) -> np.ndarray:
    if length < 1e-9:
        return np.eye(3) * (0.4 * mass * radius**2)
    u = axis / np.linalg.norm(axis)
    i_axial = 0.5 * mass * radius**2
    i_perp = mass * (3 * radius**2 + length**2) / 12
    return i_perp * np.eye(3) + (i_axial - i_perp) * np.outer(u, u)


def build_model(arm: ArmPreset, payload_kg: float = 0.0):
    """A pinocchio model of the arm carrying `payload_kg` at the TCP."""
    import pinocchio as pin

    model = pin.Model()
    model.gravity = pin.Motion(np.array([0, 0, -9.81, 0, 0, 0]))
    parent = 0
    placement = pin.SE3.Identity()
    for i, lk in enumerate(arm.links):
        jid = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{i + 1}")
        model.lowerPositionLimit[i] = lk.lo
        model.upperPositionLimit[i] = lk.hi
        seg = np.array([lk.a, 0.0, lk.d])
        length = float(np.linalg.norm(seg))
        inertia = pin.Inertia(lk.mass, seg / 2, _cylinder_inertia(lk.mass, lk.radius, seg, length))
        model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
        placement = pin.SE3(pin.rpy.rpyToMatrix(lk.alpha, 0.0, 0.0), seg)
        parent = jid
    g = arm.gripper
    d6 = arm.links[5].d
    z = np.array([0.0, 0.0, 1.0])
    grip = pin.Inertia(
        g.mass,
        np.array([0.0, 0.0, d6 + g.length / 2]),
        _cylinder_inertia(g.mass, max(g.body_size) / 2, z, g.length),
    )
    model.appendBodyToJoint(parent, grip, pin.SE3.Identity())
    if payload_kg > 0:
        part = pin.Inertia(payload_kg, np.array([0.0, 0.0, d6 + g.length]), np.eye(3) * 1e-6)
        model.appendBodyToJoint(parent, part, pin.SE3.Identity())
    return model


def torques(arm: ArmPreset, q, qd, qdd, payload_kg: float = 0.0) -> np.ndarray:
    """Joint torques (K, 6) in N m for samples of q, qdot, qddot (K, 6)."""
    import pinocchio as pin

    model = build_model(arm, payload_kg)
    data = model.createData()
    out = np.empty((len(q), 6))
    for k in range(len(q)):
        out[k] = pin.rnea(model, data, q[k], qd[k], qdd[k])
    return out


def energy(t: np.ndarray, tau: np.ndarray, qd: np.ndarray) -> float:
    """Integral of sum |tau_i qdot_i| dt, joules (trapezoidal rule)."""
    p = np.sum(np.abs(tau * qd), axis=1)
    return float(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(t)))
