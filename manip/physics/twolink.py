"""Two-link arm kinematics, the payload preprocessing Psi (eqns 10-17), and the printed errata.

Convention (Fig. 15 is not reproduced in the text, so we state ours): theta1 from the world
+x axis, theta2 from link 1, counter-clockwise positive; tip
x = l1 cos t1 + l2 cos(t1+t2), y = l1 sin t1 + l2 sin(t1+t2). Lengths [m], angles [rad],
angular velocities [rad/s], accelerations [rad/s^2]. Psi_1i [kg^-1 N m = m^2/s^2],
Psi_2i [m^2/s], Psi_3i [m^2]: M Psi_1i + B Psi_2i + K Psi_3i is a torque [N m].

Arrays broadcast over leading axes; q, qd, qdd have shape (..., 2).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _angles(q):
    q = np.asarray(q, dtype=float)
    t1, t2 = q[..., 0], q[..., 1]
    return np.cos(t1), np.sin(t1), np.cos(t2), np.sin(t2), np.cos(t1 + t2), np.sin(t1 + t2)


def tip_position(q, l1, l2):
    """Cartesian tip position x (..., 2) [m] of the two-link arm (Fig. 15)."""
    c1, s1, _, _, c12, s12 = _angles(q)
    return np.stack([l1 * c1 + l2 * c12, l1 * s1 + l2 * s12], axis=-1)


def jacobian(q, l1, l2):
    """Tip Jacobian J = dx/dtheta (..., 2, 2) [m/rad], as in eqn 10."""
    c1, s1, _, _, c12, s12 = _angles(q)
    return np.stack([np.stack([-l1 * s1 - l2 * s12, -l2 * s12], -1),
                     np.stack([l1 * c1 + l2 * c12, l2 * c12], -1)], -2)


def tip_acceleration(q, qd, qdd, l1, l2):
    """Cartesian tip acceleration x'' = J theta'' + J' theta' (..., 2) [m/s^2]."""
    c1, s1, _, _, c12, s12 = _angles(q)
    qd, qdd = np.asarray(qd, float), np.asarray(qdd, float)
    w1, w12 = qd[..., 0], qd[..., 0] + qd[..., 1]
    jdq = np.stack([-l1 * c1 * w1**2 - l2 * c12 * w12**2, -l1 * s1 * w1**2 - l2 * s12 * w12**2], -1)
    return np.einsum("...ij,...j->...i", jacobian(q, l1, l2), qdd) + jdq


def payload_torque_cartesian(q, qd, qdd, M, B, K, l1, l2):
    """First term of eqn 10: J^T (M x'' + B x' + K x), with M = diag(M, M), B = diag(B, 0),
    K = diag(K, 0) [N m], shape (..., 2). M [kg], B [N s/m], K [N/m] broadcast over (...)."""
    J = jacobian(q, l1, l2)
    x = tip_position(q, l1, l2)
    xd = np.einsum("...ij,...j->...i", J, np.asarray(qd, float))
    xdd = tip_acceleration(q, qd, qdd, l1, l2)
    M, B, K = (np.asarray(v, float)[..., None] for v in (M, B, K))
    ex = np.array([1.0, 0.0])
    f = M * xdd + (B * xd[..., :1] + K * x[..., :1]) * ex
    return np.einsum("...ji,...j->...i", J, f)


def psi(q, qd, qdd, l1, l2):
    """Verified Psi_ji (..., 3, 2) of eqns 11-17: j = M, B, K term; i = link 1, 2.

    tau_m,i = M Psi_1i + B Psi_2i + K Psi_3i (eqn 11) is the motor torque the payload needs.
    Equal to J^T applied to eqn 10's Cartesian terms (see ERRATA.md for where the printed
    equations differ):
      Psi_11 = qdd1 (l1^2 + l2^2 + 2 l1 l2 c2) + qdd2 (l2^2 + l1 l2 c2) - (2 qd1 + qd2) qd2 l1 l2 s2  (eqn 12)
      Psi_21 = [qd1 (l1 s1 + l2 s12) + qd2 l2 s12] (l1 s1 + l2 s12)                                 (eqn 13)
      Psi_31 = -(l1 c1 + l2 c12)(l1 s1 + l2 s12)                                                   (eqn 14)
      Psi_12 = qdd1 (l2^2 + l1 l2 c2) + qdd2 l2^2 + qd1^2 l1 l2 s2                                  (eqn 15)
      Psi_22 = [qd1 (l1 s1 + l2 s12) + qd2 l2 s12] l2 s12                                           (eqn 16)
      Psi_32 = -l2 (l1 c1 + l2 c12) s12                                                            (eqn 17)
    """
    c1, s1, c2, s2, c12, s12 = _angles(q)
    qd, qdd = np.asarray(qd, float), np.asarray(qdd, float)
    d1, d2, a1, a2 = qd[..., 0], qd[..., 1], qdd[..., 0], qdd[..., 1]
    px, py = l1 * c1 + l2 * c12, l1 * s1 + l2 * s12       # tip position
    vx = -(d1 * py + d2 * l2 * s12)                         # tip x velocity
    p11 = a1 * (l1**2 + l2**2 + 2 * l1 * l2 * c2) + a2 * (l2**2 + l1 * l2 * c2) - (2 * d1 + d2) * d2 * l1 * l2 * s2
    p12 = a1 * (l2**2 + l1 * l2 * c2) + a2 * l2**2 + d1**2 * l1 * l2 * s2
    p21, p22 = -vx * py, -vx * l2 * s12
    p31, p32 = -px * py, -px * l2 * s12
    return np.stack([np.stack([p11, p12], -1), np.stack([p21, p22], -1), np.stack([p31, p32], -1)], -2)


def psi_printed(q, qd, qdd, l1, l2):
    """Psi_ji (..., 3, 2) exactly as printed in eqns 12-17 of the paper (wrong in places)."""
    c1, s1, c2, s2, c12, s12 = _angles(q)
    qd, qdd = np.asarray(qd, float), np.asarray(qdd, float)
    d1, d2, a1, a2 = qd[..., 0], qd[..., 1], qdd[..., 0], qdd[..., 1]
    p11 = a1 * (l1**2 + l2**2 + 2 * l1 * l2 * c2) + a2 * (l2**2 + l1 * l2 * c2) - (2 * d1 + d2) * d2 * l1 * l2 * s2  # (12)
    p21 = (d1 * (l1 * s1 + l2 * s12) + d2 * l2 * s12) * (l1 * s1 + l2 * s12)                                      # (13)
    p31 = (l1 * c1 + l2 * c12) * (l1 * s1 + l2 * s12)                                                              # (14)
    p12 = a1 * (l2**2 + 2 * l1 * l2 * c2) + a2 * l2**2 - d1**2 * l1 * l2 * s2                                      # (15)
    p22 = d1 * l2 * (l1 * s1 + l2) * s12 + d2 * l2**2 * s12                                                        # (16)
    p32 = l2 * (l1 * c1 + l2 * c12) * s12                                                                          # (17)
    return np.stack([np.stack([p11, p12], -1), np.stack([p21, p22], -1), np.stack([p31, p32], -1)], -2)


def payload_torque(psi_values, M, B, K):
    """Eqn 11: tau_m,i = M Psi_1i + B Psi_2i + K Psi_3i [N m], shape (..., 2)."""
    p = np.stack(np.broadcast_arrays(*(np.asarray(v, float) for v in (M, B, K))), -1)
    return np.einsum("...j,...ji->...i", p, psi_values)


def arm_inverse_dynamics(q, qd, qdd, arm):
    """tau_idm of eqn 10: the bare arm's inverse dynamics (..., 2) [N m], no payload.

    ``arm`` is an ArmParams. Standard planar two-link rigid-body dynamics with each link's
    centre of mass on its axis (checked against mj_inverse by `manip verify`).
    """
    c2, s2 = np.cos(np.asarray(q, float)[..., 1]), np.sin(np.asarray(q, float)[..., 1])
    qd, qdd = np.asarray(qd, float), np.asarray(qdd, float)
    a = arm.I1 + arm.m1 * arm.r1**2 + arm.I2 + arm.m2 * (arm.l1**2 + arm.r2**2)
    b = arm.m2 * arm.l1 * arm.r2
    d = arm.I2 + arm.m2 * arm.r2**2
    m11, m12, h = a + 2 * b * c2, d + b * c2, b * s2
    t1 = m11 * qdd[..., 0] + m12 * qdd[..., 1] - h * (2 * qd[..., 0] * qd[..., 1] + qd[..., 1] ** 2)
    t2 = m12 * qdd[..., 0] + d * qdd[..., 1] + h * qd[..., 0] ** 2
    return np.stack([t1, t2], -1)


@dataclass(frozen=True)
class ArmParams:
    """Geometry and inertia of the bare two-link arm (models/two_link_arm.xml)."""

    l1: float  # link 1 length [m]
    l2: float  # link 2 length, elbow to tip [m]
    m1: float  # link masses [kg]
    m2: float
    r1: float  # joint to link centre of mass [m]
    r2: float
    I1: float  # link inertia about its centre of mass, z axis [kg m^2]
    I2: float


def arm_params(model, prefix: str = "m0/") -> ArmParams:
    """Read ArmParams from a compiled arm MjModel (member ``prefix`` of a batch)."""
    body = lambda n: model.body(prefix + n)  # noqa: E731
    l1 = float(body("link2").pos[0])
    l2 = float(model.site(prefix + "tip").pos[0])
    b1, b2 = body("link1"), body("link2")
    for b in (b1, b2):
        if abs(b.ipos[1]) > 1e-12 or abs(b.ipos[2]) > 1e-12:
            raise ValueError(f"{b.name}: centre of mass off the link axis, {b.ipos}")
    # body_inertia is about principal axes (body_iquat); with a diagonal inertial it is z.
    return ArmParams(l1, l2, float(b1.mass[0]), float(b2.mass[0]), float(b1.ipos[0]), float(b2.ipos[0]),
                     float(b1.inertia[2]), float(b2.inertia[2]))
