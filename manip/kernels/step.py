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

Each stage runs over every seed of the group before the next (the comment above the stages says
why). `run_samples` is the front door: keyword arguments,
checked, one compiled call. The state travels in manip.kernels.state.StepState."""
from __future__ import annotations

import math

import mujoco
import numba
import numpy as np

from .. import jit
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
from ..learned_psi.kinematic import experts_forward, experts_learn, kinematic_psi, kinematic_regressor
from ..physics import stepping
from ..physics.dynamics import bare_torque, regressor
from ..physics.measure import completed_sample, read_sensors, record_command
from ..physics.stepping import COMMAND_BOUND, STATE_BOUND, hold_still
from .network_kernels import network_backprop, network_forward, network_input, store_somatic
from .state import StepState


@numba.njit(inline="always")
def weak_evidence(estimator, weak_on) -> bool:
    """The rung reads the weak form of the measured q (window-fit; history under noise) or its
    switch detector (output-error)."""
    e = estimator
    return weak_on and (e == WINDOW_FIT or e == HISTORY or e == OUTPUT_ERROR)


@numba.njit(inline="always")
def sample_evidence(estimator) -> bool:
    """The rung regresses on each sample's Psi of the measured state (least squares, history)."""
    e = estimator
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
# Each stage runs over every live seed before the next stage starts (the seeds are independent;
# what a seed's stages hand on is in s.cy, manip.kernels.state.Carry). A stage binds at its top,
# once a sample, the arrays and numbers it touches and the named tuples it hands to helpers: numba
# passes a named tuple by value and counts a reference to each of its arrays where it is bound.
# StepState is about ten kilobytes of array structs; stages given it once per seed (inlined or
# called) cost 5-7 us per seed and sample, more than the sample's arithmetic (docs/speed.md).
@numba.njit(inline="always")
def solve_of(sol, m):
    """Seed m's solve scratch (evidence.Solve) of the carried one."""
    return evidence.Solve(sol.A[m], sol.r[m], sol.L[m], sol.dsc[m], sol.pt[m], sol.w[m], sol.idx[m])


@numba.njit(cache=True)
def sense(j, k, k_reset, s) -> None:
    """Stage 1, every seed: hold still the diverged, read the sensors into cy.q, cy.v, store the
    completed sample (if any) as the rung's evidence, its count since the reset in cy.count (-1:
    none yet), and mark diverged a seed whose true state is out of bounds."""
    q, v, count, meas, u_s, ring, sens = s.cy.q, s.cy.v, s.cy.count, s.sc.meas, s.sc.u_s, s.mem.ring, s.c.sensing
    status, ctrl, qpos, qvel, qacc, noise = s.status, s.io.ctrl, s.io.qpos, s.io.qvel, s.io.qacc, s.ep.noise
    soma, mem_est, seg_first, look_on, log, age = s.mem.soma, s.mem.est, s.seg.first, s.look.on, s.ep.log, s.ep.age
    head = log.shape[1] - s.ep.xd.shape[1]  # rows of the epoch before at the log's front
    estimator, weak_on, kinematic = s.c.estimator, s.c.weak_on, s.c.kinematic
    weak, regress = weak_evidence(estimator, weak_on), sample_evidence(estimator)
    io, mem, seg, c, xp, kin, ws = s.io, s.mem, s.seg, s.c, s.xp, s.kin, s.sc.ws  # once a sample
    Y, hh, tau0, kh, stats = s.cy.Y, s.cy.hh, s.sc.tau0, s.sc.kh, s.sc.stats
    for m in range(status.shape[0]):
        if status[m, 0] == 0:  # diverged earlier
            hold_still(m, ctrl, qpos, qvel)
            continue
        read_sensors(m, j, k, k_reset, noise, io, ring, sens, q[m], v[m])
        c_m = completed_sample(m, k, k_reset, ring, sens, meas, u_s)
        count[m] = c_m
        if c_m >= 0:
            store_somatic(m, k - 1 - sens.delay, meas, u_s, soma)
            if weak:
                first = seg_first[m, 0]
                if kinematic:  # the payload's regressor of the structured experts, not the arm's kinematics
                    weakform.backward_velocity(meas[2], seg.prev[m], c.dt, ws.col)
                    kinematic_regressor(m, kin, meas[2], ws.col, c.est_idx, ws.G, ws.Y, kh, ws.zero, ws.e)
                weakform.add_sample(m, c_m, meas[2], u_s, mem_est[m], seg, c, ws, kinematic)
                if seg_first[m, 0] != first:  # the detector saw a switch the look did not announce: it misled
                    look_on[m] = 0
            elif regress:
                store_sample(m, c_m, u_s, meas, mem, c, xp, kin, Y[m], tau0, hh[m], kh, stats)
            row = head + j - 1 - sens.delay  # sample j - 1 - delay of the epoch
            if kinematic and row >= 0:  # the epoch's samples, for the experts' learning (tip_learning), and the
                for d in range(meas.shape[1]):  # head's last, completed in this epoch (segment_fit)
                    for i in range(3):
                        log[m, row, d, i] = meas[i, d]
                    log[m, row, d, 3] = u_s[d]
                if weak:
                    age[m, row] = c_m - seg_first[m, 0]
        if not state_in_bounds(m, qpos, qvel, qacc):
            status[m, 0], status[m, 1], status[m, 2] = 0, k, 1
            hold_still(m, ctrl, qpos, qvel)


@numba.njit(inline="always")
def state_in_bounds(m, qpos, qvel, qacc) -> bool:
    """Seed m's true state is finite and within STATE_BOUND."""
    for d in range(qpos.shape[1]):
        if not (abs(qpos[m, d]) < STATE_BOUND and abs(qvel[m, d]) < STATE_BOUND and abs(qacc[m, d]) < math.inf):
            return False
    return True


@numba.njit(cache=True)
def desired_psi(j, s) -> None:
    """Stage 2, every live seed: cy.u_fb, the PD feedback on what the sensors report, and cy.ps
    (P, nd), Psi of the estimated parameters at the desired state (analytic, learned, or structured)."""
    status, xd, psi, feat, q, v, u_fb, ps, hh = s.status, s.ep.xd, s.ep.psi, s.ep.feat, s.cy.q, s.cy.v, s.cy.u_fb, \
        s.cy.ps, s.cy.hh
    kp, kd, est_idx, xq, xv, xa, kh = s.c.kp, s.c.kd, s.c.est_idx, s.sc.xq, s.sc.xv, s.sc.xa, s.sc.kh
    learned, kinematic, xp, kin = s.c.learned_psi, s.c.kinematic, s.xp, s.kin
    nd, P = q.shape[1], ps.shape[1]
    for m in range(status.shape[0]):
        if status[m, 0] == 0:
            continue
        for d in range(nd):
            u_fb[m, d] = kp[d] * (xd[m, j, d, 2] - q[m, d]) + kd[d] * (xd[m, j, d, 1] - v[m, d])
        if learned:
            experts_forward(m, xp, feat[m, j], hh[m], ps[m])
        elif kinematic:
            for d in range(nd):
                xq[d], xv[d], xa[d] = xd[m, j, d, 2], xd[m, j, d, 1], xd[m, j, d, 0]
            kinematic_psi(m, kin, xq, xv, xa, est_idx, ps[m], kh)
        else:
            for p in range(P):
                for d in range(nd):
                    ps[m, p, d] = psi[m, j, p, d]


@numba.njit(inline="always")
def network_estimate(m, k, k_reset, delay, estimator, hold2, soma, scale, center, stride, normalize, net, top, x, h,
                     o, beta, est, ps, mem_est, t) -> None:
    """network, supervised: the estimation network on the somatic samples; the network's output
    is held where the command hardly depends on it (Consts.hold2). x .. ps: seed m's rows; t
    (n_hid) scratch."""
    network_input(m, k - delay, soma, scale, center, stride, normalize, x)
    network_forward(m, net, top, x, h, o, t)
    nd = ps.shape[1]
    for p in range(o.shape[0]):
        beta[p] = 1.0
        est[p] = o[p]
        if estimator == NETWORK and hold2[p] > 0.0:
            psi2 = 0.0
            for d in range(nd):
                psi2 += ps[p, d] * ps[p, d]
            beta[p] = psi2 / (psi2 + hold2[p])
            if k <= k_reset:
                mem_est[m, p] = o[p]
            est[p] = mem_est[m, p] + beta[p] * (o[p] - mem_est[m, p])


@numba.njit(inline="always")
def weak_history_estimate(m, count, seg, look, ev, c, sp, items, mem_est, lp, lp0, sol, est) -> None:
    """history on the weak form, seed m: the history network's layer over the segment's evidence
    (items: the weak form's, or the output-error estimator's), its prior the look's while the look
    holds (manip.integrated.look), else its own (history_prior=range: the range's, written to
    ev.log_prec); evidence=off: the look's mean alone in the test.
    sol, est: seed m's; lp, lp0 scratch."""
    if not (c.cue_on and look.on[m] == 1 and look_solve(m, count, seg, look, ev, c, sp, mem_est, lp, lp0, sol)):
        if c.range_prior:  # history_prior=range: the prior's precision now, which learning then reads too
            v = weakform.segment_noise(m, count, seg, c, mem_est, ev.theta[m, weakform.SEGMENT])
            weakform.prior_log_precision(v, c.unit, c.prior_var, ev.log_prec[m])
        evidence.weighted_solve(items, sol.idx, ev.theta[m], ev.log_prec[m], sp, sol)
    for p in range(est.shape[0]):
        a = look.mean[m, p] if c.prior_only and not c.learn else sol.pt[p]
        est[p] = min(max(c.unit[p] * a, c.bottom[p]), c.top[p])


@numba.njit(cache=True)
def estimate(k, k_reset, s, sp) -> None:
    """Stage 3, every live seed: the rung's estimate into cy.est."""
    e, weak_on, delay, hold2 = s.c.estimator, s.c.weak_on, s.c.sensing.delay, s.c.hold2
    status, count, est, mem_est, true, sol = s.status, s.cy.count, s.cy.est, s.mem.est, s.ep.true, s.cy.sol
    x, h, o, beta, ps, soma, scale, center, top = s.cy.x, s.cy.h, s.cy.o, s.cy.beta, s.cy.ps, s.mem.soma, s.c.scale, \
        s.c.center, s.c.top
    stride, normalize, total, fit, blocks, theta, log_prec = s.c.stride, s.c.normalize, s.mem.total, s.seg.fit, \
        s.mem.blocks, s.ev.theta, s.ev.log_prec
    seg, look, ev, c, net, oe_items, lp, lp0 = s.seg, s.look, s.ev, s.c, s.net, s.oe_items, s.sc.lp, s.sc.lp0
    for m in range(status.shape[0]):
        if status[m, 0] == 0:
            continue
        if e == NETWORK or e == SUPERVISED:
            network_estimate(m, k, k_reset, delay, e, hold2, soma, scale, center, stride, normalize, net, top, x[m],
                             h[m], o[m], beta[m], est[m], ps[m], mem_est, s.sc.dh)  # dh: written before read
        elif e == TRUE:
            est[m] = true[m]
        elif e == LEAST_SQUARES:
            if not evidence.window_solve(total[m], sp, solve_of(sol, m), est[m]):
                est[m] = mem_est[m]  # not yet full rank: keep the previous estimate
        elif e == WINDOW_FIT:
            est[m] = fit[m]
        elif e == HISTORY and weak_on:
            items = oe_items[m] if c.oe_items else seg.items[m]
            weak_history_estimate(m, count[m], seg, look, ev, c, sp, items, mem_est[m], lp, lp0, solve_of(sol, m),
                                  est[m])
        elif e == HISTORY:
            evidence.history_forward(blocks[m], theta[m], log_prec[m], k - k_reset, sp, solve_of(sol, m), est[m])
        else:  # adaptive, composite; external, output-error: written before this sample
            est[m] = mem_est[m]


@numba.njit(cache=True)
def command(j, k, s) -> None:
    """Stage 4, every live seed: u_ff into cy.u_ff and u = u_ff + u_fb into ctrl, with the trace
    and the command ring; a seed whose u is not finite or too large is marked diverged instead."""
    status, est, ps, u_ff, u_fb, e_s, q, v, Y, sl = s.status, s.cy.est, s.cy.ps, s.cy.u_ff, s.cy.u_fb, s.cy.e, \
        s.cy.q, s.cy.v, s.cy.Y, s.cy.s
    ctrl, qpos, trace, tau_known, xd, mem_est, ring = s.io.ctrl, s.io.qpos, s.trace, s.ep.tau_known, s.ep.xd, \
        s.mem.est, s.mem.ring
    lam, body, known, est_idx, tau0, vr, ar = s.c.lam, s.c.body, s.c.known, s.c.est_idx, s.sc.tau0, s.sc.vr, s.sc.ar
    estimator, use_ff = s.c.estimator, s.c.use_ff
    nd, P = u_fb.shape[1], est.shape[1]
    for m in range(status.shape[0]):
        if status[m, 0] == 0:
            continue
        if estimator == ADAPTIVE or estimator == COMPOSITE:
            adaptive.slotine_li_command(xd[m, j], lam, body, known, est_idx, q[m], v[m], est[m], Y[m], tau0, vr, ar,
                                        sl[m], u_ff[m])
        else:
            for d in range(nd):
                a = tau_known[m, j, d]
                for p in range(P):
                    a += est[m, p] * ps[m, p, d]
                u_ff[m, d] = a
        bad = False
        for d in range(nd):
            if not use_ff:
                u_ff[m, d] = 0.0
            if not abs(u_ff[m, d] + u_fb[m, d]) < COMMAND_BOUND:
                bad = True
        if bad:
            status[m, 0], status[m, 1], status[m, 2] = 0, k, 2
            for d in range(nd):
                ctrl[m, d] = 0.0
            continue
        for d in range(nd):
            u = u_ff[m, d] + u_fb[m, d]
            ctrl[m, d] = u
            e_s[m, d] = u
            trace[m, j, d], trace[m, j, nd + d], trace[m, j, 2 * nd + d] = u_ff[m, d], u_fb[m, d], qpos[m, d]
        record_command(m, k, ring, e_s[m])
        for p in range(P):
            trace[m, j, 3 * nd + p] = est[m, p]
            mem_est[m, p] = est[m, p]


@numba.njit(inline="always")
def error_signal(m, j, exact_error, tau_known, true, psi, u_ff, u_fb, err) -> None:
    """err: what learning reads as the command error, u_fb (feedback-error-learning) or, in
    Section 6.2's comparison, the exact command error u - u_ff (u_ff, u_fb: seed m's)."""
    nd = u_fb.shape[0]
    if exact_error:
        for d in range(nd):
            a = tau_known[m, j, d] - u_ff[d]
            for p in range(true.shape[1]):
                a += true[m, p] * psi[m, j, p, d]
            err[d] = a
    else:
        for d in range(nd):
            err[d] = u_fb[d]


@numba.njit(inline="always")
def history_learn(m, k, k_reset, count, seg, ev, c, sp, items, blocks, sol, err, ps, g) -> None:
    """history, seed m: FEL through the layer's solve (g = err . Psi_j), and once per block the
    payload-torque prediction error; on the weak form (items: its evidence, or the output-error
    estimator's) through manip.estimators.weakform (the look is not shown in learning). blocks,
    sol, ps: seed m's; g scratch."""
    nd = ps.shape[1]
    for p in range(g.shape[0]):
        gp = 0.0
        for d in range(nd):
            gp += err[d] * ps[p, d]
        g[p] = gp
    if c.weak_on:
        weakform.learn_history(m, count, seg, items, ev, c, sol, g, not c.oe_items)
        return
    n = k - k_reset
    theta, log_prec, grad = ev.theta[m], ev.log_prec[m], ev.grad[m]
    evidence.history_learn_fel(blocks, theta, log_prec, n, sp, sol, g, grad)
    if n > 0 and n % c.tap == 0:
        evidence.history_learn_prediction(blocks, theta, log_prec, n, sp, sol, c.composite, grad)
        evidence.history_step(theta, log_prec, grad, ev.msq[m], c.eta_hist)


@numba.njit(inline="always")
def network_gradient(m, e, nd, err, ps, o, beta, top, true, pscale, gs) -> None:
    """gs, the ascent direction on the network's output units of seed m: FEL (network: d u_ff /
    d s_p = Psi_p beta_p o_p (1 - o_p / top_p)) or the supervised descent on
    1/2 sum_p ((o_p - p_p) / pscale_p)^2. ps .. beta: seed m's."""
    for p in range(o.shape[0]):
        if e == NETWORK:
            gp = 0.0
            for d in range(nd):
                gp += err[d] * ps[p, d]
            gs[p] = gp * beta[p] * o[p] * (1.0 - o[p] / top[p])
        else:
            gs[p] = -(o[p] - true[m, p]) / pscale[p] ** 2 * o[p] * (1.0 - o[p] / top[p])


@numba.njit(cache=True)
def learn(j, k, k_reset, s, sp) -> None:
    """Stage 5, every live seed: adaptation (always: that is adaptive control), or, when c.learn,
    learning."""
    e, learning, learned, exact_error = s.c.estimator, s.c.learn, s.c.learned_psi, s.c.exact_error
    status, count, est, ps, o, beta, x, h, hh, u_ff, u_fb, e_s, Y, sl, sol = s.status, s.cy.count, s.cy.est, \
        s.cy.ps, s.cy.o, s.cy.beta, s.cy.x, s.cy.h, s.cy.hh, s.cy.u_ff, s.cy.u_fb, s.cy.e, s.cy.Y, s.cy.s, s.cy.sol
    err, gs, dh, top, pscale, true, tau_known, psi, feat = s.sc.err, s.sc.gs, s.sc.dh, s.c.top, s.c.pscale, \
        s.ep.true, s.ep.tau_known, s.ep.psi, s.ep.feat
    phi, y, mem_est, gamma, est_idx = s.mem.phi, s.mem.y, s.mem.est, s.c.gamma, s.c.est_idx
    seg, ev, c, net, xp, oe_items, blocks, g = s.seg, s.ev, s.c, s.net, s.xp, s.oe_items, s.mem.blocks, s.sc.g
    nd = ps.shape[2]
    for m in range(status.shape[0]):
        if status[m, 0] == 0:
            continue
        if e == ADAPTIVE or e == COMPOSITE:
            adaptive.adapt(e == COMPOSITE, c.kd_mean, c.composite, c.dt, gamma, top, est_idx, phi[m], y[m], Y[m],
                           sl[m], est[m], e_s[m], mem_est[m])
            continue
        if not learning:
            continue
        error_signal(m, j, exact_error, tau_known, true, psi, u_ff[m], u_fb[m], err)
        if e == NETWORK or e == SUPERVISED:
            network_gradient(m, e, nd, err, ps[m], o[m], beta[m], top, true, pscale, gs)
            network_backprop(m, net, x[m], h[m], gs, c.eta_est, dh)
        elif e == HISTORY:
            items = oe_items[m] if c.oe_items else seg.items[m]
            history_learn(m, k, k_reset, count[m], seg, ev, c, sp, items, blocks[m], solve_of(sol, m), err, ps[m], g)
        if learned:
            experts_learn(m, xp, feat[m, j], hh[m], est[m], err, c.eta_psi)


# ---- one sample, an epoch, and the front door -----------------------------------------------
@numba.njit(nogil=True, cache=True)
def completed_samples(j, k, k_reset, s, meas, u, count):
    """The sample completed at step k for every live seed of StepState s, as est_step will find
    it (reading the sensors twice in a step gives the same values): its measured (q'', q', q)
    into meas (N, 3, nd), its command into u (N, nd), its count since the reset into count (N,)
    (-1: none yet, or a diverged seed). What the rungs fed from outside est_step read."""
    q, v, status, noise, ring, sens = s.cy.q, s.cy.v, s.status, s.ep.noise, s.mem.ring, s.c.sensing
    for m in range(status.shape[0]):
        if status[m, 0] == 0:
            count[m] = -1
            continue
        read_sensors(m, j, k, k_reset, noise, s.io, ring, sens, q[m], v[m])
        count[m] = completed_sample(m, k, k_reset, ring, sens, meas[m], u[m])


@numba.njit(nogil=True, cache=True)  # strict IEEE order: see manip.scheme1.fel
def est_step(j, k, k_reset, s):
    """One 2 ms sample of scheme 2 for every seed of the group held in s (a StepState): j the
    sample within the epoch, k the global step count, k_reset the step of the last reset."""
    sp = evidence.space_of(s.c)  # what the evidence solvers read of c
    sense(j, k, k_reset, s)
    desired_psi(j, s)
    estimate(k, k_reset, s, sp)
    command(j, k, s)
    learn(j, k, k_reset, s, sp)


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
        jit.call(est_epoch, mj_step, model_ptr, data_ptr, k0, k_reset, state)
        return
    for j in range(state.ep.xd.shape[1]):
        jit.call(est_step, j, k0 + j, k_reset, state)
        mujoco.mj_step(plant.model, plant.data)
