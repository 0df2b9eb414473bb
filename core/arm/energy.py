"""Joint torques by inverse dynamics (pinocchio's RNEA) and the motor energy of a trajectory.

The pinocchio model is read from the URDF the preset's D-H table defines (core.arm.urdf.dh_to_urdf):
joint i turns about the z axis of frame i-1, and the next joint sits at Tz(d_i) Tx(a_i) Rx(alpha_i)
from it. Each link is a solid cylinder of the preset's mass and envelope radius along its D-H
segment (a sphere where the segment has no length); the gripper is a cylinder along z6 and the
part a point mass at the TCP.
Gravity is -9.81 m/s^2 along the base's z. Friction, motor inertia and gear losses are not
modelled, so the energy is the mechanical work the joints do.

Energy (Eq. 5) = integral of sum_i |tau_i * qdot_i| dt (motors doing negative work are counted
as spending energy too: no regeneration), by the trapezoidal rule over the trajectory's samples.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from core.arm.preset import ArmPreset


def _cylinder_inertia(mass: float, radius: float, axis: np.ndarray, length: float) -> np.ndarray:
    """A solid cylinder's inertia about its centre (a sphere's where it has no length)."""
    if length < 1e-9:
        return np.eye(3) * (0.4 * mass * radius**2)
    u = axis / np.linalg.norm(axis)
    i_axial = 0.5 * mass * radius**2
    i_perp = mass * (3 * radius**2 + length**2) / 12
    return i_perp * np.eye(3) + (i_axial - i_perp) * np.outer(u, u)


def build_model(arm: ArmPreset, payload_kg: float = 0.0):
    """pinocchio's model of the arm's URDF carrying `payload_kg` at the TCP. The URDF is the one
    its D-H table gives (core.arm.urdf.dh_to_urdf: for the paper's arm, the committed
    core/arms/paper-6dof.urdf, which a test keeps equal to it), so the arm has one model: its
    D-H file, read by pinocchio through the URDF it defines."""
    import pinocchio as pin

    from core.arm.urdf import dh_to_urdf

    model = _urdf_model(dh_to_urdf(arm)).copy()
    model.gravity = pin.Motion(np.array([0, 0, -9.81, 0, 0, 0]))
    if payload_kg > 0:
        tcp = model.frames[model.getFrameId("tcp")]
        part = pin.Inertia(payload_kg, tcp.placement.translation, np.eye(3) * 1e-6)
        model.appendBodyToJoint(tcp.parentJoint, part, pin.SE3.Identity())
    return model


@lru_cache(maxsize=8)
def _urdf_model(xml: str):
    import pinocchio as pin

    return pin.buildModelFromXML(xml)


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
