"""The adaptive rungs, compiled: Slotine and Li's adaptive control law and its composite
adaptation (rungs ``adaptive`` and ``composite``). They command through their own law, not
eqn 11, and adapt at every sample, in learning and in the test alike."""
from __future__ import annotations

import numba

from ..physics.dynamics import bare_torque, payload_regressor


@numba.njit(cache=True)
def slotine_li_command(xd, lam, body, known, est_idx, q, v, est, Y, tau0, vr, ar, s, u_ff):
    """Slotine and Li's feedforward at the measured state (q, v) for the desired xd (nd, 3) of
    (x'', x', x): reference velocity q_r' = q_d' - Lambda (q - q_d) and acceleration
    q_r'' = q_d'' - Lambda (q' - q_d'), u_ff = H(q) q_r'' + C(q, q') q_r' + Y(q, q', q_r', q_r'') p
    (known and estimated p); and the sliding variable s = (q' - q_d') + Lambda (q - q_d). Their
    -K_d s is our PD law. Y (3, nd), tau0, vr, ar (nd) are scratch."""
    nd = q.shape[0]
    for d in range(nd):
        e, ed = q[d] - xd[d, 2], v[d] - xd[d, 1]
        vr[d] = xd[d, 1] - lam[d] * e
        ar[d] = xd[d, 0] - lam[d] * ed
        s[d] = ed + lam[d] * e
    payload_regressor(body, q, v, vr, ar, Y)
    bare_torque(body, q, v, vr, ar, tau0)
    for d in range(nd):
        a = tau0[d]
        for i in range(3):
            a += known[i] * Y[i, d]
        for p in range(est.shape[0]):
            a += est[p] * Y[est_idx[p], d]
        u_ff[d] = a


@numba.njit(cache=True)
def prediction_error(phi, y, est, e):
    """e (nd): the newest sample's payload torque predicted by the estimate (phi (P, nd): its Psi
    at the measured state), minus the measured y (nd)."""
    P, nd = phi.shape[0], phi.shape[1]
    for d in range(nd):
        a = -y[d]
        for p in range(P):
            a += est[p] * phi[p, d]
        e[d] = a


@numba.njit(cache=True)
def adapt(composite_on, kd_mean, composite, dt, gamma, top, est_idx, phi, y, Y, s, est, e, out):
    """One Euler step of p_hat' = -Gamma (K_d Y^T s + composite W^T e), projected onto [0, top],
    into out (P): Slotine and Li's adaptation law, and with ``composite_on`` their composite
    adaptation, whose prediction error e is the newest sample's payload torque (W = phi, Psi at
    the measured state; y its measured torque)."""
    P, nd = est.shape[0], s.shape[0]
    if composite_on:
        prediction_error(phi, y, est, e)
    for p in range(P):
        g = 0.0
        for d in range(nd):
            g += kd_mean * Y[est_idx[p], d] * s[d]
            if composite_on:
                g += composite * phi[p, d] * e[d]
        out[p] = min(max(est[p] - dt * gamma[p] * g, 0.0), top[p])
