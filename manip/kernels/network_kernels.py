"""The estimation network of Fig. 14, compiled: the network's input (the last four somatic
samples, eqn 7's), its forward pass and back-propagation. The torch twin is
manip.scheme2.networks.EstimationNetwork; the learned Psi experts' kernels are manip.learned_psi."""
from __future__ import annotations

import math

import numba

from .. import vmath
from ..paper import N_SOMATIC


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
def network_forward(m, net, top, x, h, o, t):
    """Fig. 14's estimation network: tanh hidden layer, sigmoid outputs bounded to (0, top). Each
    hidden unit's sum runs over the inputs in order, an input's column added to every unit at once
    (net.V1T input-major: in SIMD with no reassociation); the layer's tanh at once
    (manip.vmath.tanh_layer: SIMD, within 1e-15 of libm's), t (n_hid) its scratch."""
    n_in, n_hid, P = net.V1T.shape[1], net.V1T.shape[2], net.V2.shape[1]
    for i in range(n_hid):
        h[i] = net.c1[m, i]
    for q in range(n_in):
        xq = x[q]
        for i in range(n_hid):
            h[i] += net.V1T[m, q, i] * xq
    vmath.tanh_layer(h, t, n_hid)
    for p in range(P):
        a = net.c2[m, p]
        for i in range(n_hid):
            a += net.V2[m, p, i] * h[i]
        o[p] = top[p] / (1.0 + math.exp(-a))


@numba.njit(cache=True)
def network_backprop(m, net, x, h, gs, rate, dh):
    """Gradient step on the network's weights given gs, the ascent direction on each output
    unit's weighted input (back-propagation through the tanh layer, V2 before its update); dh
    (n_hid) scratch."""
    n_in, n_hid, P = net.V1T.shape[1], net.V1T.shape[2], net.V2.shape[1]
    for i in range(n_hid):
        back = 0.0
        for p in range(P):
            back += net.V2[m, p, i] * gs[p]
        dh[i] = rate * back * (1.0 - h[i] * h[i])
        net.c1[m, i] += dh[i]
    for q in range(n_in):
        xq = x[q]
        for i in range(n_hid):
            net.V1T[m, q, i] += dh[i] * xq
    for p in range(P):
        net.c2[m, p] += rate * gs[p]
        for i in range(n_hid):
            net.V2[m, p, i] += rate * gs[p] * h[i]
