"""Section 6.4: one network in place of the modular architecture.

The paper says a single network "will not be successful because the network has too many
degrees of freedom". Here the single network sees what the gate sees plus what the experts
see, the desired (x_d'', x_d', x_d) scaled like the somatic samples, through one sigmoid
hidden layer sized so that its weight count matches the modular network's, and outputs the
command u_ff = s_u (W2 h + b2) (s_u the command scale of the somatic input). It learns by
feedback-error-learning with the target of eqn 1 (or the exact one), descending
1/2 ((u' - u_ff) / s_u)^2, the same error in the same units as the modular network's:
    dW2 = eta e h,  db2 = eta e,  dW1 = eta e W2 h (1 - h) x,  e = (u' - u_ff) / s_u.

`mono_step` takes the arguments of `manip.scheme1.fel.fel_step` so that `Scheme1` runs either; the
gate's arrays hold the single network (W2 (N, 1, H), b2 (N, 1)) and the expert arrays are
unused. The trace's one "gate output" channel is 1.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from .fel import apply_command, descend_layer, gate_input_of, learning_target, sample_begins, sigmoid_layer


def hidden_for(n_in_modular: int, hidden_modular: int, n_experts: int) -> int:
    """Hidden units of a single network with the gate's inputs plus the 3 desired values and one
    output whose weight count ((n_in + 3) H + H + H + 1) is nearest the modular network's
    (gate n_in H + H + E H + E, experts 3 E)."""
    modular = n_in_modular * hidden_modular + hidden_modular + n_experts * hidden_modular + n_experts + 3 * n_experts
    return max(1, round((modular - 1) / (n_in_modular + 3 + 2)))


def weight_count(n_in: int, hidden: int) -> int:
    """Weights of the single network with n_in inputs (desired included)."""
    return n_in * hidden + 2 * hidden + 1


@numba.njit(nogil=True, cache=True)
def mono_step(j, k, ep, io, mem, w, c, status, trace):
    """One 2 ms sample of the single network for every seed (module doc); the arguments are
    `fel_step`'s, c.eta_gate is the network's learning rate and c.u_scale the command scale s_u."""
    n_seeds, n_in, n_hid = ep.xd.shape[0], w.W1T.shape[1], w.W1T.shape[2]
    W1T, b1, W2, b2, su = w.W1T, w.b1, w.W2, w.b2, c.u_scale
    ctrl, qpos, qvel, qacc, soma, last, retina, scale = io.ctrl, io.qpos, io.qvel, io.qacc, mem.soma, mem.last, \
        ep.retina, c.scale
    x = np.empty(n_in)
    h = np.empty(n_hid)
    t = np.empty(n_hid)
    d1 = np.empty(n_hid)
    for m in range(n_seeds):
        if not sample_begins(m, k, ctrl, qpos, qvel, qacc, soma, last, status):
            continue
        pos, vel = qpos[m, 0], qvel[m, 0]
        n = gate_input_of(m, soma, retina, c.gate_input, scale, x)
        for i in range(3):  # the desired (x_d'', x_d', x_d), scaled like the somatic samples
            x[n + i] = ep.xd[m, j, i] / c.scale[i]
        sigmoid_layer(m, W1T, b1, x, h, t)
        y = b2[m, 0]
        for i in range(n_hid):
            y += W2[m, 0, i] * h[i]
        u_ff = su * y
        u_fb = c.kp * (ep.xd[m, j, 2] - pos) + c.kd * (ep.xd[m, j, 1] - vel)
        u = apply_command(m, j, k, u_ff, u_fb, pos, vel, ctrl, last, status, trace)
        if math.isnan(u):
            continue
        trace[m, j, 4] = 1.0  # the one "gate output"
        if not c.learn:
            continue
        e = c.eta_gate * (learning_target(c.reading, ep.u_exact[m, j], u, u_ff, u_fb) - u_ff) / su
        for i in range(n_hid):
            d1[i] = e * W2[m, 0, i] * h[i] * (1.0 - h[i])  # W2 before its update
            W2[m, 0, i] += e * h[i]
        descend_layer(m, W1T, b1, x, d1, n_hid)
        b2[m, 0] += e


@numba.njit(nogil=True, cache=True)
def mono_epoch(mj_step, model_ptr, data_ptr, k0, ep, io, mem, w, c, status, trace):
    """A whole epoch of ``mono_step`` and ``mj_step``, compiled and without the GIL."""
    for j in range(ep.xd.shape[1]):
        mono_step(j, k0 + j, ep, io, mem, w, c, status, trace)
        mj_step(model_ptr, data_ptr)
