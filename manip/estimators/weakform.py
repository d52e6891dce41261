"""Evidence from the measured q alone, for sensing with noise: the weak form of the equation of
motion over the segment since the last detected switch, and the switch detector.

Each completed sample adds its terms (``sample_terms``: the weighted equation of motion summed by
parts, so that the acceleration leaves it; a point payload's regressor M, B, K or a rigid
payload's M, M cx, M cy, I, B, K) to the segment's power moments, from which ``window_stats``
gives the equations y = sum_j p_j Phi_j of N_FUNCTIONS smooth weights (N_FUNCTIONS_RIGID for a
rigid payload) at any segment length, at a constant cost per sample. The detector (``block_end``)
tests the last DETECT_BLOCKS and DETECT_SHORT blocks once per block: the residual's square over
the variance the sensor's q error predicts, z > KAPPA declaring a switch and restarting the
segment BACK_BLOCKS blocks back (``announce_switch``: a switch told, ``switch=known``).

The derivation, the weights and the detector's variance: docs/architecture.md, "The weak form:
evidence from the measured q alone"; what it reaches: docs/noise.md.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from ..physics.dynamics import bare_torque, regressor
from . import evidence

N_FUNCTIONS = 2      # weights over the segment (a point payload's three parameters)
N_FUNCTIONS_RIGID = 4  # a rigid payload's six need more than the 2 nd equations of two (nd = 2 joints)
N_FUNCTIONS_WHITENED = 6  # the structured experts' with whitened weights (4: worse under noise, docs/learned-psi.md)
DETECT_BLOCKS = 4    # blocks of the detector's window
DETECT_SHORT = 2     # blocks of its short window, which sees a large switch sooner
REFRACTORY = 4       # blocks of a new segment before the detector tests again
KAPPA = 60.0         # detector threshold on z (z without a switch: README, "Recognition under sensor noise")
MIN_BLOCKS = 2       # window-fit: blocks of a segment before its first estimate
BACK_BLOCKS = 2      # a switch restarts the segment this many blocks before the end of the tested window
FIT_REF = 256        # samples at which the segment weights' noise factor is tabulated (it scales as (FIT_REF / n)^3)


def degree(n_functions: int) -> int:
    """The degree of the highest of n_functions weight polynomials (4 + n_functions - 1)."""
    return 3 + n_functions


def _weight_polynomials(n_functions: int = N_FUNCTIONS, whiten: bool = False) -> np.ndarray:
    """(n_functions, degree + 1) monomial coefficients in sigma of the segment's weights; ``whiten``:
    made orthonormal under the noise each adds to its equations (`whitened`)."""
    out = np.zeros((n_functions, degree(n_functions) + 1))
    base = np.polynomial.polynomial.polymul([0, 0, 16.0], np.polynomial.polynomial.polypow([1.0, -1.0], 2))
    grid = np.linspace(0, 1, 2001)
    for f in range(n_functions):
        c = np.polynomial.polynomial.polymul(base, np.polynomial.polynomial.polypow([1.0, -2.0], f))
        c = c / np.abs(np.polynomial.polynomial.polyval(grid, c)).max()
        out[f, :len(c)] = c
    return whitened(out) if whiten else out


def second_differences(c: np.ndarray) -> np.ndarray:
    """Delta^2 w_i of the weight with coefficients c over FIT_REF samples (w_0 = w_n = 0 outside):
    a weak-form equation's q noise is sigma_q^2 sum_i (Delta^2 w_i)^2 / dt^4 times |A|^2."""
    s = np.arange(FIT_REF + 1) / FIT_REF
    return np.diff(np.concatenate([[0.0], np.diff(np.polynomial.polynomial.polyval(s, c)), [0.0]]))


def whitened(coef: np.ndarray) -> np.ndarray:
    """The weights coef (n, degree + 1) made orthonormal under the noise of their equations,
    sum_i (Delta^2 w_f)_i (Delta^2 w_g)_i (Gram-Schmidt in order, each scaled to the first's noise;
    the first unchanged), so that the plain least squares over their equations is the generalised
    least squares over the span of coef (docs/learned-psi.md)."""
    d2 = np.array([second_differences(c) for c in coef])
    L = np.linalg.cholesky(d2 @ d2.T)
    return np.linalg.solve(L, coef) * L[0, 0]


def detector_weights(n: int, dt: float) -> tuple[np.ndarray, np.ndarray, float]:
    """The detector window's weights w_i and differences (w_i - w_{i-1}) / dt for samples
    i = 1 .. n (w_0 = w_n = 0), and sum_i (Delta^2 w_i)^2 / dt^4, its noise factor: the variance
    of a window's residual per unit |A|_F^2 sigma_q^2 (the b-type term's differenced q)."""
    s = np.arange(n + 1) / n
    w = 16 * s**2 * (1 - s) ** 2
    d = np.diff(w)
    d2 = np.diff(np.concatenate([[0.0], d, [0.0]]))
    return np.ascontiguousarray(w[1:]), d / dt, float(np.sum(d2**2) / dt**4)


class WeakForm(NamedTuple):
    """Settings of the weak-form evidence (one run)."""

    coef: np.ndarray     # (n_functions, degree + 1) weight polynomials in sigma
    binom: np.ndarray    # (degree + 1, degree + 1) binomial coefficients
    det_w: np.ndarray    # (n,) detector weights, samples of the window
    det_dw: np.ndarray   # (n,) their differences / dt [1/s]
    det_c: float         # the detector window's noise factor [1/s^4]
    det_w2: np.ndarray   # the same for the short window of DETECT_SHORT blocks
    det_dw2: np.ndarray
    det_c2: float
    dt: float            # [s]
    sigma_q: float       # the sensor's q error std [rad or m]; 0 = exact sensing (this evidence unused)
    kappa: float
    min_samples: int     # window-fit: samples of a segment before its first estimate
    refractory: int      # samples of a new segment before the detector tests
    back: int            # a switch restarts the segment at the last ``back`` samples
    fit_c: float         # the segment weights' largest noise factor sum_i (Delta^2 w_i)^2 / dt^4 at FIT_REF samples
    model_error: float   # the detector's allowance for the payload model's error, relative to the torque (0: exact)


def _segment_noise_factor(dt: float, coef: np.ndarray) -> float:
    """The largest of the segment weights' sum_i (Delta^2 w_i)^2 / dt^4 over FIT_REF samples."""
    return max(float(np.sum(second_differences(c) ** 2)) / dt**4 for c in coef)


def weak_form(sigma_q: float, tap: int, dt: float, n_functions: int = N_FUNCTIONS,
              model_error: float = 0.0, whiten: bool = False) -> WeakForm:
    """The settings for q error std sigma_q [rad or m], blocks of tap samples of dt [s], n_functions
    weights over the segment (``whiten``: orthonormal under their noise), a payload model good to
    model_error of its torque (0: exact)."""
    w, dw, c = detector_weights(DETECT_BLOCKS * tap, dt)
    w2, dw2, c2 = detector_weights(DETECT_SHORT * tap, dt)
    D = degree(n_functions) + 1
    binom = np.array([[math.comb(m, i) for i in range(D)] for m in range(D)], dtype=float)
    coef = _weight_polynomials(n_functions, whiten)
    return WeakForm(coef, binom, w, dw, c, w2, dw2, c2, dt, float(sigma_q), KAPPA,
                    MIN_BLOCKS * tap, (DETECT_BLOCKS + REFRACTORY) * tap, BACK_BLOCKS * tap,
                    _segment_noise_factor(dt, coef), float(model_error))


def n_terms(nd: int, P: int) -> int:
    """F, the per-sample terms: per joint y_a, y_b, Phi_a (P), Phi_b (P)."""
    return nd * (2 + 2 * P)


def n_extra(n_in: int) -> int:
    """Per sample, the inner products |A|^2 needs beside the terms: |H|^2, <H, G_j> and <G_j, G_k>
    (j <= k) over the n_in inertial parameters' G_j."""
    return 1 + n_in + n_in * (n_in + 1) // 2


@numba.njit(cache=True)
def sample_terms(rigid, body, q, u, prev, known, est_idx, dt, f, ring_extra, H, G, col, Y, zero, e, given):
    """f (F,) of a sample with measured q (nd) and command u (nd), the previous sample's q, H and
    the G_j in ``prev`` (updated to this sample's); ring_extra (n_extra) the inner products of H
    and the G_j (n_extra). The payload's regressor (manip.physics.dynamics.regressor: the point
    payload's M, B, K, or with ``rigid`` M, M cx, M cy, I, B, K) gives each parameter j its mass
    matrix G_j (its rows with an acceleration, the inertial ones, come first) and its torque at
    (q, v) without acceleration, h_j; then Phi_a_j = -(G_j - G_j,prev) v / dt + h_j, Phi_b_j =
    -G_j,prev v (module doc, G = G_M for the point mass). ``given``: G and Y already hold the
    G_j and h_j at (q, v = `backward_velocity`) of another model of the payload (the learned
    experts, manip.learned_psi.kinematic.kinematic_regressor), the bare arm's stays analytic.
    H (nd, nd), G (n_in, nd, nd), col (nd), Y (rows, nd), zero (nd), e (nd) are scratch. Layout
    per joint d, at d (2 + 2P): y_a, y_b, Phi_a[0..P), Phi_b[0..P)."""
    nd = q.shape[0]
    P, n_in, R = est_idx.shape[0], G.shape[0], Y.shape[0]
    v = np.empty(nd)
    pa, pb = np.empty(R), np.empty(R)
    backward_velocity(q, prev, dt, v)
    for i in range(nd):
        zero[i] = 0.0
    for i in range(nd):  # columns of H and the G_j: the accelerations' coefficients
        for k in range(nd):
            e[k] = 1.0 if k == i else 0.0
        bare_torque(body, q, zero, zero, e, col)
        if not given:
            regressor(rigid, body, q, zero, zero, e, Y)
        for d in range(nd):
            H[d, i] = col[d]
            if not given:
                for j in range(n_in):
                    G[j, d, i] = Y[j, d]
    bare_torque(body, q, v, v, zero, col)      # c(q, v) of the bare arm
    if not given:
        regressor(rigid, body, q, v, v, zero, Y)   # h_j: J^T J' v, ..., Psi_B, Psi_K at (q, v)
    for d in range(nd):
        dHv, Hpv = 0.0, 0.0
        for i in range(nd):
            Hp = prev[nd + d * nd + i]
            dHv += (H[d, i] - Hp) * v[i]
            Hpv += Hp * v[i]
        for j in range(R):
            pa[j], pb[j] = Y[j, d], 0.0
        for j in range(n_in):
            dGv, Gpv = 0.0, 0.0
            for i in range(nd):
                Gp = prev[nd + (1 + j) * nd * nd + d * nd + i]
                dGv += (G[j, d, i] - Gp) * v[i]
                Gpv += Gp * v[i]
            pa[j], pb[j] = -dGv / dt + Y[j, d], -Gpv
        ya = u[d] - col[d] + dHv / dt
        for j in range(R):
            ya -= known[j] * pa[j]
        yb = Hpv
        for j in range(n_in):
            yb -= known[j] * pb[j]
        o = d * (2 + 2 * P)
        f[o], f[o + 1] = ya, yb
        for p in range(P):
            f[o + 2 + p] = pa[est_idx[p]]
            f[o + 2 + P + p] = pb[est_idx[p]]
    inner_products(H, G, ring_extra)
    for i in range(nd):
        prev[i] = q[i]
        for k in range(nd):
            prev[nd + i * nd + k] = H[i, k]
            for j in range(n_in):
                prev[nd + (1 + j) * nd * nd + i * nd + k] = G[j, i, k]


@numba.njit(cache=True)
def backward_velocity(q, prev, dt, v):
    """v (nd): the weak form's velocity of a sample, (q - q_prev) / dt [rad/s or m/s], q_prev the
    first nd entries of its ``prev`` row (Segment.prev)."""
    for i in range(q.shape[0]):
        v[i] = (q[i] - prev[i]) / dt


@numba.njit(cache=True)
def inner_products(H, G, out):
    """out = |H|^2, <H, G_j> (j < n_in), <G_j, G_k> (j <= k), Frobenius."""
    n_in, nd = G.shape[0], H.shape[0]
    hh = 0.0
    for d in range(nd):
        for i in range(nd):
            hh += H[d, i] * H[d, i]
    out[0] = hh
    for j in range(n_in):
        a = 0.0
        for d in range(nd):
            for i in range(nd):
                a += H[d, i] * G[j, d, i]
        out[1 + j] = a
    r = 1 + n_in
    for j in range(n_in):
        for k in range(j, n_in):
            a = 0.0
            for d in range(nd):
                for i in range(nd):
                    a += G[j, d, i] * G[k, d, i]
            out[r] = a
            r += 1


@numba.njit(cache=True)
def add_moments(moments, f, i):
    """moments[m] += i^m f for m = 0 .. degree (sample i = 1, 2, ... of the segment)."""
    pw = 1.0
    for m in range(moments.shape[0]):
        for q in range(f.shape[0]):
            moments[m, q] += pw * f[q]
        pw *= i


@numba.njit(cache=True)
def restart(seg, m, first, s):
    """Start seed m's segment at sample ``first`` (<= s, still in the ring): its moments afresh."""
    R, F = seg.ring.shape[1], seg.moments.shape[2]
    seg.first[m, 1] = seg.first[m, 0]
    seg.first[m, 0] = first
    seg.moments[m, :, :] = 0.0
    for k in range(first, s + 1):
        add_moments(seg.moments[m], seg.ring[m, k % R, :F], k - first + 1)


@numba.njit(cache=True)
def window_stats(moments, n, wf, fn, nd, P, unit, out):
    """out (Q) = (S, c, yy) of weight function fn over a segment of n samples: S = Phi~ Phi~^T,
    c = Phi~ y, yy = |y|^2 summed over the joints, Phi~ = unit Phi (manip.estimators.evidence)."""
    D = wf.coef.shape[1]
    A = np.empty(D)   # coefficients of i^m in w(i / n)
    b = np.zeros(D)   # ... in (w(i / n) - w((i - 1) / n)) / dt: the b-type weights
    scale = 1.0
    for m in range(D):
        A[m] = wf.coef[fn, m] * scale
        scale /= n
    for m in range(D):  # (i - 1)^m = sum_j C(m, j) i^j (-1)^(m - j)
        for j in range(m + 1):
            b[j] -= A[m] * wf.binom[m, j] * (-1.0) ** (m - j)
        b[m] += A[m]
    for m in range(D):
        b[m] /= wf.dt
    Q = out.shape[0]
    for i in range(Q):
        out[i] = 0.0
    phi = np.empty(P)
    for d in range(nd):
        o = d * (2 + 2 * P)
        y = 0.0
        for m in range(D):
            y += A[m] * moments[m, o] + b[m] * moments[m, o + 1]
        for p in range(P):
            a = 0.0
            for m in range(D):
                a += A[m] * moments[m, o + 2 + p] + b[m] * moments[m, o + 2 + P + p]
            phi[p] = a * unit[p]
        for p in range(P):
            for r in range(P):
                out[p * P + r] += phi[p] * phi[r]
            out[P * P + p] += phi[p] * y
        out[P * P + P] += y * y


class Segment(NamedTuple):
    """Per seed, the weak-form evidence's state (checkpointed; cleared at a reset)."""

    prev: np.ndarray        # (N, nd + (1 + n_in) nd^2) the last sample's measured q, H(q), G_j(q) (row-major)
    ring: np.ndarray        # (N, R, F + n_extra) the last R samples' terms f and inner products (inner_products);
                            # sample s in slot s % R
    moments: np.ndarray     # (N, degree + 1, F) sum_i i^m f_i over the segment, i = s - first + 1
    first: np.ndarray       # (N, 2) int: the segment's first sample, the previous segment's
    items: np.ndarray       # (N, N_ITEMS, Q) statistics of the segment (all weights), and those carried from the last
    snaps: np.ndarray       # (N, DETECT_BLOCKS + 1, N_ITEMS, Q) items at the last blocks' ends, block b in slot b % L
    snap_first: np.ndarray  # (N, DETECT_BLOCKS + 1) int: the segment's first sample at each snapshot
    target: np.ndarray      # (N, Q) statistics of the detector's window (what the history network learns to predict)
    learn_ok: np.ndarray    # (N,) int: 1 where target and the snapshot before its window belong to the segment
    fit: np.ndarray         # (N, P) window-fit's estimate [kg, N s/m, N/m]


SEGMENT, CARRIED = 0, 1  # the history network's evidence: the segment, and the last segment (before its switch)
N_ITEMS = 2


def segment_arrays(n: int, nd: int, P: int, tap: int, start, n_in: int = 1, n_functions: int = N_FUNCTIONS) -> Segment:
    """A Segment for n seeds of an nd-joint plant, P estimated parameters, blocks of tap samples,
    the estimates starting at ``start``, n_in inertial parameters (sample_terms), n_functions
    weights over the segment."""
    F, Q, L = n_terms(nd, P), P * P + P + 1, DETECT_BLOCKS + 1
    first = np.zeros((n, 2), dtype=np.int64)
    first[:, 0], first[:, 1] = 1, -1
    return Segment(np.zeros((n, nd + (1 + n_in) * nd * nd)), np.zeros((n, DETECT_BLOCKS * tap, F + n_extra(n_in))),
                   np.zeros((n, degree(n_functions) + 1, F)), first, np.zeros((n, N_ITEMS, Q)),
                   np.zeros((n, L, N_ITEMS, Q)),
                   np.full((n, L), -1, dtype=np.int64), np.zeros((n, Q)), np.zeros(n, dtype=np.int64),
                   np.tile(np.asarray(start, float), (n, 1)))


def clear(seg: Segment, start) -> None:
    """Empty every buffer (after a reset): the segment starts at sample 1."""
    for name, a in seg._asdict().items():
        a[...] = {"first": 0, "snap_first": -1, "fit": 0.0}.get(name, 0.0)
    seg.first[:, 0], seg.first[:, 1] = 1, -1
    seg.fit[:] = start


class Scratch(NamedTuple):
    """Scratch arrays of one sample."""

    H: np.ndarray      # (nd, nd)
    G: np.ndarray      # (n_in, nd, nd)
    col: np.ndarray    # (nd,)
    Y: np.ndarray      # (rows, nd) the payload's regressor (3 rows, or 6 for a rigid payload)
    zero: np.ndarray   # (nd,)
    e: np.ndarray      # (nd,)
    y: np.ndarray      # (nd,) a window's equations
    phi: np.ndarray    # (P, nd)
    total: np.ndarray  # (Q,)
    est: np.ndarray    # (P,)
    e2: np.ndarray     # (P,)
    sol: object        # evidence.Solve


@numba.njit(cache=True)
def detector_window(m, s, seg, det_w, det_dw, ws):
    """ws.y, ws.phi: the equations of a detector window with weights det_w, det_dw, the last
    n = len(det_w) samples up to s."""
    nd, P = ws.y.shape[0], ws.phi.shape[0]
    R = seg.ring.shape[1]
    n = det_w.shape[0]
    for d in range(nd):
        ws.y[d] = 0.0
        for p in range(P):
            ws.phi[p, d] = 0.0
    for i in range(n):
        row = seg.ring[m, (s - n + 1 + i) % R]
        w, dw = det_w[i], det_dw[i]
        for d in range(nd):
            o = d * (2 + 2 * P)
            ws.y[d] += w * row[o] + dw * row[o + 1]
            for p in range(P):
                ws.phi[p, d] += w * row[o + 2 + p] + dw * row[o + 2 + P + p]


@numba.njit(cache=True)
def q_noise(c, row, est) -> float:
    """sigma_q^2 |A|^2 at the sample of ring row ``row`` (its inner products after the terms,
    inner_products), A = H + sum_j p_j G_j over the inertial parameters, p_j from the estimate est
    where estimated: the variance of a weak-form equation per unit of its weights' noise factor."""
    n_in = c.n_inertial
    F = row.shape[0] - (1 + n_in + n_in * (n_in + 1) // 2)
    a = row[F]
    for j in range(n_in):
        a += 2.0 * _param(c, est, j) * row[F + 1 + j]
    r = F + 1 + n_in
    for j in range(n_in):
        pj = _param(c, est, j)
        for k in range(j, n_in):
            a += (pj * pj if k == j else 2.0 * pj * _param(c, est, k)) * row[r]
            r += 1
    return c.weak.sigma_q * c.weak.sigma_q * a


@numba.njit(cache=True)
def _param(c, est, j) -> float:
    """The value of regressor row j's parameter: its estimate where estimated, else its known value."""
    for p in range(est.shape[0]):
        if c.est_idx[p] == j:
            return est[p]
    return c.known[j]


@numba.njit(cache=True)
def detector_z(m, s, seg, c, est, ws, n_window, det_c):
    """The detector's statistic on its window (ws.y, ws.phi) under the estimate est: the
    residual's square over the variance predicted from sigma_q (module doc), that of the
    window's own noise plus that of the estimate, fitted on the segment's n samples (its
    equations' noise, a factor (FIT_REF / n)^3 of the FIT_REF samples', through S^-1)."""
    wf = c.weak
    nd, P = ws.y.shape[0], ws.phi.shape[0]
    rr = 0.0
    for d in range(nd):
        r = ws.y[d]
        for p in range(P):
            r -= est[p] * ws.phi[p, d]
        rr += r * r
    a2 = q_noise(c, seg.ring[m, (s - n_window // 2) % seg.ring.shape[1]], est)
    var = det_c * a2
    if wf.model_error > 0.0:  # a model of the payload's torque good to that fraction of it (learned Psi)
        yy = 0.0
        for d in range(nd):
            yy += ws.y[d] * ws.y[d]
        var += wf.model_error * wf.model_error * yy
    sol = ws.sol
    for p in range(P):  # the segment's normal matrix S (unit-scaled)
        for q in range(P):
            sol.A[p, q] = seg.items[m, SEGMENT, p * P + q]
    if evidence.cholesky(sol):
        n = s - seg.first[m, 0] + 1
        v_fit = wf.fit_c * (FIT_REF / n) ** 3 * a2
        x = np.empty(P)
        for d in range(nd):
            for p in range(P):
                ws.e2[p] = ws.phi[p, d] * c.unit[p]
            evidence.cho_solve(sol, ws.e2, x)
            for p in range(P):
                var += v_fit * ws.phi[p, d] * c.unit[p] * x[p]
    return rr / var if var > 0.0 else 0.0


@numba.njit(cache=True)
def block_end(m, s, seg, c, est, ws):
    """At the end of the block holding sample s: test the detector's window for a switch under
    the current estimate est (a switch starts a new segment one block into the window and
    carries the old segment's statistics from before the window), then the segment's
    statistics per weight, and a snapshot of them."""
    wf = c.weak
    nd, P = ws.y.shape[0], ws.phi.shape[0]
    n = wf.det_w.shape[0]
    L = seg.snaps.shape[1]
    bi = (s + 1) // c.tap - 1
    first = seg.first[m, 0]
    seg.learn_ok[m] = 0
    if s - n + 1 >= first:
        detector_window(m, s, seg, wf.det_w, wf.det_dw, ws)
        for i in range(seg.target.shape[1]):
            seg.target[m, i] = 0.0
        for d in range(nd):
            for p in range(P):
                for r in range(P):
                    seg.target[m, p * P + r] += ws.phi[p, d] * ws.phi[r, d] * c.unit[p] * c.unit[r]
                seg.target[m, P * P + p] += ws.phi[p, d] * c.unit[p] * ws.y[d]
            seg.target[m, P * P + P] += ws.y[d] * ws.y[d]
        old = (bi - DETECT_BLOCKS) % L
        same = seg.snap_first[m, old] == first
        seg.learn_ok[m] = 1 if same else 0
        switch = False
        if s - first + 1 >= wf.refractory:
            switch = detector_z(m, s, seg, c, est, ws, n, wf.det_c) > wf.kappa
            if not switch:  # the short window sees a large switch sooner
                detector_window(m, s, seg, wf.det_w2, wf.det_dw2, ws)
                switch = detector_z(m, s, seg, c, est, ws, wf.det_w2.shape[0], wf.det_c2) > wf.kappa
        if switch:
            for i in range(seg.items.shape[2]):
                seg.items[m, CARRIED, i] = seg.snaps[m, old, SEGMENT, i] if same else 0.0
            restart(seg, m, s - wf.back + 1, s)
            seg.learn_ok[m] = 0
    N = s - seg.first[m, 0] + 1
    for i in range(seg.items.shape[2]):
        seg.items[m, SEGMENT, i] = 0.0
    for f in range(wf.coef.shape[0]):
        window_stats(seg.moments[m], N, wf, f, nd, P, c.unit, ws.total)
        for i in range(seg.items.shape[2]):
            seg.items[m, SEGMENT, i] += ws.total[i]
    for f in range(N_ITEMS):
        for i in range(seg.items.shape[2]):
            seg.snaps[m, bi % L, f, i] = seg.items[m, f, i]
    seg.snap_first[m, bi % L] = seg.first[m, 0]


@numba.njit(cache=True)
def segment_noise(m, s, seg, c, est, log_weight) -> float:
    """w v, the noise variance of the segment's equations after sample s weighted by
    w = exp(log_weight): at the last block's end the segment is n samples long and its equations
    have v = fit_c (FIT_REF / n)^3 sigma_q^2 |A|^2 (`q_noise` at sample s), the noise the
    detector assumes of the segment's fit."""
    v = 1.0
    if s >= 0:
        n = max(((s + 1) // c.tap) * c.tap - seg.first[m, 0], 1)
        v = max(c.weak.fit_c * (FIT_REF / n) ** 3 * q_noise(c, seg.ring[m, s % seg.ring.shape[1]], est), 1e-300)
    return v * math.exp(log_weight)


@numba.njit(cache=True)
def prior_log_precision(v, unit, var, lp):
    """lp (P): the log precision of a prior of variance var (P) [parameter units^2] against
    equations of noise variance v (`segment_noise`), in the solvers' units (p~ = p / unit):
    with Lambda = v unit^2 / var, (Lambda + w S)^-1 (Lambda p~0 + w c) is the posterior mean of
    that prior and the evidence."""
    for p in range(lp.shape[0]):
        lp[p] = math.log(v * unit[p] * unit[p] / var[p])


def announce_switch(seg: Segment, m: int, first: int) -> None:
    """A switch announced from outside (a change of the visual cue, manip.integrated.look) for seed m:
    the segment restarts at sample ``first`` (its samples before are left out), the old segment's
    statistics become the carried evidence, and the segment holds none until its first block ends."""
    seg.items[m, CARRIED] = seg.items[m, SEGMENT]
    seg.items[m, SEGMENT] = 0.0
    seg.moments[m] = 0.0
    seg.first[m, 1], seg.first[m, 0] = seg.first[m, 0], max(first, 1)
    seg.learn_ok[m] = 0


@numba.njit(cache=True)
def window_fit(m, s, seg, c, ws):
    """Window-fit's estimate (seg.fit) at the end of a block: least squares of the segment's
    equations over all its weights, clipped to [0, top]; kept while they are not of full rank."""
    if evidence.window_solve(seg.items[m, SEGMENT], evidence.space_of(c), ws.sol, ws.est):
        for p in range(ws.est.shape[0]):
            seg.fit[m, p] = ws.est[p]


@numba.njit(cache=True)
def add_sample(m, s, q, u, est, seg, c, ws, given=False):
    """Sample s with measured q and command u: its terms into the segment's moments, and at a
    block's end the detector (under the current estimate est), the segment's statistics
    (seg.items) and the window fit (seg.fit). ``given``: ws.G and ws.Y hold the payload's
    regressor of another model (sample_terms)."""
    F = seg.moments.shape[2]
    row = seg.ring[m, s % seg.ring.shape[1]]
    sample_terms(c.rigid, c.body, q, u, seg.prev[m], c.known, c.est_idx, c.dt, row[:F], row[F:], ws.H, ws.G, ws.col,
                 ws.Y, ws.zero, ws.e, given)
    first = seg.first[m, 0]
    if s == 0 or s < first:  # no difference yet (the segment starts at sample 1), or before a segment announced
        return
    add_moments(seg.moments[m], row[:F], s - first + 1)
    if (s + 1) % c.tap:
        return
    block_end(m, s, seg, c, est, ws)
    if s - seg.first[m, 0] + 1 >= c.weak.min_samples:
        window_fit(m, s, seg, c, ws)


@numba.njit(cache=True)
def learn_history(m, count, seg, items, ev, c, sol, g, predict):
    """The history network's learning on its evidence items (N_ITEMS, Q): feedback-error-learning
    through the solve just made (g: u_fb . Psi_j(desired)), and at a block's end, with
    ``predict`` (the items are the weak form's, seg.items[m]) and when the detector's window lies
    in the segment, the payload-torque prediction error of the estimate made before that window
    on the window (manip.estimators.evidence.predict_gradient); then the normalised step."""
    P = g.shape[0]
    gt = np.empty(P)
    for p in range(P):
        gt[p] = c.unit[p] * g[p]
    sp = evidence.space_of(c)
    evidence.weighted_gradient(items, sol.idx, ev.theta[m], ev.log_prec[m], sp, sol, gt, 1.0, ev.grad[m])
    if count < 1 or (count + 1) % c.tap:
        return
    if predict and seg.learn_ok[m]:
        L = seg.snaps.shape[1]
        old = seg.snaps[m, ((count + 1) // c.tap - 1 - DETECT_BLOCKS) % L]
        evidence.weighted_solve(old, sol.idx, ev.theta[m], ev.log_prec[m], sp, sol)
        evidence.predict_gradient(old, sol.idx, seg.target[m], ev.theta[m], ev.log_prec[m], sp, sol, c.composite,
                                  ev.grad[m])
    if c.range_prior:  # the prior: the range's against the segment's noise; it and the segment's weight do not learn
        ev.grad[m, SEGMENT] = 0.0
        ev.grad[m, N_ITEMS:] = 0.0
    evidence.history_step(ev.theta[m], ev.log_prec[m], ev.grad[m], ev.msq[m], c.eta_hist)
