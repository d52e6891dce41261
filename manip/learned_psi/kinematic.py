"""Psi experts with the structure of a point payload at the tip, built on a learned tip
kinematics, compiled (manip.learned_psi.experts.KinematicExperts is the torch twin).

The experts learn only the tip's position x^(q) = W2 f(W1 z + b1) + b2, z = (q - center) / std,
and take J^ and J'^ q' as its closed-form derivatives, so that M J^T (J q'' + J' q'),
B J^T e_x e_x^T J q' and K J^T e_x x keep the form eqns 10-11 give them; a scale per parameter
(``scale``) is fixed by one calibration object. Why this form: docs/architecture.md, "Learned tip
kinematics"; what it reaches: docs/learned-psi.md.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np


class Kinematics(NamedTuple):
    """The learned tip kinematics of every seed (KinematicExperts' parameters and buffers)."""

    W1: np.ndarray      # (N, H, nd)
    b1: np.ndarray      # (N, H)
    W2: np.ndarray      # (N, 2, H) tip x, y [m]
    b2: np.ndarray      # (N, 2)
    scale: np.ndarray   # (N, 3) per parameter M, B, K: the expert's unit (1 until calibrated)
    center: np.ndarray  # (nd,) joint angles the input is centred on [rad]
    std: np.ndarray     # (nd,) and scaled by [rad]
    sine: bool          # the hidden layer's activation: sin (else tanh)


@numba.njit(cache=True)
def kinematic_psi(m, kin, q, v, a, est_idx, out, h):
    """out (P, nd): the experts' Psi^_j at (q, q', q'') [rad, rad/s, rad/s^2] for the estimated
    parameters est_idx (0 M, 1 B, 2 K), module doc. h (3, H) is scratch."""
    H, nd = kin.W1.shape[1], kin.W1.shape[2]
    x0 = kin.b2[m, 0]
    jv0, jv1, jdv0, jdv1, ja0, ja1 = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    for i in range(H):
        s = kin.b1[m, i]
        r = 0.0
        for d in range(nd):
            s += kin.W1[m, i, d] * (q[d] - kin.center[d]) / kin.std[d]
            r += kin.W1[m, i, d] * v[d] / kin.std[d]
        if kin.sine:  # f, f' and f'' r^2 (the J' q' term)
            t, g = math.sin(s), math.cos(s)
            c = -t * r * r
        else:
            t = math.tanh(s)
            g = 1.0 - t * t
            c = -2.0 * t * g * r * r
        h[0, i], h[1, i] = t, g
        ra = 0.0
        for d in range(nd):
            ra += kin.W1[m, i, d] * a[d] / kin.std[d]
        x0 += kin.W2[m, 0, i] * t
        jv0 += kin.W2[m, 0, i] * g * r
        jv1 += kin.W2[m, 1, i] * g * r
        jdv0 += kin.W2[m, 0, i] * c
        jdv1 += kin.W2[m, 1, i] * c
        ja0 += kin.W2[m, 0, i] * g * ra
        ja1 += kin.W2[m, 1, i] * g * ra
    for d in range(nd):
        j0, j1 = 0.0, 0.0  # column d of J^
        for i in range(H):
            w = h[1, i] * kin.W1[m, i, d] / kin.std[d]
            j0 += kin.W2[m, 0, i] * w
            j1 += kin.W2[m, 1, i] * w
        for p in range(est_idx.shape[0]):
            k = est_idx[p]
            if k == 0:
                val = j0 * (ja0 + jdv0) + j1 * (ja1 + jdv1)
            elif k == 1:
                val = j0 * jv0
            else:
                val = j0 * x0
            out[p, d] = kin.scale[m, k] * val


@numba.njit(cache=True)
def kinematic_regressor(m, kin, q, v, est_idx, G, Y, h, zero, e):
    """The experts as the weak form reads a payload's regressor (manip.estimators.weakform.sample_terms):
    G (1, nd, nd) the mass matrix of M, s_M J^T J, and Y (3, nd) the torques without acceleration
    at (q, q') [rad, rad/s], s_M J^T J' q', s_B J_x^T J_x q', s_K J_x^T x_x. est_idx: 0, 1, 2 (M, B, K
    estimated); h (3, H), zero and e (nd) scratch."""
    nd = q.shape[0]
    for i in range(nd):
        zero[i] = 0.0
    for i in range(nd):  # column i of J^T J: Psi^_M at q'' = e_i, q' = 0
        for k in range(nd):
            e[k] = 1.0 if k == i else 0.0
        kinematic_psi(m, kin, q, zero, e, est_idx, Y, h)
        for d in range(nd):
            G[0, d, i] = Y[0, d]
    kinematic_psi(m, kin, q, v, zero, est_idx, Y, h)


@numba.njit(cache=True)
def experts_forward(m, xp, f, hh, ps):
    """Learned Psi experts (Fig. 14): per parameter a tanh MLP of the trajectory features f."""
    P, He, F, nd = xp.A1.shape[1], xp.A1.shape[2], xp.A1.shape[3], xp.A2.shape[2]
    for p in range(P):
        for i in range(He):
            a = xp.a1[m, p, i]
            for q in range(F):
                a += xp.A1[m, p, i, q] * f[q]
            hh[p, i] = math.tanh(a)
        for d in range(nd):
            a = xp.a2[m, p, d]
            for i in range(He):
                a += xp.A2[m, p, d, i] * hh[p, i]
            ps[p, d] = a


@numba.njit(cache=True)
def experts_learn(m, xp, f, hh, est, u_fb, rate):
    """Feedback-error-learning of the Psi experts: d u_ff / d Psi_p,d = p_hat_p."""
    P, He, F, nd = xp.A1.shape[1], xp.A1.shape[2], xp.A1.shape[3], xp.A2.shape[2]
    for p in range(P):
        ph = est[p]
        for i in range(He):
            back = 0.0
            for d in range(nd):
                back += xp.A2[m, p, d, i] * u_fb[d] * ph
            dh = rate * back * (1.0 - hh[p, i] * hh[p, i])
            xp.a1[m, p, i] += dh
            for q in range(F):
                xp.A1[m, p, i, q] += dh * f[q]
        for d in range(nd):
            g = rate * u_fb[d] * ph
            xp.a2[m, p, d] += g
            for i in range(He):
                xp.A2[m, p, d, i] += g * hh[p, i]
