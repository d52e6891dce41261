"""Feedback-error-learning of the gated mixture of experts (eqns 1-6).

Two paths compute the same thing:
- the reference path, torch functions one per equation, with the update of eqn 5 taken
  by autograd of eqn 2 (used by tests and the naive benchmark);
- the fast path, ``fel_step``: one compiled sample of the closed loop for every seed of a
  batch, with the closed-form rules of eqn 5 written out. tests/test_fel.py checks that the
  two give the same weights.
"""
from __future__ import annotations

import functools
import math

import numba
import numpy as np
import torch

# quasi-target readings of eqn 1 (README, "Decisions"); TARGET_EXACT: the exact command (Section 6.2)
TARGET_TOTAL, TARGET_FEEDFORWARD, TARGET_EXACT = 0, 1, 2
# gate inputs
GATE_SOMATIC, GATE_VISUAL, GATE_BOTH = 0, 1, 2
# causes of a diverged seed
CAUSES = {1: "non-finite or out-of-range state", 2: "non-finite or out-of-range command"}
STATE_BOUND = 1e3  # |x| [m] or |x'| [m/s] beyond which a seed counts as diverged
COMMAND_BOUND = 1e6  # |u| [N]
N_SOMATIC = 4  # samples of the somatic input (eqn 7)


# ---- reference path (torch) ------------------------------------------------------------
def quasi_target(u, u_ff, u_fb, reading: int = TARGET_TOTAL):
    """Eqn 1, u' = u + u_fb. ``reading`` TARGET_TOTAL: u is the total command u_ff + u_fb
    (so u' = u_ff + 2 u_fb); TARGET_FEEDFORWARD: u is the network's output (u' = u_ff + u_fb)."""
    return (u if reading == TARGET_TOTAL else u_ff) + u_fb


def mixture_output(g, u_i):
    """Eqn 4: u_ff = sum_i g_i u_i."""
    return (g * u_i).sum(-1)


def log_likelihood(g, u_i, target, sigma):
    """Eqn 2: ln L = ln sum_i g_i exp(-|u' - u_i|^2 / 2 sigma^2), per seed."""
    return torch.logsumexp(torch.log(g) - (target[..., None] - u_i) ** 2 / (2 * sigma**2), dim=-1)


def posterior(g, u_i, target, sigma):
    """Eqn 6: g(i | X, u') = g_i e^{-|u'-u_i|^2/2s^2} / sum_j g_j e^{-|u'-u_j|^2/2s^2}."""
    return torch.softmax(torch.log(g) - (target[..., None] - u_i) ** 2 / (2 * sigma**2), dim=-1)


def reference_step(gate, experts, x, z, target, sigma, eta_gate, eta_expert):
    """One gradient-ascent step on eqn 2 by autograd (the rules of eqn 5), in place.
    ``target`` u' is a fixed quasi-target: it is not differentiated through."""
    g = gate(x)
    ll = log_likelihood(g, experts(z), target.detach(), sigma).sum()
    params = [gate.W1, gate.b1, gate.W2, gate.b2, experts.W] + ([experts.c] if experts.c.requires_grad else [])
    grads = torch.autograd.grad(ll, params)
    with torch.no_grad():
        for p, gr in zip(params, grads):
            p += (eta_expert if p is experts.W or p is experts.c else eta_gate) * gr


# ---- fast path (compiled) ----------------------------------------------------------------
@numba.njit(inline="always")
def hold_still(m, ctrl, qpos, qvel):
    """A diverged seed m: no command, state at zero, so MuJoCo never sees its bad values."""
    for d in range(qpos.shape[1]):
        ctrl[m, d] = 0.0
        qpos[m, d] = 0.0
        qvel[m, d] = 0.0


# No fastmath: with reassociation or FMA contraction allowed, the machine code (and so the last
# bits of every sum) differed between a freshly compiled kernel and the cached one, and the
# learning dynamics amplify last-bit differences; strict IEEE order keeps every run identical.
@numba.njit(inline="always")
def push_somatic(m, soma, qacc, last):
    """The step just taken is now complete: push its (x'', x', x, u) into the somatic buffer
    (eqn 7), newest first."""
    for r in range(N_SOMATIC - 1, 0, -1):
        for c in range(4):
            soma[m, r, c] = soma[m, r - 1, c]
    soma[m, 0, 0] = qacc[m, 0]
    soma[m, 0, 1] = last[m, 1]
    soma[m, 0, 2] = last[m, 0]
    soma[m, 0, 3] = last[m, 2]


@numba.njit(inline="always")
def sample_begins(m, k, qpos, qvel, qacc, ctrl, soma, last, status):
    """The start of sample k for seed m: False for a seed that diverged earlier, or whose state
    is now not finite or beyond STATE_BOUND (marked diverged at step k, cause 1); either is held
    still. Otherwise (and from k = 1 on) the step just completed is pushed into the somatic buffer."""
    if status[m, 0] == 0:  # diverged earlier: hold it still, touch nothing else
        hold_still(m, ctrl, qpos, qvel)
        return False
    if k > 0:
        push_somatic(m, soma, qacc, last)
    if abs(qpos[m, 0]) < STATE_BOUND and abs(qvel[m, 0]) < STATE_BOUND and abs(qacc[m, 0]) < math.inf:
        return True
    status[m, 0], status[m, 1], status[m, 2] = 0, k, 1
    hold_still(m, ctrl, qpos, qvel)
    return False


@numba.njit(inline="always")
def apply_command(m, j, k, u_ff, u_fb, pos, vel, ctrl, last, status, trace):
    """u = u_ff + u_fb into the plant's ctrl, kept as the step's (x, x', u) in ``last`` and
    (u_ff, u_fb, x, x') in trace[m, j, :4]; returns u, or NaN for a command beyond COMMAND_BOUND
    (the seed is marked diverged at step k, cause 2, and gets no command)."""
    u = u_ff + u_fb
    if not abs(u) < COMMAND_BOUND:
        status[m, 0], status[m, 1], status[m, 2] = 0, k, 2
        ctrl[m, 0] = 0.0
        return math.nan
    ctrl[m, 0] = u
    last[m, 0], last[m, 1], last[m, 2] = pos, vel, u
    trace[m, j, 0], trace[m, j, 1], trace[m, j, 2], trace[m, j, 3] = u_ff, u_fb, pos, vel
    return u


@numba.njit(inline="always")
def learning_target(reading, u_exact, u, u_ff, u_fb):
    """The target u' that learning moves u_ff towards: eqn 1 in its reading (TARGET_TOTAL:
    u + u_fb; TARGET_FEEDFORWARD: u_ff + u_fb), or the exact command (TARGET_EXACT, Section 6.2,
    known in simulation only)."""
    if reading == TARGET_EXACT:
        return u_exact
    return (u if reading == TARGET_TOTAL else u_ff) + u_fb


@numba.njit(inline="always")
def sigmoid_layer(m, W1, b1, x, h):
    """h = sigmoid(W1 x + b1) of seed m: the gate's hidden units (eqn 3), or the single network's."""
    for i in range(W1.shape[1]):
        a = b1[m, i]
        for q in range(W1.shape[2]):
            a += W1[m, i, q] * x[q]
        h[i] = 1.0 / (1.0 + math.exp(-a))


@numba.njit(inline="always")
def gate_input_of(m, soma, retina, hp, gate_input, x):
    """The gate's input X into x[:16 or 32]: the scaled somatic samples (eqn 7) and/or the
    retina (eqn 8); both: eqn 9. Returns the number written."""
    n = 0
    if gate_input != GATE_VISUAL:
        for r in range(N_SOMATIC):
            for c in range(4):
                x[n] = soma[m, r, c] / hp[5 + c]
                n += 1
    if gate_input != GATE_SOMATIC:
        for p in range(retina.shape[1]):
            x[n] = retina[m, p]
            n += 1
    return n


@numba.njit(nogil=True, cache=True)
def fel_step(j, k, xd, u_exact, qpos, qvel, qacc, ctrl, soma, last, retina, W1, b1, W2, b2, We, be, hp, flags,
             status, trace):
    """One 2 ms sample of scheme 1 for every seed: gate and experts forward (eqns 3, 4),
    u = u_ff + u_fb written to the plant's ctrl, then, when learning, eqns 1, 6 and 5.

    j: sample within the epoch; k: global sample count (recorded when a seed diverges).
    xd (N, T, 3) desired (x'', x', x); u_exact (N, T) the exact command of the desired
    trajectory for the held object, the target of reading TARGET_EXACT [N]; qpos/qvel/qacc/ctrl (N, 1) live MuJoCo views;
    soma (N, 4, 4) somatic samples newest first, each (x'', x', x, u) of one completed step;
    last (N, 3) the (x, x', u) of the step just taken, waiting for its x'' (= qacc now);
    retina (N, 16); W1 b1 W2 b2 gate and We be expert weights (updated in place);
    hp = [Kp, Kd, sigma, eta_gate, eta_expert, scale x'', scale x', scale x, scale u];
    flags = [learn, target reading, gate input, expert bias];
    status (N, 3) int: [alive, step of divergence, cause]; trace (N, T, 4 + E) receives
    u_ff, u_fb, x, x', g_1..g_E.
    """
    n_seeds, n_exp, n_hid, n_in = xd.shape[0], W2.shape[1], W2.shape[2], W1.shape[2]
    kp, kd, sigma2 = hp[0], hp[1], hp[2] * hp[2]
    eta_g, eta_e = hp[3], hp[4]
    learn, reading, gate_input, bias = flags[0], flags[1], flags[2], flags[3]
    x = np.empty(n_in)
    h = np.empty(n_hid)
    d1 = np.empty(n_hid)
    s = np.empty(n_exp)
    g = np.empty(n_exp)
    ui = np.empty(n_exp)
    post = np.empty(n_exp)
    for m in range(n_seeds):
        if not sample_begins(m, k, qpos, qvel, qacc, ctrl, soma, last, status):
            continue
        pos, vel = qpos[m, 0], qvel[m, 0]
        gate_input_of(m, soma, retina, hp, gate_input, x)
        # gate forward, eqn 3, with log g kept for eqn 6
        sigmoid_layer(m, W1, b1, x, h)
        smax = -math.inf
        for e in range(n_exp):
            a = b2[m, e]
            for i in range(n_hid):
                a += W2[m, e, i] * h[i]
            s[e] = a
            smax = max(smax, a)
        tot = 0.0
        for e in range(n_exp):
            g[e] = math.exp(s[e] - smax)
            tot += g[e]
        log_tot = math.log(tot)
        for e in range(n_exp):
            g[e] /= tot
        # experts and mixture, eqn 4
        za, zv, zx = xd[m, j, 0], xd[m, j, 1], xd[m, j, 2]
        u_ff = 0.0
        for e in range(n_exp):
            ui[e] = We[m, e, 0] * za + We[m, e, 1] * zv + We[m, e, 2] * zx + be[m, e]
            u_ff += g[e] * ui[e]
        u_fb = kp * (zx - pos) + kd * (zv - vel)
        u = apply_command(m, j, k, u_ff, u_fb, pos, vel, ctrl, last, status, trace)
        if math.isnan(u):
            continue
        for e in range(n_exp):
            trace[m, j, 4 + e] = g[e]
        if not learn:
            continue
        target = learning_target(reading, u_exact[m, j], u, u_ff, u_fb)  # eqn 1, or the exact target
        pmax = -math.inf
        for e in range(n_exp):  # eqn 6, in logs: ln g_i - |u' - u_i|^2 / 2 sigma^2
            post[e] = (s[e] - smax - log_tot) - (target - ui[e]) ** 2 / (2.0 * sigma2)
            pmax = max(pmax, post[e])
        tot = 0.0
        for e in range(n_exp):
            post[e] = math.exp(post[e] - pmax)
            tot += post[e]
        for e in range(n_exp):
            post[e] /= tot
        # eqn 5, gate: d lnL / d s_i = g(i|X,u') - g_i, back-propagated (W2 before its update)
        for i in range(n_hid):
            back = 0.0
            for e in range(n_exp):
                back += W2[m, e, i] * (post[e] - g[e])
            d1[i] = back * h[i] * (1.0 - h[i])
        for e in range(n_exp):
            de = eta_g * (post[e] - g[e])
            b2[m, e] += de
            for i in range(n_hid):
                W2[m, e, i] += de * h[i]
        for i in range(n_hid):
            di = eta_g * d1[i]
            b1[m, i] += di
            for q in range(n_in):
                W1[m, i, q] += di * x[q]
        # eqn 5, experts: eta g(i|X,u') (u' - u_i) / sigma^2 times d u_i / d w_i = (x_d'', x_d', x_d)
        for e in range(n_exp):
            c = eta_e * post[e] * (target - ui[e]) / sigma2
            We[m, e, 0] += c * za
            We[m, e, 1] += c * zv
            We[m, e, 2] += c * zx
            if bias:
                be[m, e] += c


@functools.lru_cache(maxsize=1)
def mujoco_step_function():
    """MuJoCo's C ``mj_step(const mjModel*, mjData*)`` as a ctypes function, so compiled code can
    step the plant without returning to Python. It comes from the shared library that the
    ``mujoco`` bindings themselves load, so it acts on the same MjModel/MjData (their
    ``_address``)."""
    import ctypes
    import glob
    import os

    import mujoco

    libs = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco*.so*")) +
                  glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco*.dylib")))
    if not libs:
        return None
    step = ctypes.CDLL(libs[0]).mj_step
    step.argtypes, step.restype = [ctypes.c_void_p, ctypes.c_void_p], None
    return step


@numba.njit(nogil=True, cache=True)
def fel_epoch(mj_step, model_ptr, data_ptr, k0, xd, u_exact, qpos, qvel, qacc, ctrl, soma, last, retina, W1, b1,
              W2, b2, We, be, hp, flags, status, trace):
    """A whole epoch of ``fel_step`` and ``mj_step``, compiled and without the GIL: the same
    arithmetic in the same order as the Python loop over the two (tests/test_fel.py)."""
    for j in range(xd.shape[1]):
        fel_step(j, k0 + j, xd, u_exact, qpos, qvel, qacc, ctrl, soma, last, retina, W1, b1, W2, b2, We, be, hp,
                 flags, status, trace)
        mj_step(model_ptr, data_ptr)
