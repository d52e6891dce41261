"""Scheme 2's closed loop, compiled: one 2 ms sample for every seed of a group, the estimator of
the object's parameters chosen by ``EstimationConfig.estimator`` (the rungs of
manip.estimators.rungs). A sample is a short pipeline, each stage its own kernel:

    sense     read the sensors (manip.physics.measure) and store the completed sample as the
              rung's evidence (the somatic ring, each sample's regression, or the weak form)
    desired   Psi of the estimated parameters at the desired state (analytic, learned experts,
              or the structured experts on a learned tip kinematics)
    estimate  the rung's estimate (a dispatch over one small kernel per rung)
    command   u = u_ff + u_fb into ctrl, with u_ff = tau_known + sum_j p_hat_j Psi_j (eqn 11)
              or Slotine and Li's law
    learn     adaptation (adaptive, composite: always), or learning (network, supervised,
              history, when Consts.learn)

The stages are inlined into `est_step` (a compiled call reference-counts every array it is
given, and StepState holds about eighty). `run_samples` is the front door: keyword arguments,
checked, one compiled call. The state travels in manip.kernels.state.StepState."""
from __future__ import annotations

import math

import mujoco
import numba
import numpy as np

from ..errors import InputError
from ..estimators import adaptive, evidence, weakform
from ..estimators.rungs import (
    ADAPTIVE,
    COMPOSITE,
    EXTERNAL,
    HISTORY,
    LEAST_SQUARES,
    NETWORK,
    OUTPUT_ERROR,
    SUPERVISED,
    TRUE,
    WINDOW_FIT,
)
from ..integrated.look import look_solve
from ..learned_psi.kinematic import experts_forward, experts_learn, kinematic_psi
from ..physics import stepping
from ..physics.dynamics import bare_torque, regressor
from ..physics.measure import completed_sample, read_sensors, record_command
from ..physics.stepping import COMMAND_BOUND, STATE_BOUND, hold_still
from .network_kernels import network_backprop, network_forward, network_input, store_somatic
from .state import StepState


@numba.njit(inline="always")
def weak_evidence(c) -> bool:
    """The rung reads the weak form of the measured q (window-fit; history under noise) or its
    switch detector (output-error)."""
    e = c.estimator
    return c.weak_on and (e == WINDOW_FIT or e == HISTORY or e == OUTPUT_ERROR)


@numba.njit(inline="always")
def sample_evidence(c) -> bool:
    """The rung regresses on each sample's Psi of the measured state (least squares, history)."""
    e = c.estimator
    return not (e == NETWORK or e == SUPERVISED or e == TRUE or e == EXTERNAL or e == OUTPUT_ERROR)


@numba.njit(cache=True)
def store_sample(m, s, u, meas, mem, c, xp, kin, psi_all, tau0, hh, kh, stats):
    """Sample s (counted from the last reset) is complete, its measured (x'', x', x) in meas
    (3, nd) and its command u (nd): for the estimators that regress on each sample, store its
    Psi (analytic, or the learned Psi experts' at the measured state), payload torque and
    statistics. psi_all (rows, nd: the payload's regressor), tau0 (nd), hh (P, H), kh (3, H) and
    stats (Q) are scratch."""
    nd = meas.shape[1]
    P = c.top.shape[0]
    regressor(c.rigid, c.body, meas[2], meas[1], meas[1], meas[0], psi_all)
    bare_torque(c.body, meas[2], meas[1], meas[1], meas[0], tau0)
    for d in range(nd):
        y = u[d] - tau0[d]
        for i in range(psi_all.shape[0]):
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


# ---- the stages of one sample -------------------------------------------------------------
@numba.njit(inline="always")
def sense(m, j, k, k_reset, s) -> int:
    """Stage 1 for seed m: read the sensors into sc.q, sc.v, and store the completed sample (if
    any) as the rung's evidence; returns its count since the reset (-1: none yet)."""
    ep, mem, c, sc = s.ep, s.mem, s.c, s.sc
    read_sensors(m, j, k, k_reset, ep.noise, s.io, mem.ring, c.sensing, sc.q, sc.v)
    count = completed_sample(m, k, k_reset, mem.ring, c.sensing, sc.meas, sc.u_s)
    if count < 0:
        return count
    store_somatic(m, k - 1 - c.sensing.delay, sc.meas, sc.u_s, mem.soma)
    if weak_evidence(c):
        first = s.seg.first[m, 0]
        weakform.add_sample(m, count, sc.meas[2], sc.u_s, mem.est[m], s.seg, c, sc.ws)
        if s.seg.first[m, 0] != first:  # the detector saw a switch the look did not announce: it misled
            s.look.on[m] = 0
    elif sample_evidence(c):
        store_sample(m, count, sc.u_s, sc.meas, mem, c, s.xp, s.kin, sc.Y, sc.tau0, sc.hh, sc.kh, sc.stats)
    if c.kinematic and j > c.sensing.delay:  # the epoch's samples, for the experts' learning (tip_learning)
        nd = sc.meas.shape[1]
        for d in range(nd):
            for i in range(3):
                ep.log[m, j - 1 - c.sensing.delay, d, i] = sc.meas[i, d]
            ep.log[m, j - 1 - c.sensing.delay, d, 3] = sc.u_s[d]
    return count


@numba.njit(inline="always")
def state_in_bounds(m, io) -> bool:
    """Seed m's true state is finite and within STATE_BOUND."""
    for d in range(io.qpos.shape[1]):
        if not (abs(io.qpos[m, d]) < STATE_BOUND and abs(io.qvel[m, d]) < STATE_BOUND
                and abs(io.qacc[m, d]) < math.inf):
            return False
    return True


@numba.njit(inline="always")
def desired_psi(m, j, s) -> None:
    """Stage 2: sc.u_fb, the PD feedback on what the sensors report, and sc.ps (P, nd), Psi of
    the estimated parameters at the desired state (analytic, learned, or structured)."""
    ep, c, sc = s.ep, s.c, s.sc
    nd, P = sc.q.shape[0], sc.ps.shape[0]
    for d in range(nd):
        sc.u_fb[d] = c.kp[d] * (ep.xd[m, j, d, 2] - sc.q[d]) + c.kd[d] * (ep.xd[m, j, d, 1] - sc.v[d])
    if c.learned_psi:
        experts_forward(m, s.xp, ep.feat[m, j], sc.hh, sc.ps)
    elif c.kinematic:
        for d in range(nd):
            sc.xq[d], sc.xv[d], sc.xa[d] = ep.xd[m, j, d, 2], ep.xd[m, j, d, 1], ep.xd[m, j, d, 0]
        kinematic_psi(m, s.kin, sc.xq, sc.xv, sc.xa, c.est_idx, sc.ps, sc.kh)
    else:
        for p in range(P):
            for d in range(nd):
                sc.ps[p, d] = ep.psi[m, j, p, d]


@numba.njit(inline="always")
def network_estimate(m, k, k_reset, s) -> None:
    """network, supervised: the estimation network on the somatic samples; the network's output
    is held where the command hardly depends on it (Consts.hold2)."""
    mem, c, sc = s.mem, s.c, s.sc
    network_input(m, k - c.sensing.delay, mem.soma, c.scale, c.center, c.stride, c.normalize, sc.x)
    network_forward(m, s.net, c.top, sc.x, sc.h, sc.o)
    nd = sc.ps.shape[1]
    for p in range(sc.o.shape[0]):
        sc.beta[p] = 1.0
        sc.est[p] = sc.o[p]
        if c.estimator == NETWORK and c.hold2[p] > 0.0:
            psi2 = 0.0
            for d in range(nd):
                psi2 += sc.ps[p, d] * sc.ps[p, d]
            sc.beta[p] = psi2 / (psi2 + c.hold2[p])
            if k <= k_reset:
                mem.est[m, p] = sc.o[p]
            sc.est[p] = mem.est[m, p] + sc.beta[p] * (sc.o[p] - mem.est[m, p])


@numba.njit(inline="always")
def weak_history_estimate(m, count, s, sp) -> None:
    """history on the weak form: the history network's layer over the segment's evidence, its
    prior the look's while the look holds (manip.integrated.look), else its own; evidence=off:
    the look's mean alone in the test."""
    mem, seg, look, ev, c, sc = s.mem, s.seg, s.look, s.ev, s.c, s.sc
    items = s.oe_items[m] if c.oe_items else seg.items[m]  # the output-error evidence, or the weak form's
    if not (c.cue_on and look.on[m] == 1 and look_solve(m, count, seg, look, ev, c, sp, mem.est[m], sc.lp, sc.lp0,
                                                        sc.sol)):
        evidence.weighted_solve(items, sc.sol.idx, ev.theta[m], ev.log_prec[m], sp, sc.sol)
    for p in range(sc.est.shape[0]):
        a = look.mean[m, p] if c.prior_only and not c.learn else sc.sol.pt[p]
        sc.est[p] = min(max(c.unit[p] * a, c.bottom[p]), c.top[p])


@numba.njit(inline="always")
def estimate(m, k, k_reset, count, s, sp) -> None:
    """Stage 3: the rung's estimate into sc.est."""
    e, mem, sc = s.c.estimator, s.mem, s.sc
    if e == NETWORK or e == SUPERVISED:
        network_estimate(m, k, k_reset, s)
    elif e == TRUE:
        sc.est[:] = s.ep.true[m]
    elif e == LEAST_SQUARES:
        if not evidence.window_solve(mem.total[m], sp, sc.sol, sc.est):
            sc.est[:] = mem.est[m]  # not yet full rank: keep the previous estimate
    elif e == WINDOW_FIT:
        sc.est[:] = s.seg.fit[m]
    elif e == HISTORY and s.c.weak_on:
        weak_history_estimate(m, count, s, sp)
    elif e == HISTORY:
        evidence.history_forward(mem.blocks[m], s.ev.theta[m], s.ev.log_prec[m], k - k_reset, sp, sc.sol, sc.est)
    else:  # adaptive, composite; external, output-error: written before this sample
        sc.est[:] = mem.est[m]


@numba.njit(inline="always")
def command(m, j, k, s) -> bool:
    """Stage 4: u_ff into sc.u_ff and u = u_ff + u_fb into ctrl, with the trace and the
    command ring; False (and the seed marked diverged) where u is not finite or too large."""
    ep, c, sc, io = s.ep, s.c, s.sc, s.io
    nd, P = sc.q.shape[0], sc.est.shape[0]
    if c.estimator == ADAPTIVE or c.estimator == COMPOSITE:
        adaptive.slotine_li_command(ep.xd[m, j], c.lam, c.body, c.known, c.est_idx, sc.q, sc.v, sc.est, sc.Y,
                                    sc.tau0, sc.vr, sc.ar, sc.s, sc.u_ff)
    else:
        for d in range(nd):
            a = ep.tau_known[m, j, d]
            for p in range(P):
                a += sc.est[p] * sc.ps[p, d]
            sc.u_ff[d] = a
    bad = False
    for d in range(nd):
        if not c.use_ff:
            sc.u_ff[d] = 0.0
        if not abs(sc.u_ff[d] + sc.u_fb[d]) < COMMAND_BOUND:
            bad = True
    if bad:
        s.status[m, 0], s.status[m, 1], s.status[m, 2] = 0, k, 2
        for d in range(nd):
            io.ctrl[m, d] = 0.0
        return False
    for d in range(nd):
        u = sc.u_ff[d] + sc.u_fb[d]
        io.ctrl[m, d] = u
        sc.e[d] = u
        s.trace[m, j, d], s.trace[m, j, nd + d], s.trace[m, j, 2 * nd + d] = sc.u_ff[d], sc.u_fb[d], io.qpos[m, d]
    record_command(m, k, s.mem.ring, sc.e)
    for p in range(P):
        s.trace[m, j, 3 * nd + p] = sc.est[p]
        s.mem.est[m, p] = sc.est[p]
    return True


@numba.njit(inline="always")
def error_signal(m, j, s) -> None:
    """sc.err: what learning reads as the command error, u_fb (feedback-error-learning) or, in
    Section 6.2's comparison, the exact command error u - u_ff."""
    ep, c, sc = s.ep, s.c, s.sc
    nd, P = sc.q.shape[0], sc.est.shape[0]
    if c.exact_error:
        for d in range(nd):
            a = ep.tau_known[m, j, d] - sc.u_ff[d]
            for p in range(P):
                a += ep.true[m, p] * ep.psi[m, j, p, d]
            sc.err[d] = a
    else:
        for d in range(nd):
            sc.err[d] = sc.u_fb[d]


@numba.njit(inline="always")
def history_learn(m, k, k_reset, count, s, sp) -> None:
    """history: FEL through the layer's solve (g = err . Psi_j), and once per block the
    payload-torque prediction error; on the weak form through manip.estimators.weakform (the
    look is not shown in learning)."""
    mem, ev, c, sc = s.mem, s.ev, s.c, s.sc
    nd = sc.ps.shape[1]
    for p in range(sc.g.shape[0]):
        gp = 0.0
        for d in range(nd):
            gp += sc.err[d] * sc.ps[p, d]
        sc.g[p] = gp
    if c.weak_on:
        items = s.oe_items[m] if c.oe_items else s.seg.items[m]
        weakform.learn_history(m, count, s.seg, items, ev, c, sc.sol, sc.g, not c.oe_items)
        return
    n = k - k_reset
    evidence.history_learn_fel(mem.blocks[m], ev.theta[m], ev.log_prec[m], n, sp, sc.sol, sc.g, ev.grad[m])
    if n > 0 and n % c.tap == 0:
        evidence.history_learn_prediction(mem.blocks[m], ev.theta[m], ev.log_prec[m], n, sp, sc.sol, c.composite,
                                          ev.grad[m])
        evidence.history_step(ev.theta[m], ev.log_prec[m], ev.grad[m], ev.msq[m], c.eta_hist)


@numba.njit(inline="always")
def learn(m, j, k, k_reset, count, s, sp) -> None:
    """Stage 5: adaptation (always: that is adaptive control), or, when c.learn, learning."""
    c, sc, mem = s.c, s.sc, s.mem
    e = c.estimator
    if e == ADAPTIVE or e == COMPOSITE:
        adaptive.adapt(e == COMPOSITE, c.kd_mean, c.composite, c.dt, c.gamma, c.top, c.est_idx, mem.phi[m], mem.y[m],
                       sc.Y, sc.s, sc.est, sc.e, mem.est[m])
        return
    if not c.learn:
        return
    error_signal(m, j, s)
    nd = sc.ps.shape[1]
    if e == NETWORK:  # FEL: d u_ff / d s_p = Psi_p beta_p o_p (1 - o_p / top_p)
        for p in range(sc.o.shape[0]):
            gp = 0.0
            for d in range(nd):
                gp += sc.err[d] * sc.ps[p, d]
            sc.gs[p] = gp * sc.beta[p] * sc.o[p] * (1.0 - sc.o[p] / c.top[p])
        network_backprop(m, s.net, sc.x, sc.h, sc.gs, c.eta_est, sc.dh)
    elif e == SUPERVISED:  # descent on 1/2 sum_p ((o_p - p_p) / pscale_p)^2
        for p in range(sc.o.shape[0]):
            sc.gs[p] = -(sc.o[p] - s.ep.true[m, p]) / c.pscale[p] ** 2 * sc.o[p] * (1.0 - sc.o[p] / c.top[p])
        network_backprop(m, s.net, sc.x, sc.h, sc.gs, c.eta_est, sc.dh)
    elif e == HISTORY:
        history_learn(m, k, k_reset, count, s, sp)
    if c.learned_psi:
        experts_learn(m, s.xp, s.ep.feat[m, j], sc.hh, sc.est, sc.err, c.eta_psi)


# ---- one sample, an epoch, and the front door -----------------------------------------------
@numba.njit(nogil=True, cache=True)
def completed_samples(j, k, k_reset, s, meas, u, count):
    """The sample completed at step k for every live seed of StepState s, as est_step will find
    it (reading the sensors twice in a step gives the same values): its measured (q'', q', q)
    into meas (N, 3, nd), its command into u (N, nd), its count since the reset into count (N,)
    (-1: none yet, or a diverged seed). What the rungs fed from outside est_step read."""
    sc = s.sc
    for m in range(s.status.shape[0]):
        if s.status[m, 0] == 0:
            count[m] = -1
            continue
        read_sensors(m, j, k, k_reset, s.ep.noise, s.io, s.mem.ring, s.c.sensing, sc.q, sc.v)
        count[m] = completed_sample(m, k, k_reset, s.mem.ring, s.c.sensing, meas[m], u[m])


@numba.njit(nogil=True, cache=True)  # strict IEEE order: see manip.scheme1.fel
def est_step(j, k, k_reset, s):
    """One 2 ms sample of scheme 2 for every seed of the group held in s (a StepState): j the
    sample within the epoch, k the global step count, k_reset the step of the last reset."""
    sp = evidence.space_of(s.c)  # what the evidence solvers read of c
    for m in range(s.ep.xd.shape[0]):
        if s.status[m, 0] == 0:  # diverged earlier
            hold_still(m, s.io.ctrl, s.io.qpos, s.io.qvel)
            continue
        count = sense(m, j, k, k_reset, s)
        if not state_in_bounds(m, s.io):
            s.status[m, 0], s.status[m, 1], s.status[m, 2] = 0, k, 1
            hold_still(m, s.io.ctrl, s.io.qpos, s.io.qvel)
            continue
        desired_psi(m, j, s)
        estimate(m, k, k_reset, count, s, sp)
        if command(m, j, k, s):
            learn(m, j, k, k_reset, count, s, sp)


@numba.njit(nogil=True, cache=True)
def est_epoch(mj_step, model_ptr, data_ptr, k0, k_reset, s):
    """A whole epoch of est_step and mj_step, compiled and without the GIL."""
    for j in range(s.ep.xd.shape[1]):
        est_step(j, k0 + j, k_reset, s)
        mj_step(model_ptr, data_ptr)


def check_state(state: StepState, k0: int, k_reset: int) -> None:
    """The checks of `run_samples`: one batch of seeds throughout, steps counted forward."""
    if not isinstance(state, StepState):
        raise InputError(f"state: expected a StepState, got {type(state).__name__}")
    n = state.ep.xd.shape[0]
    sizes = {"io.qpos": state.io.qpos.shape[0], "mem.est": state.mem.est.shape[0], "status": state.status.shape[0],
             "trace": state.trace.shape[0], "seg.fit": state.seg.fit.shape[0]}
    wrong = {k: v for k, v in sizes.items() if v != n}
    if wrong:
        raise InputError(f"state: {n} seeds in ep.xd but {wrong}")
    if not 0 <= k_reset <= k0:
        raise InputError(f"k0={k0}, k_reset={k_reset}: expected 0 <= k_reset <= k0")


def run_samples(*, plant, k0: int, k_reset: int, state: StepState, compiled: bool = True) -> None:
    """Step ``plant`` (a manip.physics.plant.Plant holding the group's seeds) through the epoch
    in ``state`` from global step k0, the last reset at k_reset: compiled with mj_step called
    from numba, or (``compiled=False``, the reference path) est_step then mj_step from Python."""
    check_state(state, k0, k_reset)
    if compiled:
        mj_step, model_ptr, data_ptr = stepping.pointers(plant.model, plant.data)
        est_epoch(mj_step, model_ptr, data_ptr, k0, k_reset, state)
        return
    for j in range(state.ep.xd.shape[1]):
        est_step(j, k0 + j, k_reset, state)
        mujoco.mj_step(plant.model, plant.data)
