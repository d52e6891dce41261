"""The output-error fit of a segment on the structured experts (``--set segment_fit=output-error``):
the payload p = (M, B, K) whose replay of the measured segment since the detected switch matches
its measured q best (the maximum-likelihood payload under white q noise), the hold's start state
fitted with it.

The replay is the bare arm's known dynamics (manip.physics.dynamics.bare_torque) with the experts'
payload (manip.learned_psi.kinematic): p_M s_M J^T (J q'' + J' q') + p_B s_B J_x^T J_x q' +
p_K s_K J_x^T x, its mass term through the mass matrix, H(q) + p_M s_M J^T J, stepped as MuJoCo's
Euler step (q' first, then q with the new q'). No true parameter, Psi or the arm's tip is read:
with the exact tip the replay is MuJoCo's to rounding (tests/test_segment_fit.py). The fit is
Gauss-Newton from the history network's estimate at the probe and the segment's first measured
state, forward differences, the best of its iterates kept. Why this estimator and what it
reaches: docs/learned-psi.md, "The segment's output-error fit".
"""
from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from ..errors import InputError
from ..physics.dynamics import Body, bare_torque
from .kinematic import Kinematics, kinematic_regressor

PROBE = 0.5           # [s] after the switch: when the fit is made
ITERATIONS = 6        # Gauss-Newton iterations
REL_STEP = 1e-6       # forward-difference step of a payload entry, relative to it
STATE_STEP = 1e-6     # ... of a start state entry [rad, rad/s]
PAYLOAD_FLOOR = 0.05  # [kg, N s/m, N/m] the payload entries at least this (the replay's mass matrix stays positive)
MIN_SAMPLES = 25      # a segment shorter than this (50 ms at 2 ms) keeps the start estimate
ALL = np.arange(3, dtype=np.int64)  # the experts of M, B and K


class Segment(NamedTuple):
    """Each seed's measured segment: the commands of its samples and the measured q after each."""

    u: np.ndarray    # (N, S, nd) the command of samples f .. f + S - 1 [N m]
    y: np.ndarray    # (N, S, nd) the measured q of samples f + 1 .. f + S [rad]
    n: np.ndarray    # (N,) int64: samples in each seed's segment (<= S; 0: none)
    q0: np.ndarray   # (N, nd) the measured q at f [rad]
    v0: np.ndarray   # (N, nd) ... and q' [rad/s]


@numba.njit(cache=True)
def _solve_small(A, b, x):
    """x = A^-1 b for a small A (nd, nd), Gaussian elimination with partial pivoting (A, b overwritten)."""
    n = b.shape[0]
    for c in range(n):
        p = c
        for r in range(c + 1, n):
            if abs(A[r, c]) > abs(A[p, c]):
                p = r
        for k in range(n):
            A[c, k], A[p, k] = A[p, k], A[c, k]
        b[c], b[p] = b[p], b[c]
        for r in range(c + 1, n):
            f = A[r, c] / A[c, c]
            for k in range(c, n):
                A[r, k] -= f * A[c, k]
            b[r] -= f * b[c]
    for c in range(n - 1, -1, -1):
        s = b[c]
        for k in range(c + 1, n):
            s -= A[c, k] * x[k]
        x[c] = s / A[c, c]


@numba.njit(cache=True)
def replay(kin, body, dt, z, u, n, out):
    """out (N, R, S, nd): the q [rad] after each sample of each seed's R members z (N, R, 3 + 2 nd),
    payload (M, B, K) [kg, N s/m, N/m] then start q [rad] and q' [rad/s], replayed under the commands
    u (N, S, nd) [N m] over the seed's first n[m] samples (module doc); entries past n[m] are left."""
    N, R, nd = z.shape[0], z.shape[1], u.shape[2]
    H = kin.W1.shape[1]
    G, Y, h = np.empty((1, nd, nd)), np.empty((3, nd)), np.empty((3, H))
    zero, e, col, c = np.zeros(nd), np.zeros(nd), np.empty(nd), np.empty(nd)
    q, v, A, rhs, a = np.empty(nd), np.empty(nd), np.empty((nd, nd)), np.empty(nd), np.empty(nd)
    for m in range(N):
        for r in range(R):
            for d in range(nd):
                q[d], v[d] = z[m, r, 3 + d], z[m, r, 3 + nd + d]
            for i in range(n[m]):
                kinematic_regressor(m, kin, q, v, ALL, G, Y, h, zero, e)  # leaves `zero` at zero
                for j in range(nd):  # column j of H(q) + p_M s_M J^T J
                    for k in range(nd):
                        e[k] = 1.0 if k == j else 0.0
                    bare_torque(body, q, zero, zero, e, col)
                    for k in range(nd):
                        A[k, j] = col[k] + z[m, r, 0] * G[0, k, j]
                bare_torque(body, q, v, v, zero, c)
                for k in range(nd):
                    rhs[k] = u[m, i, k] - c[k] - z[m, r, 0] * Y[0, k] - z[m, r, 1] * Y[1, k] - z[m, r, 2] * Y[2, k]
                _solve_small(A, rhs, a)
                for k in range(nd):
                    v[k] += dt * a[k]
                    q[k] += dt * v[k]
                    out[m, r, i, k] = q[k]


def fit(*, kin: Kinematics, body: Body, dt: float, p0: np.ndarray, seg: Segment) -> np.ndarray:
    """(N, 3) the payload [kg, N s/m, N/m] whose replay matches each seed's segment best, from p0
    (N, 3) and the segment's first measured state (Gauss-Newton, the best iterate by the sum of
    squared q errors). A seed whose segment is shorter than MIN_SAMPLES, or not finite, keeps p0."""
    N, S, nd = seg.u.shape
    if p0.shape != (N, 3) or seg.y.shape != (N, S, nd) or seg.n.shape != (N,) or body.arm != 1:
        raise InputError(f"segment_fit.fit: p0 {p0.shape}, u {seg.u.shape}, y {seg.y.shape}, n {seg.n.shape}: "
                         "expected (N, 3), (N, S, nd) twice and (N,), on the arm")
    if not dt > 0:
        raise InputError(f"segment_fit.fit: dt {dt}: expected > 0")
    mask = np.arange(S)[None, :] < seg.n[:, None]  # (N, S)
    ok = (seg.n >= MIN_SAMPLES) & np.isfinite(p0).all(1) & np.isfinite(seg.q0).all(1) & np.isfinite(seg.v0).all(1)
    ok &= np.where(mask[..., None], np.isfinite(seg.u) & np.isfinite(seg.y), True).all((1, 2))
    n = np.where(ok, seg.n, 0).astype(np.int64)
    u, y = np.nan_to_num(seg.u), np.nan_to_num(seg.y)
    w = (mask & ok[:, None])[..., None]  # (N, S, 1) the samples that count
    z = np.concatenate([np.maximum(np.nan_to_num(p0, nan=1.0), PAYLOAD_FLOOR), np.nan_to_num(seg.q0),
                        np.nan_to_num(seg.v0)], 1)
    E = z.shape[1]
    best, best_cost = z.copy(), np.full(N, np.inf)
    out = np.zeros((N, E + 1, S, nd))
    with np.errstate(invalid="ignore", over="ignore"):  # a replay that blew up: its seed stops (`live`)
        for it in range(ITERATIONS + 1):
            step = np.concatenate([REL_STEP * np.abs(z[:, :3]), np.full((N, E - 3), STATE_STEP)], 1)  # (N, E)
            Z = np.repeat(z[:, None], E + 1, 1)
            Z[:, 1:] += step[:, None, :] * np.eye(E)[None]
            replay(kin, body, dt, Z, u, n, out)
            r = np.where(w, y - out[:, 0], 0.0)
            cost = (r**2).sum((1, 2))
            better = cost < best_cost
            best[better], best_cost[better] = z[better], cost[better]
            if it == ITERATIONS:
                break
            J = np.where(w[:, None], (out[:, 1:] - out[:, :1]) / step[:, :, None, None], 0.0)  # (N, E, S, nd)
            A = np.einsum("nasd,nbsd->nab", J, J)
            b = np.einsum("nasd,nsd->na", J, r)
            live = np.isfinite(A).all((1, 2)) & np.isfinite(b).all(1)  # a replay that blew up stops its seed
            A, b = np.where(live[:, None, None], A, np.eye(E)), np.where(live[:, None], b, 0.0)
            D = np.sqrt(np.maximum(np.einsum("naa->na", A), 1e-300))  # Jacobi scaling
            A_s = A / D[:, :, None] / D[:, None, :] + 1e-12 * np.eye(E)
            z = z + np.linalg.solve(A_s, (b / D)[..., None])[..., 0] / D
            z[:, :3] = np.maximum(z[:, :3], PAYLOAD_FLOOR)
    return np.where(ok[:, None], best[:, :3], p0)


def segment_before(log: np.ndarray, age: np.ndarray, probe: int, delay: int) -> Segment:
    """Each seed's segment as the estimate at sample ``probe`` of an epoch knows it: the samples of
    log (N, T, nd, 4; (q'', q', q, u) per joint) from the detected switch (age (N, T): samples since
    the segment's first, Epoch.age) to the last completed before the command at ``probe`` (sensor
    ``delay`` [samples]). A segment that began before the log's first row starts there."""
    last = probe - 1 - delay
    if not 0 < last < log.shape[1]:
        raise InputError(f"segment_before: probe {probe}, delay {delay}: expected a completed sample in the epoch")
    first = np.clip(last - age[:, last], 0, last)  # (N,) a seed with no age yet (-1) gets none
    first = np.where(age[:, last] < 0, last, first)
    n = last - first
    S = int(n.max()) if len(n) else 0
    N, nd = log.shape[0], log.shape[2]
    u, y = np.full((N, S, nd), np.nan), np.full((N, S, nd), np.nan)
    for m in range(N):
        u[m, :n[m]] = log[m, first[m]:last, :, 3]
        y[m, :n[m]] = log[m, first[m] + 1:last + 1, :, 2]
    rows = np.arange(N)
    return Segment(u, y, n.astype(np.int64), log[rows, first, :, 2], log[rows, first, :, 1])
