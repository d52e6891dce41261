"""Feedback-error-learning of the gated mixture of experts (eqns 1-6).

Two paths compute the same thing:
- the reference path, torch functions one per equation, with the update of eqn 5 taken
  by autograd of eqn 2 (used by tests and the naive benchmark);
- the fast path, ``fel_step``: one compiled sample of the closed loop for every seed of a
  batch, with the closed-form rules of eqn 5 written out. tests/test_fel.py checks that the
  two give the same weights.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np
import torch

from .. import vmath
from ..errors import InputError
from ..paper import N_SOMATIC
from ..physics.stepping import COMMAND_BOUND, STATE_BOUND, hold_still

# quasi-target readings of eqn 1 (README, "Decisions"); TARGET_EXACT: the exact command (Section 6.2)
TARGET_TOTAL, TARGET_FEEDFORWARD, TARGET_EXACT = 0, 1, 2
# gate inputs
GATE_SOMATIC, GATE_VISUAL, GATE_BOTH = 0, 1, 2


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
class Epoch(NamedTuple):
    """What one epoch feeds the kernel, per seed."""

    xd: np.ndarray       # (N, T, 3) desired (x'', x', x) [m/s^2, m/s, m]
    u_exact: np.ndarray  # (N, T) the exact command of the desired trajectory for the held object [N]
                         # (the target of TARGET_EXACT, Section 6.2)
    retina: np.ndarray   # (N, 16) the visual cue on the retina (eqn 8)


class Memory(NamedTuple):
    """Buffers carried from sample to sample (checkpointed)."""

    soma: np.ndarray  # (N, 4, 4) somatic samples newest first, each (x'', x', x, u) of one completed step
    last: np.ndarray  # (N, 3) the (x, x', u) of the step just taken, waiting for its x'' (= qacc now)


class Weights(NamedTuple):
    """The gate's and the experts' weights, per seed, updated in place (manip.scheme1.networks);
    the single network of Section 6.4 keeps its layers in the gate's arrays."""

    W1T: np.ndarray  # (N, n_in, H): W1T[m, q, i] = W1[m, i, q], the gate's W1 in its memory order (networks)
    b1: np.ndarray  # (N, H)
    W2: np.ndarray  # (N, E, H)
    b2: np.ndarray  # (N, E)
    We: np.ndarray  # (N, E, 3) expert weights on (x_d'', x_d', x_d)
    be: np.ndarray  # (N, E) expert biases (zero unless expert_bias)


def weights_of(gate, experts=None) -> Weights:
    """The kernels' views of a GatingNetwork's (or the single network's) and LinearExperts' weights,
    sharing their memory (the kernels update the modules in place); no experts: (N, 1) empty ones."""
    W1T = gate.W1.detach().numpy().transpose(0, 2, 1)
    if not W1T.flags.c_contiguous:
        raise InputError("gate.W1: expected the input-major memory of manip.scheme1.networks.GatingNetwork")
    n = W1T.shape[0]
    We, be = ((experts.W.detach().numpy(), experts.c.detach().numpy()) if experts is not None
              else (np.zeros((n, 1, 3)), np.zeros((n, 1))))
    return Weights(W1T, gate.b1.detach().numpy(), gate.W2.detach().numpy(), gate.b2.detach().numpy(), We, be)


class Settings(NamedTuple):
    """The settings a sample reads (GatingConfig's, per sample); ``learn`` changes between epochs."""

    kp: float           # feedback gains [N/m]
    kd: float           # [N s/m]
    sigma: float        # variance scaling of eqn 2 [N]
    eta_gate: float     # learning rate of the gate (the single network: its rate), per sample
    eta_expert: float   # learning rate of the experts, per sample
    scale: np.ndarray   # (4,) divisors of the somatic (x'', x', x, u) in the gate's input
    u_scale: float      # the command scale s_u of the single network's output [N]
    learn: bool         # apply eqns 1, 6, 5 after the command
    reading: int        # TARGET_TOTAL | TARGET_FEEDFORWARD | TARGET_EXACT
    gate_input: int     # GATE_SOMATIC | GATE_VISUAL | GATE_BOTH
    bias: bool          # the experts have a bias (the paper's have none)


# No fastmath: with reassociation or FMA contraction allowed, the machine code (and so the last
# bits of every sum) differed between a freshly compiled kernel and the cached one, and the
# learning dynamics amplify last-bit differences; strict IEEE order keeps every run identical.
@numba.njit(inline="always")
def push_somatic(m, soma, last, qacc):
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
def sample_begins(m, k, ctrl, qpos, qvel, qacc, soma, last, status):
    """The start of sample k for seed m: False for a seed that diverged earlier, or whose state
    is now not finite or beyond STATE_BOUND (marked diverged at step k, cause 1); either is held
    still. Otherwise (and from k = 1 on) the step just completed is pushed into the somatic buffer.
    The helpers of a sample take arrays, not the named tuples holding them: numba counts a reference
    to each array of a tuple an inlined function is given (manip.kernels.step's stages)."""
    if status[m, 0] == 0:  # diverged earlier: hold it still, touch nothing else
        hold_still(m, ctrl, qpos, qvel)
        return False
    if k > 0:
        push_somatic(m, soma, last, qacc)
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
def sigmoid_layer(m, W1T, b1, x, h, t):
    """h = sigmoid(W1 x + b1) of seed m: the gate's hidden units (eqn 3), or the single network's.
    Each unit's sum runs over the inputs in order; an input's column is added to every unit at once
    (W1T input-major: contiguous across units, so in SIMD with no reassociation), and the logistic
    function is taken over the layer in SIMD (manip.vmath; t scratch)."""
    n_hid = W1T.shape[2]
    for i in range(n_hid):
        h[i] = b1[m, i]
    for q in range(W1T.shape[1]):
        xq = x[q]
        for i in range(n_hid):
            h[i] += W1T[m, q, i] * xq
    vmath.sigmoid_layer(h, t, n_hid)


@numba.njit(inline="always")
def descend_layer(m, W1T, b1, x, d1, n_hid):
    """b1 += d1 and W1 += d1 x^T for seed m (W1T input-major), each weight's own update."""
    for i in range(n_hid):
        b1[m, i] += d1[i]
    for q in range(W1T.shape[1]):
        xq = x[q]
        for i in range(n_hid):
            W1T[m, q, i] += d1[i] * xq


@numba.njit(inline="always")
def gate_input_of(m, soma, retina, gate_input, scale, x):
    """The gate's input X into x[:16 or 32]: the scaled somatic samples (eqn 7) and/or the
    retina (eqn 8); both: eqn 9. Returns the number written."""
    n = 0
    if gate_input != GATE_VISUAL:
        for r in range(N_SOMATIC):
            for i in range(4):
                x[n] = soma[m, r, i] / scale[i]
                n += 1
    if gate_input != GATE_SOMATIC:
        for p in range(retina.shape[1]):
            x[n] = retina[m, p]
            n += 1
    return n


@numba.njit(nogil=True, cache=True)
def fel_step(j, k, ep, io, mem, w, c, status, trace):
    """One 2 ms sample of scheme 1 for every seed: gate and experts forward (eqns 3, 4),
    u = u_ff + u_fb written to the plant's ctrl, then, when learning, eqns 1, 6 and 5.

    j: sample within the epoch; k: global sample count (recorded when a seed diverges);
    ep `Epoch`, io `manip.physics.stepping.PlantIO` (live MuJoCo views (N, 1)), mem `Memory`,
    w `Weights` (updated in place), c `Settings`; status (N, 3) int: [alive, step of divergence,
    cause]; trace (N, T, 4 + E) receives u_ff, u_fb, x, x', g_1..g_E.
    """
    n_seeds, n_exp, n_hid, n_in = ep.xd.shape[0], w.W2.shape[1], w.W2.shape[2], w.W1T.shape[1]
    sigma2 = c.sigma * c.sigma
    W1T, b1, W2, b2, We, be = w.W1T, w.b1, w.W2, w.b2, w.We, w.be
    ctrl, qpos, qvel, qacc, soma, last, retina, scale = io.ctrl, io.qpos, io.qvel, io.qacc, mem.soma, mem.last, \
        ep.retina, c.scale
    x = np.empty(n_in)
    h = np.empty(n_hid)
    t = np.empty(n_hid)
    d1 = np.empty(n_hid)
    s = np.empty(n_exp)
    g = np.empty(n_exp)
    ui = np.empty(n_exp)
    post = np.empty(n_exp)
    for m in range(n_seeds):
        if not sample_begins(m, k, ctrl, qpos, qvel, qacc, soma, last, status):
            continue
        pos, vel = qpos[m, 0], qvel[m, 0]
        gate_input_of(m, soma, retina, c.gate_input, scale, x)
        # gate forward, eqn 3, with log g kept for eqn 6
        sigmoid_layer(m, W1T, b1, x, h, t)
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
        za, zv, zx = ep.xd[m, j, 0], ep.xd[m, j, 1], ep.xd[m, j, 2]
        u_ff = 0.0
        for e in range(n_exp):
            ui[e] = We[m, e, 0] * za + We[m, e, 1] * zv + We[m, e, 2] * zx + be[m, e]
            u_ff += g[e] * ui[e]
        u_fb = c.kp * (zx - pos) + c.kd * (zv - vel)
        u = apply_command(m, j, k, u_ff, u_fb, pos, vel, ctrl, last, status, trace)
        if math.isnan(u):
            continue
        for e in range(n_exp):
            trace[m, j, 4 + e] = g[e]
        if not c.learn:
            continue
        target = learning_target(c.reading, ep.u_exact[m, j], u, u_ff, u_fb)  # eqn 1, or the exact target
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
            d1[i] = c.eta_gate * (back * h[i] * (1.0 - h[i]))
        for e in range(n_exp):
            de = c.eta_gate * (post[e] - g[e])
            b2[m, e] += de
            for i in range(n_hid):
                W2[m, e, i] += de * h[i]
        descend_layer(m, W1T, b1, x, d1, n_hid)
        # eqn 5, experts: eta g(i|X,u') (u' - u_i) / sigma^2 times d u_i / d w_i = (x_d'', x_d', x_d)
        for e in range(n_exp):
            r = c.eta_expert * post[e] * (target - ui[e]) / sigma2
            We[m, e, 0] += r * za
            We[m, e, 1] += r * zv
            We[m, e, 2] += r * zx
            if c.bias:
                be[m, e] += r


@numba.njit(nogil=True, cache=True)
def fel_epoch(mj_step, model_ptr, data_ptr, k0, ep, io, mem, w, c, status, trace):
    """A whole epoch of ``fel_step`` and ``mj_step``, compiled and without the GIL: the same
    arithmetic in the same order as the Python loop over the two (tests/test_fel.py)."""
    for j in range(ep.xd.shape[1]):
        fel_step(j, k0 + j, ep, io, mem, w, c, status, trace)
        mj_step(model_ptr, data_ptr)
