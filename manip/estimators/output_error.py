"""Output-error identification of the payload, online: the maximum-likelihood estimate of the
payload's parameters (and of the switch state, a nuisance) from the measured q since the switch,
the plant simulated by MuJoCo (issue 30's rung ``output-error``).

The model of the measurements is the bound's (manip.estimators.bound): y_k = q_k(theta) + n_k,
theta = (the estimated payload parameters, q0, q0'), white noise of std sigma, the commands known.
The estimate after sample L minimises

    sum_{k=1..L} |y_k - q_k(theta)|^2 / sigma^2 + (theta - m)^T Lambda (theta - m)

(Lambda a diagonal prior precision: the switch state's estimate, e.g. the measured q at the
switch with std sigma, which is the bound's sample k = 0, and a weak prior on the payload), by
Gauss-Newton about a linearisation point theta_ref:

    q_k(theta) ~ q_k(theta_ref) + J_k z,   z = (theta - theta_ref) / s   (s: theta_ref's payload
    entries, so z is relative there; 1 for the state),
    z_hat = (sum J^T J / sigma^2 + Lambda_z)^-1 (sum J^T r / sigma^2 + Lambda_z (m - theta_ref) / s),

r_k = y_k - q_k(theta_ref). Each seed keeps one MjModel (a manip.physics.plant.Plant) of
1 + n_theta members that replay the segment's commands: member 0 at theta_ref, member i at
theta_ref with entry i moved by its step (forward differences: J_k's column i is
(q_k^(i) - q_k^(0)) / step). Every sample steps the members once (the sensitivities carried
forward along the segment: 1 + n_theta member-steps, ~7 us of CPU on the arm) and adds the sample to the
normal equations, so an estimate and its covariance follow every sample. When the estimate has
moved from theta_ref far enough that the linearisation's error (~ z^2) is no longer small against
its own standard deviation (z_j^2 > tau std_j for some entry), theta_ref moves to the (clipped)
estimate and the segment is replayed from the switch with the recorded commands and
measurements: one Gauss-Newton iteration, warm-started. Replays are paid from a credit of
member-steps (``budget`` per sample), so that the cost per sample stays bounded however long the
segment; once the estimate has settled, replays stop. The estimate is clipped to the training
ranges; theta_ref too.

Measured (scripts/bound_efficiency.py, bound_cost.py; arm, realistic, 18 holds): ~8 re-linearisations
per 0.5 s hold, 13-15 replay member-steps per sample beside the 8 of the extension; ~20 us of CPU
per seed-sample with 8 seeds (the 8 members stepped once alone: 7 us). TAU 0.3 leaves the estimate
within 0.14 bound stds (median 0.001) of a fully converged one (TAU 0.01, 10x the replays); TAU 1
within 1.3 (median 0.003). The steps: estimates move by < 1e-3 bound stds between 1e-5 and 1e-7.

A payload with shape (issue 31, the arm, estimate="rigid"): theta's payload entries are its linear
parameters (M, M cx, M cy, I, B, K) (RIGID_PARAMS). Each member is written as the physical payload
(write_rigid: body_ipos (cx, cy, 0), body_inertia (I_com/2, I_com/2, I_com)), then mj_setConst, then
body_sameframe 0 (mj_setConst sets 1 for an |ipos| below ~1e-6 m, which would ignore a step of M cx at 0).
M cx and M cy are scaled by M COM_RANGE (payload_scale, absolute: they may be 0), I by at least M COM_RANGE^2;
theta_ref and the estimate are kept physical (physical: |cx|, |cy| <= 0.08 m, then I_com >= 0). Measured
(scripts/bound_rigid_efficiency.py, bound_cost.py --rigid; 30 shaped holds, realistic): ~14
re-linearisations per 0.5 s hold, 30-40 replay member-steps per sample beside the 11 of the extension,
43-50 us of CPU per seed-sample with 8 seeds; efficiency ratio 0.9-1.1 at 0.5 and 1 s (each error over
its hold's bound), the estimate within 0.09 bound stds (90 %) of a fully converged one at 0.5 s; noise-free
every parameter within 1e-7 by 0.25 s (SIGMA_FLOOR_RIGID, EXACT_STD).

Compiled (numba), with MuJoCo's own mj_step (and mj_setConst where a model needs it) called from
compiled code. The front door is the class `OutputError`; `update_all` is the compiled kernel an
integrator calls from its own compiled loop (its arguments: `OutputError.kernel_args`). The members
(their payloads, steps and samples) and the containers live in manip.estimators.output_error_members.
"""
from __future__ import annotations

import math

import numba
import numpy as np
from numba import typed

from ..errors import InputError
from ..physics import stepping
from ..physics.payloads import COM_RANGE, GYRATION_RANGE, RIGID_PARAMS
from ..physics.plant import Plant, model_info
from ..physics.stepping import mujoco_set_const_function, mujoco_step_function
from .bound import estimate_spec
from .output_error_members import (
    NEEDS_SET_CONST,
    Config,
    State,
    add_sample,
    member_payloads,
    members_ok,
    payload_scale,
    physical,
    replica,
    start_members,
    step_members,
)

PARAMS = ("M", "B", "K")
REL_STEP = 1e-6    # forward-difference step of a payload parameter, relative to theta_ref's value
STATE_STEP = 1e-6  # ... of q0 [rad or m] and q0' [rad/s or m/s]
TAU = 0.3          # re-linearise when some z_j^2 > TAU std_j (the linearisation error ~ z^2 against the std)
BUDGET = 4.0       # replay member-steps earned per sample, per member of the replica (amortised)
CREDIT0 = 64.0     # replay member-steps per member available at a switch (the first iterations)
MAX_ITER = 4       # Gauss-Newton iterations per sample at most
SIGMA_FLOOR = 1e-9  # [rad or m] the noise std assumed when the sensing is exact
# A shape's (rigid) exact sensing: six parameters are determined later (a hold's I std at 0.25 s can be 100x
# its value at 3e-5 rad), so the floor is lower (the prior's pull on the estimate goes as the floor^2: ~4e-6
# at 1e-9) and the re-linearisation test's std at most EXACT_STD [z units] (else the test, which compares
# the linearisation error with the floor's std, stops the iterations short of exact); measured
# (scripts/bound_rigid_efficiency.py --exact, 30 shaped holds): every parameter within 1e-7 by 0.2 s
SIGMA_FLOOR_RIGID, EXACT_STD = 1e-11, 1e-7
# ---- the estimate -----------------------------------------------------------------------------
@numba.njit(cache=True)
def cholesky_inverse(N, L, out):
    """out = N^-1 for a symmetric positive definite N (T, T) given by its lower triangle, through
    its Cholesky factor L (scratch, (T, T)). False if N is not positive definite."""
    T = N.shape[0]
    for i in range(T):
        for j in range(i + 1):
            acc = N[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            if i == j:
                if not acc > 0.0:
                    return False
                L[i, i] = math.sqrt(acc)
            else:
                L[i, j] = acc / L[j, j]
    for i in range(T):  # out holds L^-1 (lower), then L^-T L^-1
        for j in range(T):
            out[i, j] = 0.0
        out[i, i] = 1.0 / L[i, i]
        for j in range(i):
            acc = 0.0
            for k in range(j, i):
                acc -= L[i, k] * out[k, j]
            out[i, j] = acc / L[i, i]
    for i in range(T):
        for j in range(i + 1):
            acc = 0.0
            for k in range(i, T):
                acc += out[k, i] * out[k, j]
            L[i, j] = acc
    for i in range(T):
        for j in range(i + 1):
            out[i, j] = L[i, j]
            out[j, i] = L[i, j]
    return True


@numba.njit(cache=True)
def solve(s, st, cfg):
    """Seed s's Gauss-Newton step z from theta_ref (module doc), its estimate (payload entries
    clipped to the ranges; a shape's made physical too) and covariance. Returns the re-linearisation measure max_a
    dz_a^2 / std_a (z units), dz the clipped estimate's distance from theta_ref; -1 if the
    normal matrix is not positive definite (the estimate is then left as it was)."""
    T, P = st.z.shape[1], cfg.est.shape[0]
    w = st.work[s]
    N, L, inv, D, rhs = w[:T], w[T:2 * T], w[2 * T:3 * T], w[3 * T], w[3 * T + 1]
    isig2 = 1.0 / cfg.sigma**2
    for a in range(T):
        lam = st.prec[s, a] * st.scale[s, a] ** 2
        for c in range(a + 1):
            N[a, c] = st.A[s, a, c] * isig2
        N[a, a] += lam
        rhs[a] = st.b[s, a] * isig2 + lam * (st.mean[s, a] - st.ref[s, a]) / st.scale[s, a]
        D[a] = math.sqrt(N[a, a]) if N[a, a] > 0 else 1.0
    for a in range(T):
        for c in range(a + 1):
            N[a, c] /= D[a] * D[c]
    if not cholesky_inverse(N, L, inv):
        return -1.0
    for a in range(T):
        acc = 0.0
        for c in range(T):
            acc += inv[a, c] * rhs[c] / D[c]
        st.z[s, a] = acc / D[a]
        v = st.ref[s, a] + st.scale[s, a] * st.z[s, a]
        if a < P:
            v = min(max(v, cfg.lo[a]), cfg.hi[a])
        st.est[s, a] = v
        for c in range(T):
            st.cov[s, a, c] = inv[a, c] / (D[a] * D[c]) * st.scale[s, a] * st.scale[s, c]
    if cfg.rigid:
        physical(st.est[s], st.known[s], cfg)
    crit = 0.0
    for a in range(T):
        dz = (st.est[s, a] - st.ref[s, a]) / st.scale[s, a]
        crit = max(crit, dz * dz / min(math.sqrt(inv[a, a] / D[a] ** 2), cfg.std_cap))
    return crit


@numba.njit(cache=True)
def linearise_at_ref(set_const, m_ptr, d_ptr, rep, s, st, cfg):
    """Seed s linearised about its theta_ref (State.ref): each entry's scale (payload_scale), the
    normal equations emptied, the members started there (start_members)."""
    T, P = st.z.shape[1], cfg.est.shape[0]
    for a in range(T):
        st.scale[s, a] = payload_scale(s, st, cfg, a) if a < P else 1.0
        st.b[s, a] = 0.0
        for c in range(T):
            st.A[s, a, c] = 0.0
    start_members(set_const, m_ptr, d_ptr, rep, s, st, cfg)


@numba.njit(cache=True)
def relinearise(step, set_const, m_ptr, d_ptr, rep, s, st, cfg):
    """theta_ref of seed s moves to its estimate and the segment is replayed from the switch with
    the recorded commands and measurements (one Gauss-Newton iteration); paid from the credit."""
    R, T = rep.qpos.shape[0], st.z.shape[1]
    for a in range(T):
        st.ref[s, a] = st.est[s, a]
    linearise_at_ref(set_const, m_ptr, d_ptr, rep, s, st, cfg)
    jcol = st.work[s, 3 * T]  # scratch (the solve's D, rewritten by it)
    for k in range(st.n[s]):
        step_members(step, m_ptr, d_ptr, rep, st.hist_u[s, k])
        if not members_ok(rep):
            st.active[s] = -1
            return
        add_sample(rep, s, st, cfg.h, st.hist_y[s, k], jcol)
    st.credit[s] -= R * st.n[s]
    st.stats[s, 0] += 1
    st.stats[s, 1] += R * st.n[s]


@numba.njit(cache=True)
def update_seed(step, set_const, m_ptr, d_ptr, rep, s, st, cfg, u, y):
    """Seed s's next sample: the command u (nd) applied over the last step and the q measured
    after it, y (nd). The members step once and the sample joins the normal equations; the
    estimate follows; re-linearised (at most max_iter times) while it has moved too far from
    theta_ref and the credit pays for a replay of the segment."""
    if st.active[s] != 1:
        return
    R = rep.qpos.shape[0]
    L, cap = st.n[s], st.hist_u.shape[1]
    if L < cap:
        for d in range(u.shape[0]):
            st.hist_u[s, L, d] = u[d]
            st.hist_y[s, L, d] = y[d]
    step_members(step, m_ptr, d_ptr, rep, u)
    if not members_ok(rep):  # a replay left the plant's range: the seed is lost until its next reset
        st.active[s] = -1
        return
    add_sample(rep, s, st, cfg.h, y, st.work[s, 3 * st.z.shape[1]])
    st.n[s] = L + 1
    st.credit[s] += cfg.budget * R
    crit = solve(s, st, cfg)
    it = 0
    while crit > cfg.tau and it < cfg.max_iter and st.n[s] <= cap and st.credit[s] >= R * st.n[s]:
        relinearise(step, set_const, m_ptr, d_ptr, rep, s, st, cfg)
        if st.active[s] != 1:
            return
        crit = solve(s, st, cfg)
        it += 1


@numba.njit(nogil=True, cache=True)
def update_all(step, set_const, m_ptrs, d_ptrs, reps, st, cfg, u, y):
    """One sample for every seed: u, y (N, nd) (update_seed). What an integrator's compiled loop
    calls each 2 ms with OutputError.kernel_args()."""
    for s in range(st.n.shape[0]):
        update_seed(step, set_const, m_ptrs[s], d_ptrs[s], reps[s], s, st, cfg, u[s], y[s])


@numba.njit(nogil=True, cache=True)
def update_steps(step, set_const, m_ptrs, d_ptrs, reps, st, cfg, u, y, out):
    """update_all for T samples in turn: u, y (T, N, nd); out (T, N, P) receives each sample's
    (clipped) payload estimate. One call per block: a call from Python unboxes its containers
    (~30-70 us here), which a per-sample call would pay every 2 ms."""
    P = cfg.est.shape[0]
    for k in range(u.shape[0]):
        update_all(step, set_const, m_ptrs, d_ptrs, reps, st, cfg, u[k], y[k])
        for s in range(st.n.shape[0]):
            for a in range(P):
                out[k, s, a] = st.est[s, a]


@numba.njit(nogil=True, cache=True)
def catch_up_seed(step, set_const, m_ptr, d_ptr, rep, s, st, cfg, u, y):
    """update_seed for T samples of seed s alone: u, y (T, nd). After a switch found late (a
    detector's segment starts before the sample that found it), the reset at the segment's start
    is followed by the samples since, kept by the caller."""
    for k in range(u.shape[0]):
        update_seed(step, set_const, m_ptr, d_ptr, rep, s, st, cfg, u[k], y[k])


@numba.njit(cache=True)
def reset_seed(set_const, m_ptr, d_ptr, rep, s, st, cfg):
    """A switch for seed s: theta_ref at the prior mean (State.mean, payload clipped), the segment
    empty, the credit CREDIT0 per member, the members started; the estimate is the prior's."""
    R = rep.qpos.shape[0]
    T, P = st.z.shape[1], cfg.est.shape[0]
    for a in range(T):
        v = st.mean[s, a]
        if a < P:
            v = min(max(v, cfg.lo[a]), cfg.hi[a])
        st.ref[s, a] = v
    if cfg.rigid:
        physical(st.ref[s], st.known[s], cfg)
    st.n[s] = 0
    st.credit[s] = cfg.credit0 * R
    st.active[s] = 1
    st.stats[s, 0], st.stats[s, 1] = 0, 0
    linearise_at_ref(set_const, m_ptr, d_ptr, rep, s, st, cfg)
    solve(s, st, cfg)


@numba.njit(nogil=True, cache=True)
def reset_seeds(set_const, m_ptrs, d_ptrs, reps, st, cfg, which):
    """reset_seed for each seed s with which[s] != 0."""
    for s in range(st.n.shape[0]):
        if which[s]:
            reset_seed(set_const, m_ptrs[s], d_ptrs[s], reps[s], s, st, cfg)


# ---- the front door ---------------------------------------------------------------------------
DEFAULT_RANGES = {"arm": ((1.0, 9.0), (1.0, 8.0), (1.0, 9.0)), "cart": ((1.0, 9.0),)}  # estimation-arm, -cart
DEFAULT_ESTIMATE = {"arm": (0, 1, 2), "cart": (0,)}
# A shape's linear parameters (estimate="rigid"): M as above, M cx and M cy within M's top times COM_RANGE, I
# up to M's top times (the largest radius of gyration^2 + 2 COM_RANGE^2), B and K as above
_I_TOP = 9.0 * (GYRATION_RANGE[1] ** 2 + 2 * COM_RANGE[1] ** 2)
DEFAULT_RIGID_RANGES = ((1.0, 9.0), (9.0 * COM_RANGE[0], 9.0 * COM_RANGE[1]), (9.0 * COM_RANGE[0], 9.0 * COM_RANGE[1]),
                        (0.0, _I_TOP), (1.0, 8.0), (1.0, 9.0))


def _positive(name: str, v, upper: float = math.inf) -> float:
    """v as a float, checked finite and in (0, upper)."""
    if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not 0 < v < upper:
        raise InputError(f"{name}={v!r}: expected a finite number in (0, {upper:g})")
    return float(v)


def _ranges(ranges, rigid: bool, est: tuple, model: str) -> np.ndarray:
    """(P, 2) the training ranges checked: lo <= hi, finite, lo > 0 (relative entries), but for a shape's
    M cx, M cy any sign and for I lo >= 0."""
    default = np.array(DEFAULT_RIGID_RANGES)[list(est)] if rigid else DEFAULT_RANGES[model]
    rng = np.array(default if ranges is None else ranges, dtype=float).reshape(-1, 2)
    j = np.array(est) if rigid else np.full(len(est), -1)
    bad_lo = np.where((j == 1) | (j == 2), False, np.where(j == 3, rng[:, 0] < 0, rng[:, 0] <= 0)) \
        if rng.shape == (len(est), 2) else True
    if rng.shape != (len(est), 2) or not np.isfinite(rng).all() or np.any(bad_lo) or (rng[:, 1] < rng[:, 0]).any():
        names = " of " + ", ".join(RIGID_PARAMS[j] for j in est) if rigid else ""
        raise InputError(f"ranges={ranges!r}: expected ({len(est)}, 2){names}, lo, hi with 0 < lo <= hi"
                         + (" (M cx, M cy: any lo <= hi; I: 0 <= lo)" if rigid else ""))
    return rng


class OutputError:
    """The output-error estimator for N seeds (module doc), each with its own MjModel of
    1 + n_theta replaying members.

        oe = OutputError(model="arm", n=8, sigma=3e-5)   # estimate="rigid": a payload with shape
        oe.reset(q0=y0, qd0=v0, qd0_std=0.5)     # at a switch (all seeds, or seeds=mask)
        oe.update(u, y)                          # every sample: u (N, nd) applied, y (N, nd) measured after it
        oe.estimate, oe.covariance, oe.switch_state, oe.state_now
        oe.update_many(u, y)                     # or T samples at once: (N, T, nd) each; estimates (N, T, P)
        oe.reset([s], ...); oe.catch_up(s, u, y) # a switch found late: seed s from the segment's start

    model "arm" or "cart"; sigma the q error std [rad or m] (`SensorSpec.q_error_std`; 0 means
    exact sensing: SIGMA_FLOOR, a shape's SIGMA_FLOOR_RIGID, is used); ranges (P, 2) the training
    range of each estimated parameter (default the experiments': arm M 1-9, B 1-8, K 1-9; cart M 1-9); estimate which of
    (M, B, K) are estimated (default arm all, cart M), or on the arm "rigid" (or names of RIGID_PARAMS
    with Mcx, Mcy or I: manip.estimators.bound.is_rigid): a payload with shape, its linear parameters
    (M, M cx, M cy, I, B, K), the members written as the physical payload (write_rigid) with mj_setConst
    (default ranges DEFAULT_RIGID_RANGES; M cx, M cy may be negative); capacity the longest segment that
    can be re-linearised [samples] (later samples still join the estimate)."""

    def __init__(self, *, model: str, n: int, sigma: float, ranges=None, estimate=None, capacity: int = 1024,
                 rel_step: float = REL_STEP, state_step: float = STATE_STEP, tau: float = TAU,
                 budget: float = BUDGET, credit0: float = CREDIT0, max_iter: int = MAX_ITER):
        info = model_info(model)
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise InputError(f"n={n!r}: expected a number of seeds >= 1")
        if isinstance(capacity, bool) or not isinstance(capacity, (int, np.integer)) or capacity < 1:
            raise InputError(f"capacity={capacity!r}: expected a number of samples >= 1")
        if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 0:
            raise InputError(f"max_iter={max_iter!r}: expected an integer >= 0")
        if isinstance(sigma, bool) or not isinstance(sigma, (int, float)) or not (math.isfinite(sigma) and sigma >= 0):
            raise InputError(f"sigma={sigma!r}: expected the q error std, finite and >= 0")
        rigid, est = estimate_spec(model, estimate)
        rng = _ranges(ranges, rigid, est, model)
        self.model, self.n, self.nd, self.P, self.rigid = model, int(n), len(info.joints), len(est), rigid
        T, self.W = self.P + 2 * self.nd, 6 if rigid else 3
        floor = SIGMA_FLOOR_RIGID if rigid else SIGMA_FLOOR
        self.cfg = Config(max(float(sigma), floor), _positive("rel_step", rel_step, 0.01),
                          _positive("state_step", state_step, 0.01), _positive("tau", tau),
                          _positive("budget", budget), _positive("credit0", credit0), int(max_iter),
                          NEEDS_SET_CONST[model] or rigid, np.array(est, dtype=np.int64), rng[:, 0].copy(),
                          rng[:, 1].copy(), np.array([rel_step] * self.P + [state_step] * 2 * self.nd, float), rigid,
                          COM_RANGE[1], EXACT_STD if rigid and sigma == 0 else math.inf)
        self.plants = [Plant(model, T + 1) for _ in range(self.n)]
        self.reps = typed.List([replica(p) for p in self.plants])
        self.m_ptrs, self.d_ptrs = stepping.addresses(self.plants)
        z = lambda *shape: np.zeros((self.n, *shape))  # noqa: E731
        self.st = State(z(T), np.ones((self.n, T)), z(self.W), z(T, T), z(T), z(T), np.ones((self.n, T)), z(T), z(T),
                        z(T, T), np.zeros(self.n, np.int64), z(), np.zeros(self.n, np.int64),
                        z(int(capacity), self.nd), z(int(capacity), self.nd), np.zeros((self.n, 2), np.int64),
                        z(3 * T + 2, T))
        self.step_fn, self.set_const_fn = mujoco_step_function(), mujoco_set_const_function()

    def kernel_args(self) -> tuple:
        """update_all's arguments but the sample's (u, y): update_all(*oe.kernel_args(), u, y)."""
        return self.step_fn, self.set_const_fn, self.m_ptrs, self.d_ptrs, self.reps, self.st, self.cfg

    def reset(self, seeds=None, *, q0, qd0, q0_std=None, qd0_std: float = 1.0, mean=None, std=None,
              known=None) -> None:
        """A switch for ``seeds`` (a boolean mask or indices; default all): the prior of the switch
        state, q0 (N, nd) with std ``q0_std`` (default sigma: q0 the q measured at the switch) and
        qd0 (N, nd) with std ``qd0_std`` [rad/s or m/s]; of the estimated payload parameters,
        ``mean`` (N, P) with ``std`` (default the middle of the ranges, std range / sqrt 12);
        ``known`` (N, 3) the (M, B, K) of the parameters not estimated (default 0; a shape's: (N, 6) of
        RIGID_PARAMS, M > 0 where M is not estimated)."""
        which = np.zeros(self.n, bool)
        which[np.arange(self.n) if seeds is None else seeds] = True
        P, nd, cfg = self.P, self.nd, self.cfg
        lo, hi = cfg.lo, cfg.hi
        args = {"q0": (q0, nd), "qd0": (qd0, nd), "mean": ((lo + hi) / 2 if mean is None else mean, P),
                "std": ((hi - lo) / math.sqrt(12) if std is None else std, P),
                "q0_std": (cfg.sigma if q0_std is None else q0_std, nd), "qd0_std": (qd0_std, nd),
                "known": (np.zeros(self.W) if known is None else known, self.W)}
        v = {}
        for name, (val, width) in args.items():
            a = np.broadcast_to(np.asarray(val, float), (self.n, width)) if np.ndim(val) < 2 else np.asarray(val, float)
            if a.shape != (self.n, width) or not np.isfinite(a).all():
                raise InputError(f"{name}: expected finite values of shape ({self.n}, {width}) or ({width},)")
            v[name] = a
        for name in ("std", "q0_std", "qd0_std"):
            if (v[name] <= 0).any():
                raise InputError(f"{name}: expected stds > 0")
        if self.rigid and cfg.est[0] != 0 and (v["known"][which, 0] <= 0).any():
            raise InputError("known: a shape's M, not estimated, is known: expected M > 0")
        st = self.st
        st.mean[which] = np.concatenate([v["mean"], v["q0"], v["qd0"]], axis=1)[which]
        st.prec[which] = 1.0 / np.concatenate([v["std"], v["q0_std"], v["qd0_std"]], axis=1)[which] ** 2
        st.known[which] = v["known"][which]
        reset_seeds(self.set_const_fn, self.m_ptrs, self.d_ptrs, self.reps, st, cfg, which.astype(np.int64))

    def update(self, u, y) -> None:
        """The next sample of every seed: u (N, nd) the command applied over the last step [N m or
        N], y (N, nd) the q measured after it [rad or m]."""
        u, y = (np.ascontiguousarray(a, dtype=float) for a in (u, y))
        for name, a in (("u", u), ("y", y)):
            if a.shape != (self.n, self.nd):
                raise InputError(f"{name}: expected shape ({self.n}, {self.nd}), got {a.shape}")
            if not np.isfinite(a).all():
                raise InputError(f"{name}: non-finite values")
        update_all(*self.kernel_args(), u, y)

    def update_many(self, u, y) -> np.ndarray:
        """T samples in one compiled call: u, y (N, T, nd) as for update, sample by sample.
        Returns the estimate after each (N, T, P)."""
        u, y = (np.asarray(a, dtype=float) for a in (u, y))
        for name, a in (("u", u), ("y", y)):
            if a.ndim != 3 or a.shape[0] != self.n or a.shape[2] != self.nd or a.shape != u.shape:
                raise InputError(f"{name}: expected shape ({self.n}, T, {self.nd}), as u, got {a.shape}")
            if not np.isfinite(a).all():
                raise InputError(f"{name}: non-finite values")
        out = np.empty((u.shape[1], self.n, self.P))
        update_steps(*self.kernel_args(), np.ascontiguousarray(u.transpose(1, 0, 2)),
                     np.ascontiguousarray(y.transpose(1, 0, 2)), out)
        return out.transpose(1, 0, 2).copy()

    def catch_up(self, seed: int, u, y) -> None:
        """Samples of one seed alone, in turn: u, y (T, nd) (catch_up_seed: a switch found late)."""
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < self.n:
            raise InputError(f"seed={seed!r}: expected an index in [0, {self.n})")
        u, y = (np.ascontiguousarray(a, dtype=float) for a in (u, y))
        if u.ndim != 2 or u.shape[1] != self.nd or y.shape != u.shape or not (np.isfinite(u).all() and
                                                                           np.isfinite(y).all()):
            raise InputError(f"u, y: expected finite arrays of one shape (T, {self.nd}), got {u.shape}, {y.shape}")
        s = int(seed)
        catch_up_seed(self.step_fn, self.set_const_fn, self.m_ptrs[s], self.d_ptrs[s], self.reps[s], s, self.st,
                      self.cfg, u, y)

    def state_dict(self) -> dict:
        """Everything needed to go on exactly (a checkpoint): the State's arrays and each seed's
        members' state (qpos, qvel (N, R, nd)); numpy arrays by name."""
        out = {f"st.{k}": v.copy() for k, v in self.st._asdict().items()}
        out["members.qpos"] = np.stack([r.qpos for r in self.reps])
        out["members.qvel"] = np.stack([r.qvel for r in self.reps])
        return out

    def load_state_dict(self, d: dict) -> None:
        """Restore a state_dict of an OutputError built with the same arguments: bit for bit the
        same estimates from then on."""
        for k, v in self.st._asdict().items():
            a = np.asarray(d.get(f"st.{k}"))
            if a.shape != v.shape:
                raise InputError(f"state_dict: st.{k} of shape {a.shape}, expected {v.shape}")
            v[...] = a
        for s, rep in enumerate(self.reps):
            member_payloads(self.set_const_fn, self.m_ptrs[s], self.d_ptrs[s], rep, s, self.st, self.cfg)
            rep.qpos[...] = d["members.qpos"][s]
            rep.qvel[...] = d["members.qvel"][s]

    @property
    def estimate(self) -> np.ndarray:
        """(N, P) the estimated payload parameters, clipped to the ranges [model units] (a shape's: the
        linear parameters of RIGID_PARAMS, physical; manip.physics.payloads.physical_of gives cx, cy, I_com)."""
        return self.st.est[:, :self.P].copy()

    @property
    def covariance(self) -> np.ndarray:
        """(N, n_theta, n_theta) the estimate's covariance (Gauss-Newton, at theta_ref; payload
        entries first, then q0, q0') [model units^2]."""
        return self.st.cov.copy()

    @property
    def switch_state(self) -> np.ndarray:
        """(N, 2 nd) the estimated state at the switch (q0, q0')."""
        return self.st.est[:, self.P:].copy()

    @property
    def state_now(self) -> np.ndarray:
        """(N, 2 nd) the estimated plant state (q, q') after the latest sample: member 0's state
        (theta_ref) moved along the members' differences by the Gauss-Newton step z. What a
        detected switch's reset takes as its switch state (with a std of the caller's choosing)."""
        out = np.empty((self.n, 2 * self.nd))
        for s, rep in enumerate(self.reps):
            x = np.concatenate([rep.qpos, rep.qvel], axis=1)  # (R, 2 nd)
            out[s] = x[0] + ((x[1:] - x[0]) / self.cfg.h[:, None] * self.st.z[s][:, None]).sum(axis=0)
        return out

    @property
    def lost(self) -> np.ndarray:
        """(N,) bool: seeds whose replay left the plant's range since their reset (estimate frozen)."""
        return self.st.active == -1

    @property
    def replays(self) -> np.ndarray:
        """(N, 2) since each seed's reset: re-linearisations, replay member-steps."""
        return self.st.stats.copy()
