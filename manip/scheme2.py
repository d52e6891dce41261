"""Scheme 2 (Section 5, Fig. 14): an estimation network outputs the object's physical
parameters, expert preprocessing Psi turns them into the feedforward command, all trained by
feedback-error-learning with u_fb as the command error.

    u_ff = tau_known(desired) + sum_j p_hat_j Psi_j(desired)                        (eqn 11)

Cart: Psi_M, Psi_B, Psi_K = x_d'', x_d', x_d (the 1-DOF case of eqn 11; the paper's Fig. 16
estimates M alone). Arm: tau_known = tau_idm, the bare arm's analytic inverse dynamics (eqn
10, checked against mj_inverse by `manip verify`), and Psi either the verified analytic
eqns 12-17 or small expert networks learned jointly. Parameters not estimated are known:
their training range is a single value, used in tau_known.
"""
from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np
import torch

from . import runs, twolink
from .errors import InputError
from .feedback import GAINS
from .fel import CAUSES, COMMAND_BOUND, N_SOMATIC, STATE_BOUND, hold_still
from .loop import ArrayRecorder, BatchedPlants, Kind, load_rng_states, rng_states
from .loop import train as loop_train
from .networks import EstimationNetwork, PsiExperts
from .payloads import Payload
from .trajectory import DEFAULT_SPECS, POS, VEL, OUSpec, OUTrajectory

PARAMS = ("M", "B", "K")


@dataclass(frozen=True)
class EstimationConfig:
    """One scheme-2 experiment."""

    experiment: str = "estimation-cart"
    model: str = "cart"                         # cart | arm
    estimate: str = "M"                         # which parameters the network outputs: M or MBK
    psi: str = "analytic"                       # analytic | learned (arm: expert networks)
    M_range: tuple[float, ...] = (1.0, 9.0)     # training range [kg]; one value = known
    B_range: tuple[float, ...] = (0.0,)         # [N s/m]
    K_range: tuple[float, ...] = (0.0,)         # [N/m]
    objects: tuple[Payload, ...] = ()           # train on these instead of the range
    test_objects: tuple[Payload, ...] = ()      # tested after learning, frozen
    hidden: int = 30                            # estimation network hidden units
    psi_hidden: int = 32                        # hidden units of each learned Psi expert
    eta_est: float = 1e-3                       # learning rate of the estimation network, per sample
    eta_psi: float = 1e-5                       # learning rate of the Psi experts, per sample
    eta_final: float = 1.0                      # both rates decay exponentially to this fraction by the end of learning
    seeds: int = 8
    seed: int = 0
    sim_seconds: float = 2000.0                 # learning phase [s]
    test_epochs: int = 6                        # epochs per test object (each run twice: learned, feedback only)
    epoch: float = 1.0                          # an object is held this long [s]
    traj_lam: float = DEFAULT_SPECS["cart"].lam            # OU pole [1/s]
    traj_std: tuple[float, ...] = DEFAULT_SPECS["cart"].std  # OU position std per dof [m or rad]
    traj_center: tuple[float, ...] = DEFAULT_SPECS["cart"].center  # OU mean position per dof
    kp: tuple[float, ...] = GAINS["cart"][0]    # feedback gains per dof (manip.feedback)
    kd: tuple[float, ...] = GAINS["cart"][1]
    somatic_scale: tuple[float, ...] = ()       # divisors of (x'', x', x, u) per dof; () = auto
    normalize_samples: bool = False             # each somatic sample (x'', x', x, u) scaled to unit length
    somatic_stride: int = 1                     # the 4 somatic samples are this many 2 ms steps apart (1: the last four)
    hold: float = 0.0                           # hold each estimate where |Psi_j| < hold * its RMS; 0 = off
    metric_every: float = 10.0                  # [s]
    trace_seconds: float = 10.0                 # full-rate signals kept at the end of learning [s]
    checkpoint_every: float = 1000.0            # [s] of simulated time
    threads: int = 0                            # parallel seed groups; 0 = one per core

    @property
    def ndof(self) -> int:
        return len(self.traj_std)

    @property
    def est_index(self) -> list[int]:
        return [PARAMS.index(c) for c in self.estimate]

    def ranges(self) -> np.ndarray:
        """(3, 2) lower and upper bound of M, B, K."""
        return np.array([[r[0], r[-1]] for r in (self.M_range, self.B_range, self.K_range)], dtype=float)

    def resolved(self) -> "EstimationConfig":
        if self.model not in ("cart", "arm"):
            raise InputError(f"model {self.model!r}: expected cart or arm")
        if self.estimate not in ("M", "MBK"):
            raise InputError(f"estimate {self.estimate!r}: expected M or MBK")
        if self.psi not in ("analytic", "learned"):
            raise InputError(f"psi {self.psi!r}: expected analytic or learned")
        nd = 1 if self.model == "cart" else 2
        for name in ("traj_std", "traj_center", "kp", "kd"):
            if len(getattr(self, name)) != nd:
                raise InputError(f"{name}={getattr(self, name)}: expected {nd} value(s), one per joint")
        r = self.ranges()
        for j, p in enumerate(PARAMS):
            rng = getattr(self, f"{p}_range")
            if len(rng) not in (1, 2) or not np.isfinite(rng).all() or r[j, 0] > r[j, 1] or r[j, 0] < 0 or \
                    (p == "M" and r[j, 0] <= 0):
                raise InputError(f"{p}_range={rng}: expected one value or lo,hi with "
                                 f"0 {'<' if p == 'M' else '<='} lo <= hi")
            if p not in self.estimate and r[j, 0] != r[j, 1]:
                raise InputError(f"{p}_range={rng}: {p} is not estimated (estimate={self.estimate}), so it is known: "
                                 "give one value")
        for o in (*self.objects, *self.test_objects):
            for j, p in enumerate(PARAMS):
                if p not in self.estimate and getattr(o, p) != r[j, 0]:
                    raise InputError(f"object {o.name}: {p}={getattr(o, p)}, but {p} is known to be {r[j, 0]}")
        if not self.test_objects:
            raise InputError("test_objects: expected at least one")
        for name in ("sim_seconds", "epoch", "traj_lam", "metric_every", "trace_seconds", "checkpoint_every"):
            if not getattr(self, name) > 0:
                raise InputError(f"{name}={getattr(self, name)!r}: expected > 0")
        if min(self.hidden, self.psi_hidden, self.seeds, self.somatic_stride) < 1 or self.test_epochs < 2 or self.seed < 0:
            raise InputError("hidden, psi_hidden, seeds, somatic_stride must be >= 1, test_epochs >= 2, seed >= 0")
        scale = self.somatic_scale or auto_somatic_scale(self)
        if len(scale) != 4 * nd or min(scale) <= 0:
            raise InputError(f"somatic_scale {scale}: expected {4 * nd} numbers > 0")
        return dataclasses.replace(self, somatic_scale=tuple(round(float(v), 4) for v in scale))


def auto_somatic_scale(cfg: EstimationConfig) -> tuple[float, ...]:
    """Per dof, the stationary std of the desired x'', x', x, and the RMS command that the
    middle of the training range needs on a 20 s sample of the desired trajectory."""
    tr = OUTrajectory(OUSpec(cfg.traj_lam, cfg.traj_std, cfg.traj_center), 0.002, [np.random.default_rng(12345)])
    xd = tr.sample(10000)
    u = known_and_psi(cfg.model, xd, cfg.ranges().mean(axis=1), [], _arm() if cfg.model == "arm" else None)[0][0]
    u_rms, std = np.sqrt((u**2).mean(axis=0)), tr.stationary_std()
    return tuple(v for d in range(cfg.ndof) for v in (*std[d], u_rms[d]))


@functools.lru_cache(maxsize=1)
def _arm():
    """ArmParams of the packaged two-link arm."""
    from .plant import Plant

    return twolink.arm_params(Plant("arm", 1).model)


def known_and_psi(model: str, xd: np.ndarray, known: np.ndarray, est: list[int], arm=None):
    """For desired trajectories xd (N, T, ndof, 3): (tau_known (N, T, ndof), Psi (N, T, P, ndof))
    with P = len(est). tau_known holds the bare arm's tau_idm (arm) and the known parameters'
    terms; ``known`` (3,) gives M, B, K where they are known (ignored where estimated)."""
    if model == "cart":
        psi = xd[:, :, 0, :, None]  # (N, T, 3, 1): Psi_M, Psi_B, Psi_K = x'', x', x
        base = np.zeros(xd.shape[:2] + (1,))
    else:
        psi = twolink.psi(xd[..., POS], xd[..., VEL], xd[..., 0], arm.l1, arm.l2)  # (N, T, 3, 2)
        base = twolink.arm_inverse_dynamics(xd[..., POS], xd[..., VEL], xd[..., 0], arm)
    others = [j for j in range(3) if j not in est]
    tau_known = base + np.einsum("j,ntji->nti", np.asarray(known, float)[others], psi[:, :, others])
    return tau_known, np.ascontiguousarray(psi[:, :, est])


def psi_rms(cfg: "EstimationConfig", spec: OUSpec, known, arm) -> np.ndarray:
    """RMS of each estimated parameter's Psi_j over 20 s of desired trajectory (P,)."""
    xd = OUTrajectory(spec, 0.002, [np.random.default_rng(54321)]).sample(10000)
    return np.sqrt((known_and_psi(cfg.model, xd, known, cfg.est_index, arm)[1] ** 2).sum(-1).mean(axis=(0, 1)))


def regression_condition(cfg: "EstimationConfig", n_steps: int = 20000) -> float:
    """How well the four somatic samples can determine the estimated parameters at all: the
    median condition number of the stacked equations tau_payload = sum_j p_j Psi_j at the four
    sample times (rows: joints x samples; columns: parameters, each scaled to unit norm), over
    a desired trajectory. Large means the samples are nearly collinear in parameter space."""
    spec = OUSpec(cfg.traj_lam, cfg.traj_std, cfg.traj_center)
    xd = OUTrajectory(spec, 0.002, [np.random.default_rng(777)]).sample(n_steps)
    arm = _arm() if cfg.model == "arm" else None
    psi = known_and_psi(cfg.model, xd, cfg.ranges().mean(axis=1), cfg.est_index, arm)[1][0]  # (T, P, nd)
    lag = (N_SOMATIC - 1) * cfg.somatic_stride
    conds = []
    for t in range(lag, n_steps, 97):
        A = np.concatenate([psi[t - r * cfg.somatic_stride].T for r in range(N_SOMATIC)])
        conds.append(np.linalg.cond(A / np.linalg.norm(A, axis=0)))
    return float(np.median(conds))


def psi_features(xd: np.ndarray, scale: np.ndarray, center: np.ndarray) -> np.ndarray:
    """Inputs of the learned Psi experts: scaled desired (x'', x', x - center) per dof, (N, T, 3 ndof)."""
    f = xd.copy()
    f[..., POS] -= center
    return np.ascontiguousarray((f / scale[:, :3]).reshape(xd.shape[0], xd.shape[1], -1))


# ---- the compiled step -------------------------------------------------------------------
@numba.njit(nogil=True, cache=True)  # strict IEEE order: see fel.fel_step
def est_step(j, k, k_reset, xd, psi, tau_known, feat, qpos, qvel, qacc, ctrl, soma, last, held, V1, c1, V2, c2,
             A1, a1, A2, a2, top, hold2, kp, kd, scale, center, rates, flags, status, trace):
    """One 2 ms sample of scheme 2 for every seed: estimation network (and Psi experts)
    forward, u = u_ff + u_fb written to ctrl, then, when learning, the feedback-error-learning
    rule with u_fb as the error of u_ff: dw = eta u_fb . d u_ff / d w.

    xd (N, T, ndof, 3); psi (N, T, P, ndof) analytic Psi of the estimated parameters;
    tau_known (N, T, ndof); feat (N, T, F) Psi-expert inputs; soma (N, L, ndof, 4) ring buffer
    of the samples (x'', x', x, u) per dof of the last L = 3 stride + 1 steps after k_reset, the
    sample of step k in slot k % L; last (N, ndof, 3) (x, x', u)
    of the step just taken; held (N, P) the estimate used at the previous sample; V1 c1 V2 c2
    estimation network; A1 a1 A2 a2 Psi experts; top (P) the bound of each estimate; hold2 (P)
    squared hold threshold (0: the network's output is used as is); scale (ndof, 4); center
    (ndof); rates = [eta_est, eta_psi]; flags = [learn, use u_ff, learned Psi, normalise each
    somatic sample]; status (N, 3); trace (N, T, 3 ndof + P) receives u_ff, u_fb, x, p_hat.
    """
    n_seeds, nd, P = xd.shape[0], xd.shape[2], V2.shape[1]
    L = soma.shape[1]
    stride = (L - 1) // (N_SOMATIC - 1)
    n_hid, n_in = V1.shape[1], V1.shape[2]
    learn, use_ff, learned = flags[0], flags[1], flags[2]
    He, F = A1.shape[2], A1.shape[3]
    x = np.empty(n_in)
    h = np.empty(n_hid)
    o = np.empty(P)
    est = np.empty(P)
    beta = np.empty(P)
    gs = np.empty(P)
    ps = np.empty((P, nd))
    hh = np.empty((P, He))
    u_ff = np.empty(nd)
    u_fb = np.empty(nd)
    for m in range(n_seeds):
        if status[m, 0] == 0:  # diverged earlier
            hold_still(m, ctrl, qpos, qvel)
            continue
        if k > k_reset:  # the step just taken is complete: store its sample (eqn 7's somatic input)
            w = (k - 1) % L
            for d in range(nd):
                soma[m, w, d, 0] = qacc[m, d]
                soma[m, w, d, 1] = last[m, d, 1]
                soma[m, w, d, 2] = last[m, d, 0]
                soma[m, w, d, 3] = last[m, d, 2]
        ok = True
        for d in range(nd):
            if not (abs(qpos[m, d]) < STATE_BOUND and abs(qvel[m, d]) < STATE_BOUND and abs(qacc[m, d]) < math.inf):
                ok = False
        if not ok:
            status[m, 0], status[m, 1], status[m, 2] = 0, k, 1
            hold_still(m, ctrl, qpos, qvel)
            continue
        n = 0
        for r in range(N_SOMATIC):  # the samples of steps k-1, k-1-stride, k-1-2 stride, k-1-3 stride
            n0 = n
            sl = (k - 1 - r * stride) % L
            for d in range(nd):
                x[n] = soma[m, sl, d, 0] / scale[d, 0]
                x[n + 1] = soma[m, sl, d, 1] / scale[d, 1]
                x[n + 2] = (soma[m, sl, d, 2] - center[d]) / scale[d, 2]
                x[n + 3] = soma[m, sl, d, 3] / scale[d, 3]
                n += 4
            if flags[3]:  # each sample to unit length (README: the equation of motion is homogeneous)
                norm = 0.0
                for q in range(n0, n):
                    norm += x[q] * x[q]
                if norm > 0.0:
                    norm = 1.0 / math.sqrt(norm)
                    for q in range(n0, n):
                        x[q] *= norm
        for i in range(n_hid):
            a = c1[m, i]
            for q in range(n_in):
                a += V1[m, i, q] * x[q]
            h[i] = math.tanh(a)
        for p in range(P):
            a = c2[m, p]
            for i in range(n_hid):
                a += V2[m, p, i] * h[i]
            o[p] = top[p] / (1.0 + math.exp(-a))  # the network's estimate, bounded to (0, top)
        if learned:
            for p in range(P):
                for i in range(He):
                    a = a1[m, p, i]
                    for q in range(F):
                        a += A1[m, p, i, q] * feat[m, j, q]
                    hh[p, i] = math.tanh(a)
                for d in range(nd):
                    a = a2[m, p, d]
                    for i in range(He):
                        a += A2[m, p, d, i] * hh[p, i]
                    ps[p, d] = a
        else:
            for p in range(P):
                for d in range(nd):
                    ps[p, d] = psi[m, j, p, d]
        for p in range(P):  # the estimate used: held where the command hardly depends on it
            beta[p] = 1.0
            if hold2[p] > 0.0:
                psi2 = 0.0
                for d in range(nd):
                    psi2 += ps[p, d] * ps[p, d]
                beta[p] = psi2 / (psi2 + hold2[p])
                if k <= k_reset:
                    held[m, p] = o[p]
            est[p] = held[m, p] + beta[p] * (o[p] - held[m, p]) if hold2[p] > 0.0 else o[p]
        bad = False
        for d in range(nd):
            a = tau_known[m, j, d]
            for p in range(P):
                a += est[p] * ps[p, d]
            u_ff[d] = a if use_ff else 0.0
            u_fb[d] = kp[d] * (xd[m, j, d, 2] - qpos[m, d]) + kd[d] * (xd[m, j, d, 1] - qvel[m, d])
            if not abs(u_ff[d] + u_fb[d]) < COMMAND_BOUND:
                bad = True
        if bad:
            status[m, 0], status[m, 1], status[m, 2] = 0, k, 2
            for d in range(nd):
                ctrl[m, d] = 0.0
            continue
        for d in range(nd):
            u = u_ff[d] + u_fb[d]
            ctrl[m, d] = u
            last[m, d, 0], last[m, d, 1], last[m, d, 2] = qpos[m, d], qvel[m, d], u
            trace[m, j, d], trace[m, j, nd + d], trace[m, j, 2 * nd + d] = u_ff[d], u_fb[d], qpos[m, d]
        for p in range(P):
            trace[m, j, 3 * nd + p] = est[p]
            held[m, p] = est[p]
        if not learn:
            continue
        # estimation network: d u_ff / d s_p = Psi_p beta_p o_p (1 - o_p / top_p), error u_fb
        for p in range(P):
            gp = 0.0
            for d in range(nd):
                gp += u_fb[d] * ps[p, d]
            gs[p] = gp * beta[p] * o[p] * (1.0 - o[p] / top[p])
        for i in range(n_hid):
            back = 0.0
            for p in range(P):
                back += V2[m, p, i] * gs[p]
            dh = rates[0] * back * (1.0 - h[i] * h[i])
            c1[m, i] += dh
            for q in range(n_in):
                V1[m, i, q] += dh * x[q]
        for p in range(P):
            c2[m, p] += rates[0] * gs[p]
            for i in range(n_hid):
                V2[m, p, i] += rates[0] * gs[p] * h[i]
        if learned:  # Psi experts: d u_ff / d Psi_p,d = p_hat_p
            for p in range(P):
                ph = est[p]
                for i in range(He):
                    back = 0.0
                    for d in range(nd):
                        back += A2[m, p, d, i] * u_fb[d] * ph
                    dh = rates[1] * back * (1.0 - hh[p, i] * hh[p, i])
                    a1[m, p, i] += dh
                    for q in range(F):
                        A1[m, p, i, q] += dh * feat[m, j, q]
                for d in range(nd):
                    g = rates[1] * u_fb[d] * ph
                    a2[m, p, d] += g
                    for i in range(He):
                        A2[m, p, d, i] += g * hh[p, i]


@numba.njit(nogil=True, cache=True)
def est_epoch(mj_step, model_ptr, data_ptr, k0, k_reset, xd, psi, tau_known, feat, qpos, qvel, qacc, ctrl, soma,
              last, held, V1, c1, V2, c2, A1, a1, A2, a2, top, hold2, kp, kd, scale, center, rates, flags, status, trace):
    """A whole epoch of est_step and mj_step, compiled and without the GIL."""
    for j in range(xd.shape[1]):
        est_step(j, k0 + j, k_reset, xd, psi, tau_known, feat, qpos, qvel, qacc, ctrl, soma, last, held, V1, c1, V2, c2,
                 A1, a1, A2, a2, top, hold2, kp, kd, scale, center, rates, flags, status, trace)
        mj_step(model_ptr, data_ptr)


def reference_update(est: EstimationNetwork, experts: PsiExperts | None, x, psi, tau_known, u_fb, eta_est, eta_psi,
                     held=None, hold2=None):
    """The same update by autograd: gradient descent on 1/2 |u_target - u_ff|^2 with the fixed
    target u_target = u_ff + u_fb (feedback-error-learning), i.e. d w = eta u_fb . d u_ff/d w.
    ``psi`` is the analytic Psi (N, P, ndof), or the Psi experts' features (N, F) when learned.
    With ``held``/``hold2`` the estimate used is held + beta (p_hat - held) (manip.scheme2.est_step)."""
    p_hat = est(x)
    ps = experts(psi) if experts is not None else psi
    if held is not None:
        psi2 = (ps.detach() ** 2).sum(-1)
        p_hat = held + psi2 / (psi2 + hold2) * (p_hat - held)
    u_ff = tau_known + torch.einsum("np,npi->ni", p_hat, ps)
    loss = 0.5 * (((u_ff + u_fb).detach() - u_ff) ** 2).sum()
    params = [est.V1, est.c1, est.V2, est.c2] + ([experts.A1, experts.a1, experts.A2, experts.a2] if experts else [])
    grads = torch.autograd.grad(loss, params)
    with torch.no_grad():
        for i, (p, g) in enumerate(zip(params, grads)):
            p -= (eta_est if i < 4 else eta_psi) * g


# ---- the closed loop -----------------------------------------------------------------------
class Scheme2(BatchedPlants):
    """The closed loop of Fig. 14 for N seeds; holds every piece of state needed to resume."""

    def __init__(self, cfg: EstimationConfig, seed_seqs: list[np.random.SeedSequence], threads: int | None = None,
                 compiled: bool = True):
        n = len(seed_seqs)
        super().__init__(cfg.model, n, threads if threads is not None else cfg.threads, compiled)
        self.cfg = cfg
        streams = [s.spawn(3) for s in seed_seqs]  # per seed: trajectory, task (objects), init
        self.T = int(round(cfg.epoch / self.dt))
        self.spec = OUSpec(cfg.traj_lam, cfg.traj_std, cfg.traj_center)
        self.traj = OUTrajectory(self.spec, self.dt, [np.random.default_rng(s[0]) for s in streams])
        self.task_rngs = [np.random.default_rng(s[1]) for s in streams]
        init = [np.random.default_rng(s[2]) for s in streams]
        nd, est = cfg.ndof, cfg.est_index
        self.ranges = cfg.ranges()
        self.known = self.ranges.mean(axis=1)  # used only where a parameter is known
        self.est = EstimationNetwork(n, 16 * nd, cfg.hidden, (2 * self.ranges[est, 1]).tolist()).init_(
            init, start=self.known[est].tolist())
        F = 3 * nd
        self.experts = PsiExperts(n, len(est), F, cfg.psi_hidden if cfg.psi == "learned" else 1, nd).init_(init)
        self.arm = twolink.arm_params(self.plants[0].model) if cfg.model == "arm" else None
        self.scale = np.array(cfg.somatic_scale, dtype=float).reshape(nd, 4)
        self.center = np.array(cfg.traj_center, dtype=float)
        self.kp, self.kd = np.array(cfg.kp, float), np.array(cfg.kd, float)
        self.rates = np.array([cfg.eta_est, cfg.eta_psi])
        self.flags = np.array([1, 1, int(cfg.psi == "learned"), int(cfg.normalize_samples)], dtype=np.int64)
        self.soma = np.zeros((n, (N_SOMATIC - 1) * cfg.somatic_stride + 1, nd, 4))
        self.last = np.zeros((n, nd, 3))
        self.held = np.zeros((n, len(est)))
        self.trace = np.zeros((n, self.T, 3 * nd + len(est)))
        self.k_reset = 0
        self.test_traj: OUTrajectory | None = None
        self.weights = [p.detach().numpy() for p in (self.est.V1, self.est.c1, self.est.V2, self.est.c2,
                                                     self.experts.A1, self.experts.a1, self.experts.A2, self.experts.a2)]
        self.top = self.est.top.numpy()
        self.hold2 = (cfg.hold * psi_rms(cfg, self.spec, self.known, self.arm)) ** 2

    def draw_training_payloads(self) -> np.ndarray:
        """(N, 3): one of cfg.objects per seed, or M, B, K uniform in their ranges."""
        if self.cfg.objects:
            return np.array([self.cfg.objects[r.integers(len(self.cfg.objects))].params for r in self.task_rngs])
        lo, hi = self.ranges[:, 0], self.ranges[:, 1]
        return np.array([lo + (hi - lo) * r.random(3) for r in self.task_rngs])

    def start_segment(self, traj: OUTrajectory) -> np.ndarray:
        """Start every seed afresh on a new trajectory (a test segment): plant at the desired
        start, empty somatic buffer. Returns the segment's first epoch of desired trajectory."""
        xd = traj.sample(self.T)
        self.reset(xd[:, 0, :, POS], xd[:, 0, :, VEL])
        self.soma[:] = 0.0
        self.last[:] = 0.0
        self.k_reset = self.step_count
        return xd

    def run_epoch(self, payloads: np.ndarray, xd: np.ndarray, learn: bool, use_ff: bool = True) -> None:
        """Hold payloads (N, 3) for one epoch of desired trajectory xd (N, T, ndof, 3)."""
        cfg = self.cfg
        self.set_payloads(payloads)
        tau_known, psi = known_and_psi(cfg.model, xd, self.known, cfg.est_index, self.arm)
        feat = psi_features(xd, self.scale, self.center) if cfg.psi == "learned" else np.zeros((self.n, 1, 1))
        if self.step_count == 0:
            self.reset(xd[:, 0, :, POS], xd[:, 0, :, VEL])
        self.flags[0], self.flags[1] = int(learn), int(use_ff)
        self.trace.fill(np.nan)
        k_reset = self.k_reset
        self.run(lambda *a: est_epoch(*a[:4], k_reset, *a[4:]), lambda j, k, *a: est_step(j, k, k_reset, *a),
                 lambda g, p: (xd[g], psi[g], tau_known[g], feat[g], p.qpos, p.qvel, p.qacc, p.ctrl, self.soma[g],
                               self.last[g], self.held[g], *(w[g] for w in self.weights), self.top, self.hold2,
                               self.kp, self.kd, self.scale, self.center, self.rates, self.flags, self.status[g],
                               self.trace[g]), self.T)
        self.epochs_done += 1

    def p_hat(self) -> np.ndarray:
        """Estimates (N, T, P) of the epoch just run."""
        return self.trace[:, :, 3 * self.cfg.ndof:]

    def tracking_sq_error(self, xd: np.ndarray) -> np.ndarray:
        """Sum over the epoch and dofs of (x_d - x)^2, per seed (N,)."""
        nd = self.cfg.ndof
        return ((xd[..., POS] - self.trace[:, :, 2 * nd: 3 * nd]) ** 2).sum(axis=(1, 2))

    def state_dict(self) -> dict:
        s = {**super().state_dict(), "est": self.est.state_dict(), "experts": self.experts.state_dict(),
             "soma": torch.from_numpy(self.soma.copy()), "last": torch.from_numpy(self.last.copy()),
             "held": torch.from_numpy(self.held.copy()), "k_reset": self.k_reset,
             "traj_state": torch.from_numpy(self.traj.state.copy()),
             "rngs": rng_states((*self.traj.rngs, *self.task_rngs))}
        if self.test_traj is not None:
            s["test_traj_state"] = torch.from_numpy(self.test_traj.state.copy())
            s["test_rngs"] = rng_states(self.test_traj.rngs)
        return s

    def load_state_dict(self, s: dict) -> None:
        super().load_state_dict(s)
        self.est.load_state_dict(s["est"])
        self.experts.load_state_dict(s["experts"])
        self.soma[:], self.last[:], self.held[:] = s["soma"].numpy(), s["last"].numpy(), s["held"].numpy()
        self.k_reset = s["k_reset"]
        self.traj.state[:] = s["traj_state"].numpy()
        load_rng_states((*self.traj.rngs, *self.task_rngs), s["rngs"])
        if "test_traj_state" in s:
            self.test_traj = OUTrajectory(self.spec, self.dt, [np.random.default_rng(0) for _ in range(self.n)])
            self.test_traj.state[:] = s["test_traj_state"].numpy()
            load_rng_states(self.test_traj.rngs, s["test_rngs"])


def schedule_of_test_epoch(cfg: EstimationConfig, te: int) -> tuple[int, bool, int]:
    """Test epoch te -> (test object, feedback only?, epoch within the segment). Each test object
    is run for test_epochs epochs with the learned feedforward, then again on the same
    trajectories from the same start with feedback alone."""
    per = cfg.test_epochs
    return te // (2 * per), (te // per) % 2 == 1, te % per


def trajectory_for_test_object(cfg: EstimationConfig, sim: Scheme2, obj: int) -> OUTrajectory:
    """The desired trajectory of test object ``obj``: its own stream of each seed, the same for
    the learned and the feedback-only pass."""
    seqs = [np.random.SeedSequence(cfg.seed, spawn_key=(i, 2, obj)) for i in range(sim.n)]
    return OUTrajectory(sim.spec, sim.dt, [np.random.default_rng(s) for s in seqs])


class Recorder2(ArrayRecorder):
    """Learning metrics, the last seconds of learning, and the test results (checkpointed)."""

    def __init__(self, cfg: EstimationConfig, n: int, T: int, n_learn: int):
        P, nd, n_obj = len(cfg.estimate), cfg.ndof, len(cfg.test_objects)
        self.cfg, self.T, self.n_learn = cfg, T, n_learn
        self.per_window = max(1, int(round(cfg.metric_every / cfg.epoch)))
        W = -(-n_learn // self.per_window)
        self.n_trace = min(n_learn, max(1, int(round(cfg.trace_seconds / cfg.epoch))))
        C = 3 * nd + P
        self.a = {
            "window_end_s": np.full(W, np.nan), "ufb_ms": np.full((W, n), np.nan),
            "est_rel_err": np.full((W, n, P), np.nan), "acc_ufb": np.zeros(n), "acc_err": np.zeros((n, P)),
            "acc_n": np.zeros(1),
            "learn_trace": np.full((self.n_trace * T, C), np.nan), "learn_desired": np.full((self.n_trace * T, nd, 3), np.nan),
            "learn_true": np.full((self.n_trace, 3), np.nan),
            "test_est": np.zeros((n, n_obj, P)), "test_sq_learned": np.zeros((n, n_obj)),
            "test_sq_fb": np.zeros((n, n_obj)), "test_trace": np.full((n_obj, cfg.test_epochs * T, C), np.nan),
            "test_desired": np.full((n_obj, cfg.test_epochs * T, nd, 3), np.nan),
        }

    def epoch(self, e: int, sim: Scheme2, payloads: np.ndarray, xd: np.ndarray) -> None:
        a, cfg, T = self.a, self.cfg, self.T
        half = sim.p_hat()[:, T // 2:].mean(axis=1)  # (N, P): mean estimate over the epoch's second half
        if e < self.n_learn:
            true = payloads[:, cfg.est_index]
            a["acc_ufb"] += (sim.trace[:, :, cfg.ndof:2 * cfg.ndof] ** 2).mean(axis=(1, 2))
            a["acc_err"] += np.abs(half - true) / true
            a["acc_n"] += 1
            if (e + 1) % self.per_window == 0 or e + 1 == self.n_learn:
                w = e // self.per_window
                a["window_end_s"][w] = (e + 1) * cfg.epoch
                a["ufb_ms"][w], a["est_rel_err"][w] = a["acc_ufb"] / a["acc_n"], a["acc_err"] / a["acc_n"]
                for k in ("acc_ufb", "acc_err", "acc_n"):
                    a[k][...] = 0
            te = e - (self.n_learn - self.n_trace)
            if te >= 0:
                span = slice(te * T, (te + 1) * T)
                a["learn_trace"][span], a["learn_desired"][span], a["learn_true"][te] = sim.trace[0], xd[0], payloads[0]
        else:
            obj, fb_only, ep = schedule_of_test_epoch(cfg, e - self.n_learn)
            if fb_only:
                a["test_sq_fb"][:, obj] += sim.tracking_sq_error(xd)
            else:
                a["test_est"][:, obj] += half / cfg.test_epochs
                a["test_sq_learned"][:, obj] += sim.tracking_sq_error(xd)
                span = slice(ep * T, (ep + 1) * T)
                a["test_trace"][obj, span], a["test_desired"][obj, span] = sim.trace[0], xd[0]

    def save(self, out: Path, traces: bool = True) -> None:
        """metrics.npz, and with ``traces`` the full-rate trace files."""
        a = self.a
        runs.write_npz(out / "metrics.npz", **{k: a[k] for k in ("window_end_s", "ufb_ms", "est_rel_err")},
                       estimate=np.array(list(self.cfg.estimate)))
        if not traces:
            return
        runs.write_npz(out / "trace_learn.npz", trace=a["learn_trace"], desired=a["learn_desired"],
                       true=a["learn_true"], dt=np.array(self.cfg.epoch / self.T))
        runs.write_npz(out / "trace_test.npz", trace=a["test_trace"], desired=a["test_desired"],
                       dt=np.array(self.cfg.epoch / self.T),
                       true=np.array([o.params for o in self.cfg.test_objects]))


def psi_fit(sim: Scheme2, n_steps: int = 2000) -> list[dict]:
    """Learned Psi experts against the analytic Psi on a fresh desired trajectory: per seed and
    parameter the best scale c (Psi ~ c Psi_hat, least squares) and the relative residual
    |c Psi_hat - Psi| / |Psi|."""
    cfg = sim.cfg
    seqs = [np.random.SeedSequence(cfg.seed, spawn_key=(i, 3)) for i in range(sim.n)]
    xd = OUTrajectory(sim.spec, sim.dt, [np.random.default_rng(s) for s in seqs]).sample(n_steps)
    _, psi = known_and_psi(cfg.model, xd, sim.known, cfg.est_index, sim.arm)  # (N, T, P, nd)
    f = torch.from_numpy(psi_features(xd, sim.scale, sim.center)).transpose(0, 1)  # (T, N, F)
    with torch.no_grad():
        learned = sim.experts(f).numpy().transpose(1, 0, 2, 3)  # (N, T, P, nd)
    out = []
    for m in range(sim.n):
        row = {}
        for p, name in enumerate(cfg.estimate):
            a, b = learned[m, :, p].ravel(), psi[m, :, p].ravel()
            c = float(a @ b / (a @ a)) if a @ a > 0 else float("nan")
            row[name] = {"scale": c, "rel_residual": float(np.linalg.norm(c * a - b) / np.linalg.norm(b))}
        out.append(row)
    return out


def summarise(cfg: EstimationConfig, sim: Scheme2, rec: Recorder2, wall: float, status: str, sim_seconds: float) -> dict:
    a = rec.a
    ranges = cfg.ranges()
    trained = {o.params for o in cfg.objects}
    fits = psi_fit(sim) if cfg.psi == "learned" else None
    done = status == "complete"
    per_seed = []
    for m in range(sim.n):
        alive, step, cause = sim.status[m]
        row = {"seed": m, "status": "ok" if alive else "diverged"}
        if not alive:
            row["diverged_at_step"], row["diverged_cause"] = int(step), CAUSES.get(int(cause), "MuJoCo warning")
        tests = []
        if done:
            for i, o in enumerate(cfg.test_objects):
                est = {p: float(a["test_est"][m, i, j]) for j, p in enumerate(cfg.estimate)}
                n = cfg.test_epochs * sim.T * cfg.ndof
                t = {"object": o.name, "trained": o.params in trained,
                     "in_range": bool(all(lo <= v <= hi for v, (lo, hi) in zip(o.params, ranges))),
                     "true": o.as_dict(), "estimated": est,
                     "rel_err": {p: abs(v - getattr(o, p)) / getattr(o, p) if getattr(o, p) else None
                                 for p, v in est.items()},
                     "rmse_learned": float(np.sqrt(a["test_sq_learned"][m, i] / n)),
                     "rmse_feedback_only": float(np.sqrt(a["test_sq_fb"][m, i] / n))}
                if fits is not None:
                    t["estimated_rescaled"] = {p: v / fits[m][p]["scale"] for p, v in est.items()}
                tests.append(t)
        row["test"] = tests
        if fits is not None:
            row["psi_fit"] = fits[m]
        per_seed.append(row)
    return {"experiment": cfg.experiment, "status": status, "model": cfg.model, "estimate": cfg.estimate,
            "psi": cfg.psi, "root_seed": cfg.seed, "seeds": list(range(sim.n)), "sim_seconds": sim_seconds,
            "wall_seconds": wall, "train_ranges": {p: list(r) for p, r in zip(PARAMS, ranges)},
            "objects": {o.name: o.as_dict() for o in cfg.test_objects}, "per_seed": per_seed}


def config_to_json(cfg: EstimationConfig) -> dict:
    d = dataclasses.asdict(cfg)
    d["objects"] = [dataclasses.asdict(o) for o in cfg.objects]
    d["test_objects"] = [dataclasses.asdict(o) for o in cfg.test_objects]
    return d


def config_from_json(d: dict) -> EstimationConfig:
    names = {f.name for f in dataclasses.fields(EstimationConfig)}
    d = {k: v for k, v in d.items() if k in names}
    for k in ("objects", "test_objects"):
        d[k] = tuple(Payload(**o) for o in d[k])
    for k, v in d.items():
        if isinstance(v, list):
            d[k] = tuple(v)
    return EstimationConfig(**d)


def _build(cfg: EstimationConfig):
    sim = Scheme2(cfg, runs.seed_sequences(cfg.seed, cfg.seeds)[0])
    n_learn = int(round(cfg.sim_seconds / cfg.epoch))
    return sim, Recorder2(cfg, sim.n, sim.T, n_learn), n_learn, 2 * cfg.test_epochs * len(cfg.test_objects)


def _epoch(cfg: EstimationConfig, sim: Scheme2, rec: Recorder2, e: int, n_learn: int) -> str:
    if e < n_learn:
        payloads, xd = sim.draw_training_payloads(), sim.traj.sample(sim.T)
        sim.rates[:] = np.array([cfg.eta_est, cfg.eta_psi]) * cfg.eta_final ** (e / n_learn)
        sim.run_epoch(payloads, xd, learn=True)
        rec.epoch(e, sim, payloads, xd)
        if e % 10:
            return ""
        err = np.nanmedian(np.abs(sim.p_hat()[:, sim.T // 2:].mean(1) - payloads[:, cfg.est_index]) /
                           payloads[:, cfg.est_index])
        msg = f"learn u_fb^2 {np.nanmedian((sim.trace[:, :, cfg.ndof:2 * cfg.ndof] ** 2).mean((1, 2))):.3g} " \
              f"|p_hat-p|/p {err:.3f}"
    else:
        obj, fb_only, ep = schedule_of_test_epoch(cfg, e - n_learn)
        if ep == 0:
            sim.test_traj = trajectory_for_test_object(cfg, sim, obj)
            xd = sim.start_segment(sim.test_traj)
        else:
            xd = sim.test_traj.sample(sim.T)
        payloads = np.tile(cfg.test_objects[obj].params, (sim.n, 1))
        sim.run_epoch(payloads, xd, learn=False, use_ff=not fb_only)
        rec.epoch(e, sim, payloads, xd)
        msg = f"test {cfg.test_objects[obj].name}{' feedback only' if fb_only else ''}"
    return msg


def _figures(out: Path):
    from . import figures

    return figures.scheme2_figures(out)


KIND = Kind(config_to_json, config_from_json, _build, _epoch, summarise, _figures)


def train(cfg: EstimationConfig | None = None, out: Path | None = None, resume: Path | None = None,
          stop_after_epochs: int | None = None, quiet: bool = False) -> Path:
    """Run (or resume) a scheme-2 experiment into a run folder (manip.loop.train)."""
    return loop_train(KIND, cfg, out, resume, stop_after_epochs, quiet)


def _objs(*specs) -> tuple[Payload, ...]:
    return tuple(Payload(n, *p) for n, p in specs)


# The named experiments. Cart: the paper's Fig. 16 (mass only, B = K = 0). Arm: eqns 10-17.
EXPERIMENTS: dict[str, EstimationConfig] = {
    "estimation-cart": EstimationConfig(
        objects=_objs(*((f"m{m:g}", (m, 0.0, 0.0)) for m in (1, 3, 5, 7, 9))),
        test_objects=_objs(("m1", (1, 0, 0)), ("m5", (5, 0, 0)), ("m9", (9, 0, 0)), ("m2", (2, 0, 0)),
                           ("m4.5", (4.5, 0, 0)), ("m6.5", (6.5, 0, 0)), ("m8", (8, 0, 0)),
                           ("m0.5", (0.5, 0, 0)), ("m12", (12, 0, 0))),
        eta_est=3e-6, normalize_samples=True, hold=1.0, sim_seconds=10000.0),
    "estimation-arm": EstimationConfig(
        experiment="estimation-arm", model="arm", estimate="MBK", M_range=(1.0, 9.0), B_range=(1.0, 8.0),
        K_range=(1.0, 9.0), hidden=64, traj_std=DEFAULT_SPECS["arm"].std, traj_center=DEFAULT_SPECS["arm"].center,
        kp=GAINS["arm"][0], kd=GAINS["arm"][1], eta_est=1e-3, eta_final=0.1, hold=1.0, sim_seconds=6000.0,
        test_objects=_objs(("alpha", (1, 2, 8)), ("beta", (5, 7, 4)), ("gamma", (8, 3, 1)),
                           ("alpha'", (2, 3, 7)), ("beta'", (4, 6, 5)), ("gamma'", (9, 2, 2)),
                           ("light", (0.5, 0.5, 0.5)), ("heavy", (12, 10, 12)))),
}
EXPERIMENTS["estimation-arm-learned"] = dataclasses.replace(EXPERIMENTS["estimation-arm"],
                                                            experiment="estimation-arm-learned", psi="learned",
                                                            eta_psi=1e-6)
