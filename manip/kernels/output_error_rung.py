"""The output-error rung (``--set estimator=output-error``), compiled. Its epoch feeds every
completed sample to the output-error estimator (manip.estimators.output_error: the maximum-
likelihood payload from the measured q since the switch, the plant replayed by MuJoCo) before
the sample's command, which then uses its estimate (Memory.est), as the user's estimator of
manip.ladder.external is fed. The weak-form switch detector (manip.estimators.weakform), which
est_step runs on the same samples, starts each segment; the estimator restarts at the segment's
first sample f, its switch state's prior the measured q_f (std sigma) and the velocity
(q_f - q_{f-1}) / dt (std sqrt 2 sigma / dt: exact for the plant's Euler step), its payload prior
the middle of the ranges (std range / sqrt 12), and catches up on the samples since f (a ring of
the last L samples' commands and measured q)."""
from __future__ import annotations

import math
from typing import NamedTuple

import mujoco
import numba
import numpy as np
import torch

from .. import jit
from ..errors import InputError
from ..estimators import output_error, output_error_members
from ..estimators.output_error import OutputError
from ..estimators.weakform import CARRIED, SEGMENT
from ..physics import stepping
from .state import StepState
from .step import check_state, completed_samples, est_step

RING = 64  # samples kept for a catch-up: more than a detected segment's start lies behind its detection (32)


class Ring(NamedTuple):
    """Per seed, the last RING samples and the segment the estimator fits."""

    u: np.ndarray       # (N, RING, nd) the command of sample c in slot c % RING [N m or N]
    y: np.ndarray       # (N, RING, nd) its measured q [rad or m]
    first: np.ndarray   # (N,) int64 the first sample of the segment being fitted (-1: none yet)
    prior: np.ndarray   # (N, P, 2) the payload prior at a restart: mean, std [kg, N s/m, N/m]


def new_ring(n: int, nd: int, ranges: np.ndarray) -> Ring:
    """A Ring for n seeds of an nd-joint plant whose estimated parameters have training ranges (P, 2)."""
    prior = np.stack([ranges.mean(axis=1), (ranges[:, 1] - ranges[:, 0]) / math.sqrt(12.0)], axis=1)
    return Ring(np.zeros((n, RING, nd)), np.zeros((n, RING, nd)), np.full(n, -1, dtype=np.int64),
                np.tile(prior, (n, 1, 1)))


class Estimator(NamedTuple):
    """The output-error estimator's arrays for one group of seeds (OutputError.kernel_args)."""

    m_ptrs: np.ndarray
    d_ptrs: np.ndarray
    reps: object        # numba typed List of output_error_members.Replica
    st: output_error_members.State
    cfg: output_error_members.Config


@numba.njit(cache=True)
def restart(step, set_const, m, f, c, e, ring, dt):
    """Seed m's estimator restarted at sample f (the segment's first) and fed samples f + 1 .. c."""
    st, cfg, L = e.st, e.cfg, ring.u.shape[1]
    P, nd = cfg.est.shape[0], ring.u.shape[2]
    sigma = cfg.sigma
    yf, yp = ring.y[m, f % L], ring.y[m, (f - 1) % L]
    for a in range(P):
        st.mean[m, a], st.prec[m, a] = ring.prior[m, a, 0], 1.0 / ring.prior[m, a, 1] ** 2
    for d in range(nd):
        st.mean[m, P + d], st.prec[m, P + d] = yf[d], 1.0 / sigma**2
        st.mean[m, P + nd + d] = (yf[d] - yp[d]) / dt
        st.prec[m, P + nd + d] = dt * dt / (2.0 * sigma * sigma)
    output_error.reset_seed(set_const, e.m_ptrs[m], e.d_ptrs[m], e.reps[m], m, st, cfg)
    for i in range(f, c):
        output_error.update_seed(step, set_const, e.m_ptrs[m], e.d_ptrs[m], e.reps[m], m, st, cfg, ring.u[m, i % L],
                                 ring.y[m, (i + 1) % L])


@numba.njit(cache=True)
def _sym(A, a, c) -> float:
    """Entry (a, c) of a symmetric matrix kept as its lower triangle."""
    return A[a, c] if c <= a else A[c, a]


@numba.njit(cache=True)
def oe_evidence(m, st, cfg, unit, out):
    """out (Q): seed m's output-error evidence over its segment as an item of the history network's
    layer (manip.estimators.evidence's form, in p~ = p / unit): the payload's Fisher information
    with the switch state marginalised under its prior, S = F_pp - F_ps F_ss^-1 F_sp and
    c = g_p - F_ps F_ss^-1 g_s (F = A / sigma^2, g = b / sigma^2 in z units about theta_ref, the state
    block with its prior), then S~ = D S D and c~ = D (S z0 + c) with D = unit / scale, z0 = ref / scale
    (p = ref + scale z). Its last entry (yy) is 0: the layer's solve and learning do not read it."""
    T, P = st.z.shape[1], cfg.est.shape[0]
    n = T - P
    isig2 = 1.0 / cfg.sigma**2
    Fss, L, inv = np.empty((n, n)), np.empty((n, n)), np.empty((n, n))
    gs = np.empty(n)
    for a in range(n):
        lam = st.prec[m, P + a] * st.scale[m, P + a] ** 2
        gs[a] = st.b[m, P + a] * isig2 + lam * (st.mean[m, P + a] - st.ref[m, P + a]) / st.scale[m, P + a]
        for c in range(n):
            Fss[a, c] = _sym(st.A[m], P + a, P + c) * isig2 + (lam if a == c else 0.0)
    for i in range(out.shape[0]):
        out[i] = 0.0
    if not output_error.cholesky_inverse(Fss, L, inv):
        return
    S, cz = np.empty((P, P)), np.empty(P)
    for a in range(P):
        x = st.b[m, a] * isig2
        for k in range(n):
            for j in range(n):
                x -= _sym(st.A[m], a, P + k) * isig2 * inv[k, j] * gs[j]
        cz[a] = x
        for c in range(P):
            v = _sym(st.A[m], a, c) * isig2
            for k in range(n):
                for j in range(n):
                    v -= _sym(st.A[m], a, P + k) * isig2 * inv[k, j] * _sym(st.A[m], P + j, c) * isig2
            S[a, c] = v
    for a in range(P):
        Da = unit[a] / st.scale[m, a]
        ca = cz[a]
        for c in range(P):
            ca += S[a, c] * st.ref[m, c] / st.scale[m, c]
            out[a * P + c] = Da * S[a, c] * unit[c] / st.scale[m, c]
        out[P * P + a] = Da * ca


@numba.njit(cache=True)
def feed(step, set_const, s, e, ring, meas, u, count, dt):
    """Every live seed's completed sample c into the ring and the estimator (restarted where the
    detector's segment moved), and the estimator's estimate into Memory.est (the rung) or its
    evidence into StepState.oe_items (the history network on it: the old segment's carried at a
    restart)."""
    L, P = ring.u.shape[1], e.cfg.est.shape[0]
    history = s.c.oe_items
    for m in range(count.shape[0]):
        c = count[m]
        if c < 0:
            continue
        for d in range(u.shape[1]):
            ring.u[m, c % L, d], ring.y[m, c % L, d] = u[m, d], meas[m, 2, d]
        f = s.seg.first[m, 0]
        if f != ring.first[m] and 1 <= f <= c:  # a new segment (at most L - 1 samples back are kept)
            if history:
                s.oe_items[m, CARRIED] = s.oe_items[m, SEGMENT]
            restart(step, set_const, m, max(f, c - L + 2), c, e, ring, dt)
            ring.first[m] = f
        elif ring.first[m] >= 0 and c > ring.first[m]:
            output_error.update_seed(step, set_const, e.m_ptrs[m], e.d_ptrs[m], e.reps[m], m, e.st, e.cfg,
                                     ring.u[m, (c - 1) % L], ring.y[m, c % L])
        if ring.first[m] < 0:
            continue
        if history:
            oe_evidence(m, e.st, e.cfg, s.c.unit, s.oe_items[m, SEGMENT])
        else:
            for a in range(P):
                s.mem.est[m, a] = e.st.est[m, a]


@numba.njit(nogil=True, cache=True)
def oe_epoch(mj_step, set_const, model_ptr, data_ptr, k0, k_reset, s, e, ring, meas, u, count):
    """A whole epoch of the output-error rung: per sample j the completed samples into the
    estimator (feed), est_step with its estimate, mj_step."""
    dt = s.c.dt
    for j in range(s.ep.xd.shape[1]):
        completed_samples(j, k0 + j, k_reset, s, meas, u, count)
        feed(mj_step, set_const, s, e, ring, meas, u, count, dt)
        est_step(j, k0 + j, k_reset, s)
        mj_step(model_ptr, data_ptr)


class Rung:
    """The output-error rung of one group of seeds: the estimator, its ring and the work arrays."""

    def __init__(self, *, model: str, n: int, nd: int, sigma: float, ranges: np.ndarray, estimate):
        self.oe = OutputError(model=model, n=n, sigma=sigma, ranges=ranges, estimate=estimate)
        self.ring = new_ring(n, nd, np.asarray(ranges, float))
        self.meas, self.u, self.count = np.zeros((n, 3, nd)), np.zeros((n, nd)), np.zeros(n, dtype=np.int64)

    def estimator(self) -> Estimator:
        step, set_const, m_ptrs, d_ptrs, reps, st, cfg = self.oe.kernel_args()
        return Estimator(m_ptrs, d_ptrs, reps, st, cfg)

    def clear(self) -> None:
        """After a reset: no segment yet (the next one starts at the detector's first sample)."""
        self.ring.first[:] = -1

    def state_dict(self) -> dict:
        """The estimator's state and the ring, as tensors (a checkpoint)."""
        d = {**self.oe.state_dict(), **{f"ring.{k}": v for k, v in self.ring._asdict().items()}}
        return {k: torch.from_numpy(np.array(v)) for k, v in d.items()}

    def load_state_dict(self, d: dict) -> None:
        d = {k: v.numpy() for k, v in d.items()}
        self.oe.load_state_dict(d)
        for k, v in self.ring._asdict().items():
            v[...] = d[f"ring.{k}"]


def run_samples(*, plant, k0: int, k_reset: int, state: StepState, rung: Rung, compiled: bool = True) -> None:
    """The front door of the rung's epoch (manip.kernels.step.run_samples' contract, with the
    group's Rung): compiled, or (``compiled=False``) the same samples from Python."""
    check_state(state, k0, k_reset)
    if rung.count.shape[0] != state.ep.xd.shape[0]:
        raise InputError(f"rung: {rung.count.shape[0]} seeds, the state {state.ep.xd.shape[0]}")
    step, set_const = rung.oe.step_fn, rung.oe.set_const_fn
    if compiled:
        mj_step, model_ptr, data_ptr = stepping.pointers(plant.model, plant.data)
        jit.call(oe_epoch, mj_step, set_const, model_ptr, data_ptr, k0, k_reset, state, rung.estimator(), rung.ring,
                 rung.meas, rung.u, rung.count)
        return
    e = rung.estimator()
    for j in range(state.ep.xd.shape[1]):
        jit.call(completed_samples, j, k0 + j, k_reset, state, rung.meas, rung.u, rung.count)
        jit.call(feed, step, set_const, state, e, rung.ring, rung.meas, rung.u, rung.count, state.c.dt)
        jit.call(est_step, j, k0 + j, k_reset, state)
        mujoco.mj_step(plant.model, plant.data)
