"""Compiled per-sample dynamics of the cart and the two-link arm, for the closed loops of
scheme 2: the payload regressor (Psi at a measured state, and Slotine and Li's regressor at
reference signals), the rigid payload's six-parameter regressor (objects with shape, issue 31) and the
bare plant's torque. One sample, scalars in, small arrays out.

The numpy functions of `manip.physics.twolink` are the reference (checked against mj_inverse by
`manip verify`); tests/test_dynamics.py ties these to them.

A `Body` describes the plant: ``arm`` 0 (cart, one dof, no bare dynamics: the cart is its
payload) or 1 (two-link arm, joint angles [rad]), link lengths [m], and the arm's inertia
constants a, b, d [kg m^2] of H(q) = [[a + 2 b cos q2, d + b cos q2], [d + b cos q2, d]].
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from . import twolink


class Body(NamedTuple):
    arm: int      # 0 cart, 1 two-link arm
    l1: float     # link lengths [m] (arm)
    l2: float
    a: float      # inertia constants [kg m^2] (arm)
    b: float
    d: float


def body_of(model: str, arm: twolink.ArmParams | None = None) -> Body:
    """The Body of the packaged cart, or of the arm with ArmParams ``arm``."""
    if model == "cart":
        return Body(0, 0.0, 0.0, 0.0, 0.0, 0.0)
    a = arm.I1 + arm.m1 * arm.r1**2 + arm.I2 + arm.m2 * (arm.l1**2 + arm.r2**2)
    return Body(1, arm.l1, arm.l2, a, arm.m2 * arm.l1 * arm.r2, arm.I2 + arm.m2 * arm.r2**2)


@numba.njit(cache=True)
def payload_regressor(body, q, v, vr, ar, out):
    """out (3, ndof): the payload's torque per unit M, B and K, so that the payload needs
    M out[0] + B out[1] + K out[2] [N or N m].

    Arm: out[0] = J^T (J ar + J'(q, v) vr), out[1] = J^T e_x e_x^T J vr, out[2] = J^T e_x x(q),
    with J the tip Jacobian at q, J' its time derivative along the measured velocity v, x the tip.
    With vr = v and ar = q'' this is Psi(q, q', q'') of eqns 11-17 (eqn 10's payload terms);
    with Slotine and Li's reference signals vr = q_r', ar = q_r'' it is their regressor Y of the
    payload, whose mass part M J^T J, M J^T J' keeps d/dt H - 2 C skew-symmetric.
    Cart: (ar, vr, q)."""
    if body.arm == 0:
        out[0, 0], out[1, 0], out[2, 0] = ar[0], vr[0], q[0]
        return
    l1, l2 = body.l1, body.l2
    c1, s1 = math.cos(q[0]), math.sin(q[0])
    c12, s12 = math.cos(q[0] + q[1]), math.sin(q[0] + q[1])
    w12 = v[0] + v[1]
    j00, j01 = -l1 * s1 - l2 * s12, -l2 * s12  # J: rows x, y; columns joints
    j10, j11 = l1 * c1 + l2 * c12, l2 * c12
    dj00, dj01 = -l1 * c1 * v[0] - l2 * c12 * w12, -l2 * c12 * w12  # J' along v
    dj10, dj11 = -l1 * s1 * v[0] - l2 * s12 * w12, -l2 * s12 * w12
    ax = j00 * ar[0] + j01 * ar[1] + dj00 * vr[0] + dj01 * vr[1]
    ay = j10 * ar[0] + j11 * ar[1] + dj10 * vr[0] + dj11 * vr[1]
    vx = j00 * vr[0] + j01 * vr[1]
    x = l1 * c1 + l2 * c12
    out[0, 0], out[0, 1] = j00 * ax + j10 * ay, j01 * ax + j11 * ay
    out[1, 0], out[1, 1] = j00 * vx, j01 * vx
    out[2, 0], out[2, 1] = j00 * x, j01 * x


@numba.njit(cache=True)
def rigid_regressor(body, q, v, vr, ar, out):
    """out (6, ndof): the rigid payload's torque per unit of each of (M, M cx, M cy, I, B, K) (RIGID_PARAMS
    of manip.physics.payloads), so that it needs theta . out [N or N m]; rows 0, 4, 5 are
    payload_regressor's rows 0, 1, 2 (the point mass), bit for bit.

    Arm (the derivation: manip.physics.twolink's module docstring), with phi = q1 + q2, the hand's axes
    r = (cos phi, sin phi), n = (-sin phi, cos phi), the reference rates w_r = vr1 + vr2, dw_r = ar1 + ar2,
    the measured w = v1 + v2, and a_r = J ar + J'(q, v) vr:
      out[1] = J^T (dw_r n - w w_r r) + (n . a_r) [1, 1]      (M cx)
      out[2] = J^T (-dw_r r - w w_r n) - (r . a_r) [1, 1]     (M cy)
      out[3] = dw_r [1, 1]                                     (I about the hand's axis)
    This is the regressor of H_p(q) ar + C_p(q, v) vr with H_p = M J_c^T J_c + I_com [1, 1]^T [1, 1] and
    C_p = M J_c^T J_c'(q, v), J_c the centre of mass's Jacobian, so d/dt H - 2 C stays skew-symmetric;
    with vr = v, ar = q'' it is twolink.psi_rigid. Cart: (ar, 0, 0, 0, vr, q) (a sliding body has no
    rotation, so its shape does nothing)."""
    payload_regressor(body, q, v, vr, ar, out[3:])  # rows M, B, K into 3, 4, 5
    for i in range(out.shape[1]):
        out[0, i] = out[3, i]
        out[1, i], out[2, i], out[3, i] = 0.0, 0.0, 0.0
    if body.arm == 0:
        return
    l1, l2 = body.l1, body.l2
    c1, s1 = math.cos(q[0]), math.sin(q[0])
    c12, s12 = math.cos(q[0] + q[1]), math.sin(q[0] + q[1])
    w, wr, dwr = v[0] + v[1], vr[0] + vr[1], ar[0] + ar[1]
    j00, j01 = -l1 * s1 - l2 * s12, -l2 * s12  # J: rows x, y; columns joints
    j10, j11 = l1 * c1 + l2 * c12, l2 * c12
    ax = j00 * ar[0] + j01 * ar[1] - l1 * c1 * v[0] * vr[0] - l2 * c12 * w * wr  # a_r = J ar + J'(v) vr
    ay = j10 * ar[0] + j11 * ar[1] - l1 * s1 * v[0] * vr[0] - l2 * s12 * w * wr
    fx, fy = -dwr * s12 - w * wr * c12, dwr * c12 - w * wr * s12  # dw_r n - w w_r r
    na = -s12 * ax + c12 * ay
    out[1, 0], out[1, 1] = j00 * fx + j10 * fy + na, j01 * fx + j11 * fy + na
    fx, fy = -dwr * c12 + w * wr * s12, -dwr * s12 - w * wr * c12  # -dw_r r - w w_r n
    ra = c12 * ax + s12 * ay
    out[2, 0], out[2, 1] = j00 * fx + j10 * fy - ra, j01 * fx + j11 * fy - ra
    out[3, 0], out[3, 1] = dwr, dwr


@numba.njit(cache=True)
def bare_torque(body, q, v, vr, ar, out):
    """out (ndof): H(q) ar + C(q, v) vr [N m], the bare arm without its payload, with C the
    Coriolis matrix b sin q2 [[-v2, -(v1 + v2)], [v1, 0]] (d/dt H - 2 C is skew-symmetric).
    With vr = v, ar = q'' it is tau_idm of eqn 10. Cart: 0 (the cart's only mass is its payload)."""
    if body.arm == 0:
        out[0] = 0.0
        return
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    h11, h12 = body.a + 2.0 * body.b * c2, body.d + body.b * c2
    h = body.b * s2
    out[0] = h11 * ar[0] + h12 * ar[1] - h * v[1] * vr[0] - h * (v[0] + v[1]) * vr[1]
    out[1] = h12 * ar[0] + body.d * ar[1] + h * v[0] * vr[0]


def payload_regressor_np(body: Body, q, v, vr, ar) -> np.ndarray:
    """payload_regressor for one sample from Python: (3, ndof)."""
    out = np.empty((3, len(q)))
    payload_regressor(body, *(np.asarray(x, float) for x in (q, v, vr, ar)), out)
    return out


@numba.njit(cache=True)
def regressor(rigid, body, q, v, vr, ar, out):
    """The payload's regressor at (q, v, vr, ar) into out: the rigid payload's six rows
    (rigid_regressor) or the point payload's three (payload_regressor)."""
    if rigid:
        rigid_regressor(body, q, v, vr, ar, out)
    else:
        payload_regressor(body, q, v, vr, ar, out)


def inertial_rows(rigid: bool) -> int:
    """How many of the regressor's rows carry an acceleration (come first): the point payload's M;
    the rigid payload's M, M cx, M cy, I. B and K follow."""
    return 4 if rigid else 1


def rigid_regressor_np(body: Body, q, v, vr, ar) -> np.ndarray:
    """rigid_regressor for one sample from Python: (6, ndof)."""
    out = np.empty((6, len(q)))
    rigid_regressor(body, *(np.asarray(x, float) for x in (q, v, vr, ar)), out)
    return out


def bare_torque_np(body: Body, q, v, vr, ar) -> np.ndarray:
    """bare_torque for one sample from Python: (ndof,)."""
    out = np.empty(len(q))
    bare_torque(body, *(np.asarray(x, float) for x in (q, v, vr, ar)), out)
    return out
