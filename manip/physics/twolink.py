"""Two-link arm kinematics, the payload preprocessing Psi (eqns 10-17), and the printed errata.

Convention (Fig. 15 is not reproduced in the text, so we state ours): theta1 from the world
+x axis, theta2 from link 1, counter-clockwise positive; tip
x = l1 cos t1 + l2 cos(t1+t2), y = l1 sin t1 + l2 sin(t1+t2). Lengths [m], angles [rad],
angular velocities [rad/s], accelerations [rad/s^2]. Psi_1i [kg^-1 N m = m^2/s^2],
Psi_2i [m^2/s], Psi_3i [m^2]: M Psi_1i + B Psi_2i + K Psi_3i is a torque [N m].

Arrays broadcast over leading axes; q, qd, qdd have shape (..., 2).

Objects with shape (issue 31): the rigid payload's regressor, six rows linear in
theta = (M, M cx, M cy, I, B, K) (manip.physics.payloads.RIGID_PARAMS). The derivation:
  The payload is a rigid body fixed in the hand's frame (link 2's frame at the tip, x along link 2),
  its centre of mass at c = (cx, cy) in that frame, mass M, inertia I_com about its centre of mass
  (axis z). With phi = q1 + q2 the hand's angle, R = R(phi) the rotation by phi, S = [[0, -1], [1, 0]]
  (S R = dR/dphi), x the tip (eqn 10's) and J its Jacobian, the centre of mass is at
      p   = x + R c
      p'  = J q' + phi' S R c                            (phi' = q1' + q2')
      p'' = J q'' + J' q' + phi'' S R c - phi'^2 R c     (S S = -1)
  and its Jacobian is J_c = J + (S R c) [1, 1] (dphi/dq_i = 1). The body's angular velocity is
  phi' about z, so its rotational Jacobian is [1, 1] and the gyroscopic term w x I_com w vanishes in
  the plane. The torque the payload needs (Newton-Euler projected on the joints) is
      tau = J_c^T M p'' + [1, 1]^T I_com phi''  +  J^T e_x (B x_x' + K x_x)      (the spring at the tip)
  Write u = S R c and w = R c; u.w = 0 (S is skew and commutes with R), u.u = |c|^2, so
      J_c^T M p'' = M J^T a + J^T (phi'' S R - phi'^2 R) (M c) + [1, 1]^T (S R (M c)).a + [1, 1]^T M |c|^2 phi''
  with a = J q'' + J' q' the tip's acceleration. With r = R e_x = (cos phi, sin phi) and
  n = R e_y = S r = (-sin phi, cos phi) (the hand's axes in the world; S n = -r):
      tau = M Psi_M + (M cx) Psi_cx + (M cy) Psi_cy + I Psi_I + B Psi_B + K Psi_K,
      Psi_M  = J^T a                                             (psi's row 0, eqns 12, 15)
      Psi_cx = J^T (phi'' n - phi'^2 r) + (n.a) [1, 1]           (psi_com_x)
      Psi_cy = J^T (-phi'' r - phi'^2 n) - (r.a) [1, 1]          (psi_com_y)
      Psi_I  = phi'' [1, 1]                                      (psi_inertia)
      Psi_B, Psi_K as for a point mass                           (psi's rows 1, 2, eqns 13-17)
  where I = I_com + M (cx^2 + cy^2) is the inertia about the hand's axis (parallel axes): the
  M |c|^2 phi'' of the translation and the I_com phi'' of the rotation merge into one term, so theta
  enters linearly and a point mass (c = 0, I_com = 0) leaves Psi_M, Psi_B, Psi_K. Units: Psi_cx, Psi_cy
  [m/s^2] (times kg m gives N m), Psi_I [1/s^2] (times kg m^2). rigid_payload_torque_direct evaluates the
  unexpanded J_c^T M p'' + [1, 1]^T I_com phi'' for the check; `manip verify` compares with mj_inverse.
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
    p11 = (a1 * (l1**2 + l2**2 + 2 * l1 * l2 * c2) + a2 * (l2**2 + l1 * l2 * c2)
           - (2 * d1 + d2) * d2 * l1 * l2 * s2)                                # (12)
    p21 = (d1 * (l1 * s1 + l2 * s12) + d2 * l2 * s12) * (l1 * s1 + l2 * s12)   # (13)
    p31 = (l1 * c1 + l2 * c12) * (l1 * s1 + l2 * s12)                          # (14)
    p12 = a1 * (l2**2 + 2 * l1 * l2 * c2) + a2 * l2**2 - d1**2 * l1 * l2 * s2  # (15)
    p22 = d1 * l2 * (l1 * s1 + l2) * s12 + d2 * l2**2 * s12                    # (16)
    p32 = l2 * (l1 * c1 + l2 * c12) * s12                                      # (17)
    return np.stack([np.stack([p11, p12], -1), np.stack([p21, p22], -1), np.stack([p31, p32], -1)], -2)


def payload_torque(psi_values, M, B, K):
    """Eqn 11: tau_m,i = M Psi_1i + B Psi_2i + K Psi_3i [N m], shape (..., 2)."""
    p = np.stack(np.broadcast_arrays(*(np.asarray(v, float) for v in (M, B, K))), -1)
    return np.einsum("...j,...ji->...i", p, psi_values)


def hand_axes(q):
    """The hand's axes in the world, r = (cos phi, sin phi) (along link 2) and n = (-sin phi, cos phi),
    phi = q1 + q2; each (..., 2) [1]."""
    _, _, _, _, c12, s12 = _angles(q)
    return np.stack([c12, s12], -1), np.stack([-s12, c12], -1)


def _hand_rates(qd, qdd):
    """phi' = q1' + q2' [rad/s] and phi'' = q1'' + q2'' [rad/s^2], each (...)."""
    qd, qdd = np.asarray(qd, float), np.asarray(qdd, float)
    return qd[..., 0] + qd[..., 1], qdd[..., 0] + qdd[..., 1]


def _jt(J, f):
    """J^T f for J (..., 2, 2), f (..., 2)."""
    return np.einsum("...ji,...j->...i", J, f)


def psi_com_x(q, qd, qdd, l1, l2):
    """Regressor of M cx (..., 2) [m/s^2]: J^T (phi'' n - phi'^2 r) + (n . a) [1, 1], with a the tip's
    acceleration and r, n the hand's axes (module docstring)."""
    r, n = hand_axes(q)
    w, dw = _hand_rates(qd, qdd)
    a = tip_acceleration(q, qd, qdd, l1, l2)
    f = dw[..., None] * n - (w**2)[..., None] * r
    return _jt(jacobian(q, l1, l2), f) + np.sum(n * a, -1)[..., None]


def psi_com_y(q, qd, qdd, l1, l2):
    """Regressor of M cy (..., 2) [m/s^2]: J^T (-phi'' r - phi'^2 n) - (r . a) [1, 1] (module docstring)."""
    r, n = hand_axes(q)
    w, dw = _hand_rates(qd, qdd)
    a = tip_acceleration(q, qd, qdd, l1, l2)
    f = -dw[..., None] * r - (w**2)[..., None] * n
    return _jt(jacobian(q, l1, l2), f) - np.sum(r * a, -1)[..., None]


def psi_inertia(qdd):
    """Regressor of I, the payload's inertia about the hand's axis (..., 2) [1/s^2]: phi'' [1, 1]
    (it depends on the joint accelerations alone)."""
    qdd = np.asarray(qdd, float)
    dw = qdd[..., 0] + qdd[..., 1]
    return np.stack([dw, dw], -1)


def psi_rigid(q, qd, qdd, l1, l2):
    """The rigid payload's regressor (..., 6, 2): rows (M, M cx, M cy, I, B, K) of RIGID_PARAMS, so that
    the payload needs theta . Psi [N m] (rigid_payload_torque). Rows 0, 4, 5 are psi's rows 0, 1, 2."""
    ps = psi(q, qd, qdd, l1, l2)
    rows = (ps[..., 0, :], psi_com_x(q, qd, qdd, l1, l2), psi_com_y(q, qd, qdd, l1, l2), psi_inertia(qdd),
            ps[..., 1, :], ps[..., 2, :])
    return np.stack(np.broadcast_arrays(*rows), -2)


def rigid_payload_torque(psi_values, theta):
    """tau_m,i = sum_j theta_j Psi_ji [N m], (..., 2), for Psi (..., 6, 2) of psi_rigid and theta (..., 6)
    = (M [kg], M cx [kg m], M cy [kg m], I [kg m^2], B [N s/m], K [N/m])."""
    return np.einsum("...j,...ji->...i", np.asarray(theta, float), psi_values)


def rigid_payload_torque_direct(q, qd, qdd, M, B, K, cx, cy, I_com, l1, l2):
    """The rigid payload's torque unexpanded (..., 2) [N m]: J_c^T M p'' + [1, 1]^T I_com phi'' +
    J^T e_x (B x_x' + K x_x), with p = x + R(phi) c the centre of mass and J_c = J + (S R c) [1, 1]
    (module docstring). M [kg], B, K, cx, cy [m], I_com [kg m^2] broadcast over (...)."""
    r, n = hand_axes(q)
    w, dw = _hand_rates(qd, qdd)
    cx, cy, M, I_com = (np.asarray(v, float)[..., None] for v in (cx, cy, M, I_com))
    rc = cx * r + cy * n                 # R c
    src = cx * n - cy * r                # S R c
    J = jacobian(q, l1, l2)
    Jc = J + src[..., :, None]           # each column gains S R c
    pdd = tip_acceleration(q, qd, qdd, l1, l2) + dw[..., None] * src - (w**2)[..., None] * rc
    spring = payload_torque_cartesian(q, qd, qdd, 0.0, B, K, l1, l2)
    return _jt(Jc, M * pdd) + I_com * dw[..., None] + spring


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
