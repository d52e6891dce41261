"""Scheme 2's closed loop, compiled: one 2 ms sample for every seed, with the estimator of the
object's parameters chosen by ``EstimationConfig.estimator``. Every estimator's estimate p_hat
enters the same feedforward, u_ff = tau_known + sum_j p_hat_j Psi_j(desired) (eqn 11), except
the adaptive ones, which use Slotine and Li's own law; the feedback is the same PD law on the
measured state for all.

  network        the paper's estimation network (Fig. 14) on the last four somatic samples,
                 trained by feedback-error-learning: dw = eta u_fb . d u_ff / d w
  supervised     the same network and inputs trained on the true parameters (an oracle)
  true           the true parameters (the tracking upper bound)
  least-squares  least squares of the measured payload torque on Psi of the measured state,
                 over a sliding window of samples; no learning
  adaptive       Slotine and Li: u_ff = H q_r'' + C q_r' + Y(q, q', q_r', q_r'') p_hat,
                 p_hat' = -Gamma Y^T s, s = (q' - q_d') + Lambda (q - q_d)
  composite      the same plus the payload torque's prediction error: -Gamma W^T e
  history        an estimation network with memory (manip.scheme2.evidence): a least-squares layer
                 over blocks of past samples whose memory kernel and prior are learned; under sensor
                 noise over the weak-form evidence of the segment since the last detected switch
  window-fit     least squares of the weak form of the equation of motion, from the measured q
                 alone, over the segment since the last detected switch (manip.scheme2.weakform)
  external       a user's estimator in Python (manip.ladder.external): its estimate is written
                 into Memory.est before each sample; the kernel measures, stores the completed
                 sample and commands exactly as for the others

The state a sample needs travels in named tuples: `Epoch` (what one epoch feeds in),
`manip.physics.stepping.PlantIO` (live MuJoCo arrays), `Memory` (buffers carried across
samples), `Net`, `Experts` and `evidence.Evidence` (learned weights), `look.Look` (the visual
prior in force) and `Consts` (settings and learning rates).
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from ..paper import N_SOMATIC
from ..physics.dynamics import Body, bare_torque, payload_regressor
from ..physics.stepping import COMMAND_BOUND, STATE_BOUND, hold_still
from . import evidence, weakform
from .kinematic import kinematic_psi
from .look import Look, look_solve
from ..physics.measure import Sensing, completed_sample, read_sensors, record_command
from .weakform import WeakForm

NETWORK, SUPERVISED, TRUE, LEAST_SQUARES, ADAPTIVE, COMPOSITE, HISTORY, WINDOW_FIT, EXTERNAL = range(9)
ESTIMATORS = {"network": NETWORK, "supervised": SUPERVISED, "true": TRUE, "least-squares": LEAST_SQUARES,
              "adaptive": ADAPTIVE, "composite": COMPOSITE, "history": HISTORY, "window-fit": WINDOW_FIT,
              "external": EXTERNAL}
LEARNING = ("network", "supervised", "history")  # the others have nothing to learn and skip the learning phase


class Epoch(NamedTuple):
    """What one epoch feeds the loop, per seed."""

    xd: np.ndarray         # (N, T, nd, 3) desired (x'', x', x) [m or rad, /s, /s^2]
    psi: np.ndarray        # (N, T, P, nd) analytic Psi of the estimated parameters at the desired state
    tau_known: np.ndarray  # (N, T, nd) tau_idm and the known parameters' terms at the desired state [N or N m]
    feat: np.ndarray       # (N, T, F) inputs of learned Psi experts
    noise: np.ndarray      # (N, T, nd, 3) sensor noise on the measured (x'', x', x); zeros when off
    true: np.ndarray       # (N, P) the payload's estimated parameters (read by `true` and `supervised` only)
    log: np.ndarray        # (N, T, nd, 4) structured Psi: the measured (x'', x', x, u) of the epoch's samples


class Memory(NamedTuple):
    """Buffers carried from sample to sample (checkpointed; cleared at a reset, kept at a switch)."""

    soma: np.ndarray    # (N, L, nd, 4) measured (x'', x', x, u) of the last L = 3 stride + 1 samples, time t in slot t % L
    ring: np.ndarray    # (N, delay + 2, nd, 7) true and measured state, command, per step (manip.physics.measure)
    est: np.ndarray     # (N, P) the estimate used at the previous sample (adaptive: the next one)
    phi: np.ndarray     # (N, P, nd) newest completed sample: Psi (analytic or learned) of the estimated parameters at the measured state
    y: np.ndarray       # (N, nd) ... and its measured payload torque u - tau_known(measured) [N or N m]
    window: np.ndarray  # (N, R, Q) least squares: statistics of the last R samples (evidence.sample_stats)
    total: np.ndarray   # (N, Q) their sum
    blocks: np.ndarray  # (N, B + horizon + 1, Q) history: statistics summed over blocks of `tap` samples, a ring


class Net(NamedTuple):
    """The estimation network's weights (manip.scheme2.networks.EstimationNetwork), per seed."""

    V1: np.ndarray
    c1: np.ndarray
    V2: np.ndarray
    c2: np.ndarray


class Experts(NamedTuple):
    """The learned Psi experts' weights (manip.scheme2.networks.PsiExperts), per seed."""

    A1: np.ndarray
    a1: np.ndarray
    A2: np.ndarray
    a2: np.ndarray


class Consts(NamedTuple):
    """Settings of one run; the rates and ``learn``, ``use_ff`` change between epochs."""

    estimator: int
    body: Body
    dt: float             # [s]
    top: np.ndarray       # (P,) upper bound of each estimate (0, top)
    pscale: np.ndarray    # (P,) parameter scale of the supervised loss: the top of each training range
    unit: np.ndarray      # (P,) 1 / RMS(Psi_j): the evidence estimators solve for p / unit (manip.scheme2.evidence)
    prior: np.ndarray     # (P,) the history network's prior mean, the middle of each range, in units
    hold2: np.ndarray     # (P,) squared hold threshold of the network's estimate; 0 = off
    gamma: np.ndarray     # (P,) adaptation gain per unit of K_d Y^T s [1/s per (N m)(Psi units)]
    est_idx: np.ndarray   # (P,) int: which of M, B, K each estimate is
    known: np.ndarray     # (3,) M, B, K where known, 0 where estimated
    kp: np.ndarray        # (nd,) feedback gains
    kd: np.ndarray
    lam: np.ndarray       # (nd,) Slotine-Li Lambda = kp / kd [1/s]: -K_d s is then the PD law itself
    kd_mean: float        # scales the adaptive law's tracking term to a torque
    composite: float      # weight of the payload-torque prediction error (composite, history)
    scale: np.ndarray     # (nd, 4) divisors of the somatic (x'', x', x, u)
    center: np.ndarray    # (nd,) mean desired position
    stride: int           # steps between the network's four somatic samples
    tap: int              # samples per history block
    horizon: int          # history: blocks over which the prediction error is measured
    eta_est: float        # learning rate of the estimation network (network, supervised), per sample
    eta_psi: float        # learning rate of the learned Psi experts, per sample
    eta_hist: float       # history network: step of its normalised update per block [log units]
    learn: bool           # learn after the command (the learning phase)
    use_ff: bool          # command u_ff + u_fb (False: feedback alone)
    learned_psi: bool     # Psi from the learned experts (else analytic)
    kinematic: bool       # Psi from the experts on a learned tip kinematics (manip.scheme2.kinematic)
    normalize: bool       # each somatic sample of the network's input to unit length
    exact_error: bool     # learn from the exact command error u - u_ff instead of u_fb (Section 6.2)
    sensing: Sensing      # what the sensors give (manip.physics.measure)
    weak: WeakForm        # the weak-form evidence's settings (manip.scheme2.weakform)
    weak_on: bool         # regress on the weak form of the measured q (sensor noise) instead of each sample
    cue_on: bool          # history: the visual prior (manip.scheme2.look) as its prior while Look.on
    prior_only: bool      # with learning off, the visual prior's mean alone is the estimate (evidence=off)
    prior_var: np.ndarray  # (P,) cue_on: variance of the prior when the look says nothing, that of a uniform draw
                           # over the training range [kg^2, (N s/m)^2, (N/m)^2]


# ---- pieces of one sample ----------------------------------------------------------------
@numba.njit(cache=True)
def store_somatic(m, t, meas, u, soma):
    """The completed sample of time t, its measured (x'', x', x) in meas (3, nd) and its command
    u (nd), into the somatic ring buffer (eqn 7's input), slot t % L."""
    slot = t % soma.shape[1]
    for d in range(meas.shape[1]):
        for i in range(3):
            soma[m, slot, d, i] = meas[i, d]
        soma[m, slot, d, 3] = u[d]


@numba.njit(cache=True)
def store_sample(m, s, u, meas, mem, c, xp, kin, psi_all, tau0, hh, kh, stats):
    """Sample s (counted from the last reset) is complete, its measured (x'', x', x) in meas
    (3, nd) and its command u (nd): for the estimators that regress on each sample, store its
    Psi (analytic, or the learned Psi experts' at the measured state), payload torque and
    statistics. psi_all (3, nd), tau0 (nd), hh (P, H), kh (3, H) and stats (Q) are scratch."""
    nd = meas.shape[1]
    P = c.top.shape[0]
    payload_regressor(c.body, meas[2], meas[1], meas[1], meas[0], psi_all)
    bare_torque(c.body, meas[2], meas[1], meas[1], meas[0], tau0)
    for d in range(nd):
        y = u[d] - tau0[d]
        for i in range(3):
            y -= c.known[i] * psi_all[i, d]
        mem.y[m, d] = y
        for p in range(P):
            mem.phi[m, p, d] = psi_all[c.est_idx[p], d]
    if c.learned_psi:  # learned Psi: the experts' features of the measured state (config.psi_features)
        f = np.empty(3 * nd)
        for d in range(nd):
            for i in range(3):
                f[3 * d + i] = (meas[i, d] - (c.center[d] if i == 2 else 0.0)) / c.scale[d, i]
        experts_forward(m, xp, f, hh, mem.phi[m])
    elif c.kinematic:  # the structured experts at the measured state
        kinematic_psi(m, kin, meas[2], meas[1], meas[0], c.est_idx, mem.phi[m], kh)
    if c.estimator == LEAST_SQUARES:
        evidence.sample_stats(mem.phi[m], mem.y[m], c.unit, stats)
        evidence.window_push(mem.window[m], mem.total[m], s, stats)
    elif c.estimator == HISTORY:
        evidence.sample_stats(mem.phi[m], mem.y[m], c.unit, stats)
        evidence.block_push(mem.blocks[m], s, c.tap, stats)


@numba.njit(cache=True)
def network_input(m, k, soma, scale, center, stride, normalize, x):
    """The estimation network's input: the four somatic samples (Memory.soma) of steps k-1,
    k-1-stride, ..., each (x'', x', x - center, u) per dof divided by its scale (Consts.scale),
    optionally to unit length."""
    nd = soma.shape[2]
    L = soma.shape[1]
    n = 0
    for r in range(N_SOMATIC):
        n0 = n
        sl = (k - 1 - r * stride) % L
        for d in range(nd):
            x[n] = soma[m, sl, d, 0] / scale[d, 0]
            x[n + 1] = soma[m, sl, d, 1] / scale[d, 1]
            x[n + 2] = (soma[m, sl, d, 2] - center[d]) / scale[d, 2]
            x[n + 3] = soma[m, sl, d, 3] / scale[d, 3]
            n += 4
        if normalize:  # each sample to unit length (README: the equation of motion is homogeneous)
            norm = 0.0
            for q in range(n0, n):
                norm += x[q] * x[q]
            if norm > 0.0:
                norm = 1.0 / math.sqrt(norm)
                for q in range(n0, n):
                    x[q] *= norm


@numba.njit(cache=True)
def network_forward(m, net, top, x, h, o):
    """Fig. 14's estimation network: tanh hidden layer, sigmoid outputs bounded to (0, top)."""
    n_hid, n_in, P = net.V1.shape[1], net.V1.shape[2], net.V2.shape[1]
    for i in range(n_hid):
        a = net.c1[m, i]
        for q in range(n_in):
            a += net.V1[m, i, q] * x[q]
        h[i] = math.tanh(a)
    for p in range(P):
        a = net.c2[m, p]
        for i in range(n_hid):
            a += net.V2[m, p, i] * h[i]
        o[p] = top[p] / (1.0 + math.exp(-a))


@numba.njit(cache=True)
def network_backprop(m, net, x, h, gs, rate):
    """Gradient step on the network's weights given gs, the ascent direction on each output
    unit's weighted input (back-propagation through the tanh layer, V2 before its update)."""
    n_hid, n_in, P = net.V1.shape[1], net.V1.shape[2], net.V2.shape[1]
    for i in range(n_hid):
        back = 0.0
        for p in range(P):
            back += net.V2[m, p, i] * gs[p]
        dh = rate * back * (1.0 - h[i] * h[i])
        net.c1[m, i] += dh
        for q in range(n_in):
            net.V1[m, i, q] += dh * x[q]
    for p in range(P):
        net.c2[m, p] += rate * gs[p]
        for i in range(n_hid):
            net.V2[m, p, i] += rate * gs[p] * h[i]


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


@numba.njit(cache=True)
def slotine_li_command(m, j, ep, c, q, v, est, Y, tau0, vr, ar, s, u_ff):
    """Slotine and Li's feedforward at the measured state (q, v): reference velocity
    q_r' = q_d' - Lambda (q - q_d) and acceleration q_r'' = q_d'' - Lambda (q' - q_d'),
    u_ff = H(q) q_r'' + C(q, q') q_r' + Y(q, q', q_r', q_r'') p (known and estimated p); and
    the sliding variable s = (q' - q_d') + Lambda (q - q_d). Their -K_d s is our PD law."""
    nd = q.shape[0]
    for d in range(nd):
        e, ed = q[d] - ep.xd[m, j, d, 2], v[d] - ep.xd[m, j, d, 1]
        vr[d] = ep.xd[m, j, d, 1] - c.lam[d] * e
        ar[d] = ep.xd[m, j, d, 0] - c.lam[d] * ed
        s[d] = ed + c.lam[d] * e
    payload_regressor(c.body, q, v, vr, ar, Y)
    bare_torque(c.body, q, v, vr, ar, tau0)
    for d in range(nd):
        a = tau0[d]
        for i in range(3):
            a += c.known[i] * Y[i, d]
        for p in range(est.shape[0]):
            a += est[p] * Y[c.est_idx[p], d]
        u_ff[d] = a


@numba.njit(cache=True)
def prediction_error(m, mem, est, e):
    """e (nd): the newest sample's payload torque predicted by the estimate, minus the measured."""
    P, nd = mem.phi.shape[1], mem.phi.shape[2]
    for d in range(nd):
        a = -mem.y[m, d]
        for p in range(P):
            a += est[p] * mem.phi[m, p, d]
        e[d] = a


@numba.njit(cache=True)
def adapt(m, mem, c, Y, s, est, e):
    """One Euler step of p_hat' = -Gamma (K_d Y^T s + composite W^T e), projected onto [0, top]:
    Slotine and Li's adaptation law, and with ``composite`` their composite adaptation, whose
    prediction error e is the newest sample's payload torque (W = Psi at the measured state)."""
    P, nd = est.shape[0], s.shape[0]
    if c.estimator == COMPOSITE:
        prediction_error(m, mem, est, e)
    for p in range(P):
        g = 0.0
        for d in range(nd):
            g += c.kd_mean * Y[c.est_idx[p], d] * s[d]
            if c.estimator == COMPOSITE:
                g += c.composite * mem.phi[m, p, d] * e[d]
        mem.est[m, p] = min(max(est[p] - c.dt * c.gamma[p] * g, 0.0), c.top[p])


# ---- one sample ----------------------------------------------------------------------------
@numba.njit(nogil=True, cache=True)  # strict IEEE order: see manip.scheme1.fel
def est_step(j, k, k_reset, ep, io, mem, seg, look, net, xp, kin, ev, c, status, trace):
    """One 2 ms sample of scheme 2 for every seed: read the sensors (manip.physics.measure),
    store the completed sample, estimate, command u = u_ff + u_fb into ctrl, then learn
    (network, supervised, history, when c.learn) or adapt (adaptive, composite, always).

    j: sample within the epoch; k: global step count; k_reset: the step of the last reset;
    seg: the weak-form evidence (manip.scheme2.weakform.Segment); look: the visual prior in
    force (manip.scheme2.look.Look; the test phase's only); status (N, 3): [alive, step
    of divergence, cause]; trace (N, T, 3 nd + P) receives u_ff, u_fb, x (true) and the
    estimate used."""
    n_seeds, nd, P = ep.xd.shape[0], ep.xd.shape[2], c.top.shape[0]
    n_hid, n_in = net.V1.shape[1], net.V1.shape[2]
    learned = c.learned_psi
    est_kind = c.estimator
    weak_history = est_kind == HISTORY and c.weak_on
    sp = evidence.space_of(c)  # what the evidence solvers read of c
    weak = c.weak_on and (est_kind == WINDOW_FIT or est_kind == HISTORY)  # weak-form evidence of each sample
    regresses = not (est_kind == NETWORK or est_kind == SUPERVISED or est_kind == TRUE or est_kind == EXTERNAL)
    x, h, o = np.empty(n_in), np.empty(n_hid), np.empty(P)
    est, beta, gs, g = np.empty(P), np.empty(P), np.empty(P), np.empty(P)
    ps, hh, kh = np.empty((P, nd)), np.empty((P, xp.A1.shape[2])), np.empty((3, kin.W1.shape[1]))
    xq, xv, xa = np.empty(nd), np.empty(nd), np.empty(nd)  # the desired state (structured Psi)
    q, v, u_ff, u_fb, err = np.empty(nd), np.empty(nd), np.empty(nd), np.empty(nd), np.empty(nd)
    Y, tau0, vr, ar, s, e = np.empty((3, nd)), np.empty(nd), np.empty(nd), np.empty(nd), np.empty(nd), np.empty(nd)
    Q = P * P + P + 1
    stats, meas, u_s, lp, lp0 = np.empty(Q), np.empty((3, nd)), np.empty(nd), np.empty(P), np.empty(P)
    B = ev.theta.shape[1]
    sol = evidence.Solve(np.empty((P, P)), np.empty(P), np.empty((P, P)), np.empty(P), np.empty(P), np.empty(B),
                         np.arange(B))
    ws = weakform.Scratch(np.empty((nd, nd)), np.empty((nd, nd)), np.empty(nd), np.empty((3, nd)), np.empty(nd),
                          np.empty(nd), np.empty(nd), np.empty((P, nd)), np.empty(Q), np.empty(P), np.empty(P),
                          evidence.Solve(np.empty((P, P)), np.empty(P), np.empty((P, P)), np.empty(P), np.empty(P),
                                         np.empty(1), np.arange(1)))
    for m in range(n_seeds):
        if status[m, 0] == 0:  # diverged earlier
            hold_still(m, io.ctrl, io.qpos, io.qvel)
            continue
        read_sensors(m, j, k, k_reset, ep.noise, io, mem.ring, c.sensing, q, v)
        count = completed_sample(m, k, k_reset, mem.ring, c.sensing, meas, u_s)
        if count >= 0:
            store_somatic(m, k - 1 - c.sensing.delay, meas, u_s, mem.soma)
            if weak:
                first = seg.first[m, 0]
                weakform.add_sample(m, count, meas[2], u_s, mem.est[m], seg, c, ws)
                if seg.first[m, 0] != first:  # the detector saw a switch the look did not announce: it misled
                    look.on[m] = 0
            elif regresses:
                store_sample(m, count, u_s, meas, mem, c, xp, kin, Y, tau0, hh, kh, stats)
            if c.kinematic and j > c.sensing.delay:  # the epoch's samples, for the experts' learning (tip_learning)
                for d in range(nd):
                    for i in range(3):
                        ep.log[m, j - 1 - c.sensing.delay, d, i] = meas[i, d]
                    ep.log[m, j - 1 - c.sensing.delay, d, 3] = u_s[d]
        ok = True
        for d in range(nd):
            if not (abs(io.qpos[m, d]) < STATE_BOUND and abs(io.qvel[m, d]) < STATE_BOUND and abs(io.qacc[m, d]) < math.inf):
                ok = False
        if not ok:
            status[m, 0], status[m, 1], status[m, 2] = 0, k, 1
            hold_still(m, io.ctrl, io.qpos, io.qvel)
            continue
        for d in range(nd):  # the feedback on what the sensors report
            u_fb[d] = c.kp[d] * (ep.xd[m, j, d, 2] - q[d]) + c.kd[d] * (ep.xd[m, j, d, 1] - v[d])
        if learned:
            experts_forward(m, xp, ep.feat[m, j], hh, ps)
        elif c.kinematic:
            for d in range(nd):
                xq[d], xv[d], xa[d] = ep.xd[m, j, d, 2], ep.xd[m, j, d, 1], ep.xd[m, j, d, 0]
            kinematic_psi(m, kin, xq, xv, xa, c.est_idx, ps, kh)
        else:
            for p in range(P):
                for d in range(nd):
                    ps[p, d] = ep.psi[m, j, p, d]
        # the estimate
        if est_kind == NETWORK or est_kind == SUPERVISED:
            network_input(m, k - c.sensing.delay, mem.soma, c.scale, c.center, c.stride, c.normalize, x)
            network_forward(m, net, c.top, x, h, o)
            for p in range(P):  # network: held where the command hardly depends on it
                beta[p] = 1.0
                est[p] = o[p]
                if est_kind == NETWORK and c.hold2[p] > 0.0:
                    psi2 = 0.0
                    for d in range(nd):
                        psi2 += ps[p, d] * ps[p, d]
                    beta[p] = psi2 / (psi2 + c.hold2[p])
                    if k <= k_reset:
                        mem.est[m, p] = o[p]
                    est[p] = mem.est[m, p] + beta[p] * (o[p] - mem.est[m, p])
        elif est_kind == TRUE:
            est[:] = ep.true[m]
        elif est_kind == LEAST_SQUARES:
            if not evidence.window_solve(mem.total[m], sp, sol, est):
                est[:] = mem.est[m]  # not yet full rank: keep the previous estimate
        elif est_kind == WINDOW_FIT:
            est[:] = seg.fit[m]
        elif weak_history:  # the prior: the look's while it holds (manip.scheme2.look), else the network's own
            if not (c.cue_on and look.on[m] == 1 and look_solve(m, count, seg, look, ev, c, sp, mem.est[m], lp, lp0,
                                                                sol)):
                evidence.weighted_solve(seg.items[m], sol.idx, ev.theta[m], ev.log_prec[m], sp, sol)
            for p in range(P):  # evidence=off: the look's mean alone in the test
                a = look.mean[m, p] if c.prior_only and not c.learn else sol.pt[p]
                est[p] = min(max(c.unit[p] * a, 0.0), c.top[p])
        elif est_kind == HISTORY:
            evidence.history_forward(mem.blocks[m], ev.theta[m], ev.log_prec[m], k - k_reset, sp, sol, est)
        else:  # adaptive, composite; external: written from Python before this sample
            est[:] = mem.est[m]
        # the command
        if est_kind == ADAPTIVE or est_kind == COMPOSITE:
            slotine_li_command(m, j, ep, c, q, v, est, Y, tau0, vr, ar, s, u_ff)
        else:
            for d in range(nd):
                a = ep.tau_known[m, j, d]
                for p in range(P):
                    a += est[p] * ps[p, d]
                u_ff[d] = a
        bad = False
        for d in range(nd):
            if not c.use_ff:
                u_ff[d] = 0.0
            if not abs(u_ff[d] + u_fb[d]) < COMMAND_BOUND:
                bad = True
        if bad:
            status[m, 0], status[m, 1], status[m, 2] = 0, k, 2
            for d in range(nd):
                io.ctrl[m, d] = 0.0
            continue
        for d in range(nd):
            u = u_ff[d] + u_fb[d]
            io.ctrl[m, d] = u
            e[d] = u
            trace[m, j, d], trace[m, j, nd + d], trace[m, j, 2 * nd + d] = u_ff[d], u_fb[d], io.qpos[m, d]
        record_command(m, k, mem.ring, e)
        for p in range(P):
            trace[m, j, 3 * nd + p] = est[p]
            mem.est[m, p] = est[p]
        # adaptation (always: that is adaptive control) and learning
        if est_kind == ADAPTIVE or est_kind == COMPOSITE:
            adapt(m, mem, c, Y, s, est, e)
            continue
        if not c.learn:
            continue
        if c.exact_error:  # Section 6.2: the exact command error u - u_ff in place of u_fb
            for d in range(nd):
                a = ep.tau_known[m, j, d] - u_ff[d]
                for p in range(P):
                    a += ep.true[m, p] * ep.psi[m, j, p, d]
                err[d] = a
        else:
            for d in range(nd):
                err[d] = u_fb[d]
        if est_kind == NETWORK:  # FEL: d u_ff / d s_p = Psi_p beta_p o_p (1 - o_p / top_p), error u_fb or the exact one
            for p in range(P):
                gp = 0.0
                for d in range(nd):
                    gp += err[d] * ps[p, d]
                gs[p] = gp * beta[p] * o[p] * (1.0 - o[p] / c.top[p])
            network_backprop(m, net, x, h, gs, c.eta_est)
        elif est_kind == SUPERVISED:  # descent on 1/2 sum_p ((o_p - p_p) / pscale_p)^2
            for p in range(P):
                gs[p] = -(o[p] - ep.true[m, p]) / c.pscale[p] ** 2 * o[p] * (1.0 - o[p] / c.top[p])
            network_backprop(m, net, x, h, gs, c.eta_est)
        elif est_kind == HISTORY:  # FEL, and once per block the payload-torque prediction error
            for p in range(P):
                gp = 0.0
                for d in range(nd):
                    gp += err[d] * ps[p, d]
                g[p] = gp
            if weak_history:
                weakform.learn_history(m, count, seg, ev, c, sol, g)  # the look is not shown in learning
            else:
                count = k - k_reset
                evidence.history_learn_fel(mem.blocks[m], ev.theta[m], ev.log_prec[m], count, sp, sol, g, ev.grad[m])
                if count > 0 and count % c.tap == 0:
                    evidence.history_learn_prediction(mem.blocks[m], ev.theta[m], ev.log_prec[m], count, sp, sol,
                                                      c.composite, ev.grad[m])
                    evidence.history_step(ev.theta[m], ev.log_prec[m], ev.grad[m], ev.msq[m], c.eta_hist)
        if learned:
            experts_learn(m, xp, ep.feat[m, j], hh, est, err, c.eta_psi)


@numba.njit(nogil=True, cache=True)
def est_epoch(mj_step, model_ptr, data_ptr, k0, k_reset, ep, io, mem, seg, look, net, xp, kin, ev, c, status, trace):
    """A whole epoch of est_step and mj_step, compiled and without the GIL."""
    for j in range(ep.xd.shape[1]):
        est_step(j, k0 + j, k_reset, ep, io, mem, seg, look, net, xp, kin, ev, c, status, trace)
        mj_step(model_ptr, data_ptr)
