"""Estimators that integrate evidence from the measured payload torque, compiled.

Every completed sample k gives nd equations y_k = Phi_k^T p (the measured payload torque on the
analytic Psi of the measured state), solved for in units of ``unit`` = 1 / RMS(Psi_j), so that a
sample's statistics S_k = Phi~_k Phi~_k^T and c_k = Phi~_k y_k weigh M, B and K alike. Least
squares over the last R samples (`window_solve`), and the history network
(`history_forward`): a regularised, weighted least-squares solve over blocks of ``tap`` samples,
p~ = (Lambda + sum_b w_b S_b)^-1 (Lambda p~0 + sum_b w_b c_b), whose memory kernel w_b = exp(theta_b)
and prior precision Lambda learn by feedback-error-learning (`history_learn_fel`) and the
payload-torque prediction error (`history_learn_prediction`).

The design in full: docs/architecture.md, "The history network's evidence".
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

PIVOT_TOL = 1e-10  # a Jacobi-scaled pivot below this: the equations are not of full rank
FLOOR = 1e-8      # history_learn_prediction: relative mean square error below which the log loss flattens
RMS_DECAY = 0.99   # history_step: the mean square of the gradient forgets with a time constant of 100 blocks


class Evidence(NamedTuple):
    """The history network's learned weights, per seed (manip.scheme2.networks.HistoryNetwork)."""

    theta: np.ndarray     # (N, B) log weight of each complete block, newest first
    log_prec: np.ndarray  # (N, P) log prior precision, per unit^2
    grad: np.ndarray      # (N, B + P) ascent direction on (theta, log_prec) summed over the block being filled
    msq: np.ndarray       # (N, B + P) running mean square of the block gradients (history_step)


class Space(NamedTuple):
    """What the solvers read of a run's settings (manip.kernels.state.Consts), passed on
    its own: every array of a tuple passed to a compiled call is reference-counted on the way in
    and out, and Consts holds twenty."""

    unit: np.ndarray   # (P,) 1 / RMS(Psi_j): the solvers work in p / unit
    top: np.ndarray    # (P,) upper bound of each estimate [bottom, top]
    prior: np.ndarray  # (P,) the history network's prior mean, in units
    tap: int           # samples per history block
    horizon: int       # history: blocks over which the prediction error is measured
    bottom: np.ndarray  # (P,) lower bound of each estimate: 0, or below 0 for a centre of mass's moment M cx


@numba.njit(cache=True)
def space_of(c) -> Space:
    """The Space of a Consts."""
    return Space(c.unit, c.top, c.prior, c.tap, c.horizon, c.bottom)


class Solve(NamedTuple):
    """Scratch of one solve, kept for the gradient."""

    A: np.ndarray    # (P, P) the normal matrix
    r: np.ndarray    # (P,) right-hand side
    L: np.ndarray    # (P, P) Cholesky factor of D A D, D = diag(A)^-1/2
    dsc: np.ndarray  # (P,) D
    pt: np.ndarray   # (P,) the solution p~ (before clipping)
    w: np.ndarray    # (B,) block weights exp(theta)
    idx: np.ndarray  # (B,) int: the rows of the evidence each weight multiplies (ring slots of blocks, or items)


@numba.njit(cache=True)
def sample_stats(phi, y, unit, out):
    """out = (S, c, yy) of one sample, S row-major: S_pq = sum_d Phi~_pd Phi~_qd,
    c_p = sum_d Phi~_pd y_d, yy = sum_d y_d^2."""
    P, nd = phi.shape
    for p in range(P):
        for q in range(P):
            a = 0.0
            for d in range(nd):
                a += phi[p, d] * phi[q, d]
            out[p * P + q] = a * unit[p] * unit[q]
        a = 0.0
        for d in range(nd):
            a += phi[p, d] * y[d]
        out[P * P + p] = a * unit[p]
    a = 0.0
    for d in range(nd):
        a += y[d] * y[d]
    out[P * P + P] = a


@numba.njit(cache=True)
def window_push(window, total, s, stats):
    """Sample s into the sliding window (R, Q) ring and its running sum total (Q), summed
    afresh once per turn of the ring so that rounding in the running sum cannot build up."""
    R, Q = window.shape
    slot = s % R
    for i in range(Q):
        if s >= R:
            total[i] -= window[slot, i]
        window[slot, i] = stats[i]
        total[i] += stats[i]
    if slot == R - 1:
        for i in range(Q):
            a = 0.0
            for r in range(R):
                a += window[r, i]
            total[i] = a


@numba.njit(cache=True)
def block_push(blocks, s, tap, stats):
    """Sample s into its block: blocks of ``tap`` samples in a ring of B + horizon + 1 slots
    (the blocks the network sees now, those it saw ``horizon`` blocks ago, and the one being filled)."""
    n, Q = blocks.shape
    slot = (s // tap) % n
    for i in range(Q):
        if s % tap == 0:  # a new block starts: its slot held the oldest block
            blocks[slot, i] = 0.0
        blocks[slot, i] += stats[i]


@numba.njit(cache=True)
def cholesky(sol) -> bool:
    """Factor D A D = L L^T with D = diag(A)^-1/2; False if A is not of full rank."""
    P = sol.A.shape[0]
    for i in range(P):
        if not sol.A[i, i] > 0.0:
            return False
        sol.dsc[i] = 1.0 / math.sqrt(sol.A[i, i])
    for i in range(P):
        for jj in range(i + 1):
            a = sol.A[i, jj] * sol.dsc[i] * sol.dsc[jj]
            for kk in range(jj):
                a -= sol.L[i, kk] * sol.L[jj, kk]
            if i == jj:
                if not a > PIVOT_TOL:
                    return False
                sol.L[i, i] = math.sqrt(a)
            else:
                sol.L[i, jj] = a / sol.L[jj, jj]
    return True


@numba.njit(cache=True)
def cho_solve(sol, b, x):
    """x = A^-1 b with the factor of `cholesky`."""
    P = b.shape[0]
    for i in range(P):  # L z = D b
        a = b[i] * sol.dsc[i]
        for kk in range(i):
            a -= sol.L[i, kk] * x[kk]
        x[i] = a / sol.L[i, i]
    for i in range(P - 1, -1, -1):  # L^T (D^-1 x) = z
        a = x[i]
        for kk in range(i + 1, P):
            a -= sol.L[kk, i] * x[kk]
        x[i] = a / sol.L[i, i]
    for i in range(P):
        x[i] *= sol.dsc[i]


@numba.njit(cache=True)
def _clip_to_estimate(sol, sp, est):
    for p in range(est.shape[0]):
        est[p] = min(max(sp.unit[p] * sol.pt[p], sp.bottom[p]), sp.top[p])


@numba.njit(cache=True)
def window_solve(total, sp, sol, est) -> bool:
    """Least squares over the window: est = unit (sum S)^-1 sum c, clipped to [0, top];
    False (est untouched) while the window's equations are not of full rank."""
    P = est.shape[0]
    for p in range(P):
        for q in range(P):
            sol.A[p, q] = total[p * P + q]
        sol.r[p] = total[P * P + p]
    if not cholesky(sol):
        return False
    cho_solve(sol, sol.r, sol.pt)
    _clip_to_estimate(sol, sp, est)
    return True


@numba.njit(cache=True)
def _slot(count, tap, n, age):
    """Ring slot of the block of ``age`` after ``count`` samples: age 0 is the block the next
    sample goes to, age 1 the newest complete one. Slots of blocks that do not exist yet hold
    zeros."""
    return ((count // tap - age) % n + n) % n


@numba.njit(cache=True)
def weighted_solve(rows, idx, theta, log_prec, sp, sol):
    """sol.pt = (Lambda + sum_b w_b S_b)^-1 (Lambda p~0 + sum_b w_b c_b) over the evidence items
    b = 0 .. B - 1, item b the row idx[b] of ``rows`` (n, Q), w_b = exp(theta_b): the history
    network's layer (module doc)."""
    B, P = theta.shape[0], log_prec.shape[0]
    for p in range(P):
        lp = math.exp(log_prec[p])
        for q in range(P):
            sol.A[p, q] = lp if p == q else 0.0
        sol.r[p] = lp * sp.prior[p]
    for b in range(B):
        w = math.exp(theta[b])
        sol.w[b] = w
        item = rows[idx[b]]
        for p in range(P):
            for q in range(P):
                sol.A[p, q] += w * item[p * P + q]
            sol.r[p] += w * item[P * P + p]
    cholesky(sol)  # positive definite: the prior precision is > 0
    cho_solve(sol, sol.r, sol.pt)


@numba.njit(cache=True)
def log_marginal(sol, log_prec, prior, v) -> float:
    """log p(evidence | prior), up to a constant no prior changes, of the solve in ``sol`` made
    with prior mean ``prior`` and log precision ``log_prec`` (P) over equations of noise variance
    v: -(p~0^T Lambda p~0 - r^T A^-1 r) / (2 v) - (log det A - log det Lambda) / 2, with
    Lambda = v times the prior's precision (manip.estimators.weakform.prior_log_precision)."""
    q, ld = 0.0, 0.0
    for p in range(log_prec.shape[0]):
        q += math.exp(log_prec[p]) * prior[p] * prior[p] - sol.r[p] * sol.pt[p]
        ld += 2.0 * math.log(sol.L[p, p] / sol.dsc[p]) - log_prec[p]
    return -0.5 * q / v - 0.5 * ld


@numba.njit(cache=True)
def weighted_gradient(rows, idx, theta, log_prec, sp, sol, gt, weight, grad):
    """grad += weight * the ascent direction on (theta, log_prec) given gt (P), the ascent
    direction on p~ of the solve in ``sol`` over the items rows[idx], zero where the estimate is
    clipped. With v = A^-1 gt: d p~ / d theta_b = w_b A^-1 (c_b - S_b p~) and
    d p~ / d log_prec_p = Lambda_p A^-1 e_p (p~0_p - p~_p)."""
    B, P = theta.shape[0], log_prec.shape[0]
    v = np.empty(P)
    for p in range(P):
        if not sp.bottom[p] < sp.unit[p] * sol.pt[p] < sp.top[p]:
            gt[p] = 0.0
    cho_solve(sol, gt, v)
    for b in range(B):
        item = rows[idx[b]]
        a = 0.0
        for p in range(P):
            res = item[P * P + p]
            for q in range(P):
                res -= item[p * P + q] * sol.pt[q]
            a += v[p] * res
        grad[b] += weight * sol.w[b] * a
    for p in range(P):
        grad[B + p] += weight * math.exp(log_prec[p]) * v[p] * (sp.prior[p] - sol.pt[p])


@numba.njit(cache=True)
def history_solve(blocks, theta, log_prec, count, shift, sp, sol):
    """sol.pt = the history network's p~ from the B blocks of ages shift + 1 ... shift + B:
    with ``shift`` = 0 the estimate now, with ``shift`` = G the estimate it made G blocks ago.
    Their ring slots go to sol.idx, which `weighted_gradient` then reads."""
    n = blocks.shape[0]
    for b in range(theta.shape[0]):
        sol.idx[b] = _slot(count, sp.tap, n, shift + b + 1)
    weighted_solve(blocks, sol.idx, theta, log_prec, sp, sol)


@numba.njit(cache=True)
def history_forward(blocks, theta, log_prec, count, sp, sol, est):
    """The history network's estimate after ``count`` samples since the last reset (module doc)."""
    history_solve(blocks, theta, log_prec, count, 0, sp, sol)
    _clip_to_estimate(sol, sp, est)


@numba.njit(cache=True)
def history_learn_fel(blocks, theta, log_prec, count, sp, sol, g, grad):
    """Feedback-error-learning through the latest `history_forward`: g (P) = u_fb . Psi_j(desired),
    the ascent direction on the estimate (eqn 11's d u_ff / d p_hat_j times the error u_fb)."""
    P = g.shape[0]
    gt = np.empty(P)
    for p in range(P):
        gt[p] = sp.unit[p] * g[p]
    weighted_gradient(blocks, sol.idx, theta, log_prec, sp, sol, gt, 1.0, grad)


@numba.njit(cache=True)
def history_learn_prediction(blocks, theta, log_prec, count, sp, sol, weight, grad):
    """The payload-torque prediction error over the history the network sees, once per complete
    block: the estimate the network made G = sp.horizon blocks ago (from the blocks then in its
    memory) predicts the torque y of the G blocks since, with the relative mean square error
    e = sum_{b <= G} (p~^T S_b p~ - 2 c_b^T p~ + yy_b) / sum_b yy_b; grad += weight * (-d L) for
    L = log(e + FLOOR) / 2. It rewards estimates that stay right when the trajectory excites other
    directions (identification) and forgetting an object that is gone; the log makes the loss
    relative, so that the large errors just after a switch, which no estimate from before it can
    avoid, do not outweigh the small ones that decide identification."""
    n = blocks.shape[0]
    P = sp.prior.shape[0]
    history_solve(blocks, theta, log_prec, count, sp.horizon, sp, sol)
    gt = np.zeros(P)
    sq, yy = 0.0, 0.0
    for b in range(sp.horizon):
        sl = _slot(count, sp.tap, n, b + 1)
        yy += blocks[sl, P * P + P]
        sq += blocks[sl, P * P + P]
        for p in range(P):
            a = blocks[sl, P * P + p]
            sq -= 2.0 * a * sol.pt[p]
            for q in range(P):
                a -= blocks[sl, p * P + q] * sol.pt[q]
                sq += blocks[sl, p * P + q] * sol.pt[p] * sol.pt[q]
            gt[p] += a
    if not yy > 0.0:
        return
    for p in range(P):
        gt[p] /= max(sq, 0.0) + FLOOR * yy
    weighted_gradient(blocks, sol.idx, theta, log_prec, sp, sol, gt, weight, grad)


@numba.njit(cache=True)
def history_step(theta, log_prec, grad, msq, rate):
    """One normalised (RMSprop) ascent step with the gradient summed over the last block, then
    grad = 0: each weight moves by about ``rate`` per block in the direction of its gradient,
    whatever the gradient's scale (the kernel's weights and the prior's precisions differ in
    scale by orders of magnitude). msq: the running mean square of each weight's gradient."""
    B = theta.shape[0]
    for i in range(grad.shape[0]):
        g2 = grad[i] * grad[i]
        msq[i] = g2 if msq[i] == 0.0 else RMS_DECAY * msq[i] + (1.0 - RMS_DECAY) * g2
        if msq[i] > 0.0:
            step = rate * grad[i] / math.sqrt(msq[i])
            if i < B:
                theta[i] += step
            else:
                log_prec[i - B] += step
        grad[i] = 0.0


@numba.njit(cache=True)
def predict_gradient(rows, idx, target, theta, log_prec, sp, sol, weight, grad):
    """grad += weight * (-d L) for the prediction error of the solve in ``sol`` (made over
    rows[idx]) on the statistics ``target`` (Q) of torque it did not see: L = log(e + FLOOR) / 2,
    e = (p~^T S p~ - 2 c^T p~ + yy) / yy, as `history_learn_prediction` on its blocks."""
    P = sp.prior.shape[0]
    yy = target[P * P + P]
    if not yy > 0.0:
        return
    sq = yy
    gt = np.empty(P)
    for p in range(P):
        a = target[P * P + p]
        sq -= 2.0 * a * sol.pt[p]
        for q in range(P):
            a -= target[p * P + q] * sol.pt[q]
            sq += target[p * P + q] * sol.pt[p] * sol.pt[q]
        gt[p] = a
    for p in range(P):
        gt[p] /= max(sq, 0.0) + FLOOR * yy
    weighted_gradient(rows, idx, theta, log_prec, sp, sol, gt, weight, grad)
