"""The learned Psi experts of Fig. 14, torch modules batched over N seeds, float64: per parameter
a small MLP of the desired trajectory (`PsiExperts`, psi=learned), or experts built on a learned
tip kinematics (`KinematicExperts`, psi=structured; the compiled twin is manip.learned_psi.kinematic),
and the layers' initialisation every scheme-2 network shares. The compiled loop updates their
memory in place."""
from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

DTYPE = torch.float64


def param(*shape):
    return nn.Parameter(torch.zeros(shape, dtype=DTYPE))


def param_input_major(n_seeds: int, n_out: int, n_in: int):
    """A (n_seeds, n_out, n_in) weight held in memory as (n_seeds, n_in, n_out): a compiled layer
    then adds each input's column to all units at once, in SIMD (manip.kernels.network_kernels)."""
    return nn.Parameter(torch.zeros((n_seeds, n_in, n_out), dtype=DTYPE).transpose(1, 2))


def init_layers(rngs: list[np.random.Generator], first, bias, out, out_std: float) -> None:
    """Per seed m, with rngs[m] in this order: the first layer and its bias uniform in
    +-1/sqrt(fan_in), the output weights N(0, out_std^2)."""
    with torch.no_grad():
        b = 1.0 / math.sqrt(first.shape[-1])
        for m, rng in enumerate(rngs):
            first[m] = torch.from_numpy(rng.uniform(-b, b, first.shape[1:]))
            bias[m] = torch.from_numpy(rng.uniform(-b, b, bias.shape[1:]))
            out[m] = torch.from_numpy(rng.normal(0.0, out_std, out.shape[1:]))


def skip_init(rngs: list[np.random.Generator], shapes: tuple) -> None:
    """Advance each seed's stream past the draws `init_layers` makes for layers of ``shapes``
    (first, bias, out; per seed): a network a run does not build leaves the streams of the
    networks drawn after it where they always were."""
    first, bias, out = shapes
    for rng in rngs:
        rng.uniform(-1.0, 1.0, first)
        rng.uniform(-1.0, 1.0, bias)
        rng.normal(0.0, 1.0, out)


class PsiExperts(nn.Module):
    """Scheme 2's expert networks (Fig. 14), one small MLP per estimated parameter j:
    features of the desired trajectory -> tanh hidden layer -> Psi_hat_j, one value per joint.
    Trained by feedback-error-learning, they should come to equal the analytic Psi_j of
    eqns 12-17 up to a scale per parameter (Section 5)."""

    def __init__(self, n_seeds: int, n_params: int, n_features: int, n_hidden: int, n_dof: int):
        super().__init__()
        self.A1, self.a1 = param(n_seeds, n_params, n_hidden, n_features), param(n_seeds, n_params, n_hidden)
        self.A2, self.a2 = param(n_seeds, n_params, n_dof, n_hidden), param(n_seeds, n_params, n_dof)

    @staticmethod
    def shapes(n_params: int, n_features: int, n_hidden: int, n_dof: int) -> tuple:
        """Per seed, the shapes `_init_layers` draws: A1, a1, A2."""
        return (n_params, n_hidden, n_features), (n_params, n_hidden), (n_params, n_dof, n_hidden)

    def init_(self, rngs: list[np.random.Generator], out_std: float = 1e-3) -> "PsiExperts":
        """Hidden layer uniform in +-1/sqrt(fan_in); output weights small, bias zero, so that
        the experts start near Psi_hat = 0 (a random Psi would drive the arm hard at once)."""
        init_layers(rngs, self.A1, self.a1, self.A2, out_std)
        return self

    def forward(self, f: torch.Tensor) -> torch.Tensor:
        """Psi_hat (..., N, P, n_dof) for trajectory features f (..., N, n_features)."""
        h = torch.tanh(torch.einsum("npkf,...nf->...npk", self.A1, f) + self.a1)
        return torch.einsum("npik,...npk->...npi", self.A2, h) + self.a2


class KinematicExperts(nn.Module):
    """Psi experts built on a learned tip kinematics x^(q) = W2 f(W1 z + b1) + b2, f = tanh or sin,
    z = (q - center) / std (manip.learned_psi.kinematic has the structure and the compiled twin):
    Psi^_M = J^T (J q'' + J' q'), Psi^_B = J^T e_x e_x^T J q', Psi^_K = J^T e_x x^, each times
    its ``scale`` (set by the calibration object, not by gradients)."""

    def __init__(self, n_seeds: int, n_hidden: int, center, std, sine: bool = False):
        super().__init__()
        nd = len(center)
        self.sine = sine
        self.W1, self.b1 = param(n_seeds, n_hidden, nd), param(n_seeds, n_hidden)
        self.W2, self.b2 = param(n_seeds, 2, n_hidden), param(n_seeds, 2)
        self.register_buffer("scale", torch.ones(n_seeds, 3, dtype=DTYPE))
        self.register_buffer("center", torch.as_tensor(center, dtype=DTYPE))
        self.register_buffer("std", torch.as_tensor(std, dtype=DTYPE))

    def init_(self, rngs: list[np.random.Generator], out_std: float = 0.1) -> "KinematicExperts":
        """Hidden layer uniform in +-1/sqrt(fan_in); output weights N(0, out_std^2) [m], bias zero."""
        init_layers(rngs, self.W1, self.b1, self.W2, out_std)
        return self

    def exact_(self, l1: float, l2: float) -> "KinematicExperts":
        """The oracle: weights that make x^ the two-link arm's tip, x = l1 cos q1 + l2 cos(q1 + q2),
        y = l1 sin q1 + l2 sin(q1 + q2), links l1, l2 [m], exactly (four sin units, cos u = sin(u + pi/2);
        the others silent), the scale 1, so that the experts are the analytic Psi (eqns 12-17)."""
        if not self.sine or self.W1.shape[1] < 4 or self.W1.shape[2] != 2:
            raise ValueError("the exact tip kinematics needs sin units, at least 4 of them, and 2 joints")
        c, s = self.center, self.std
        with torch.no_grad():
            for w in (self.W1, self.b1, self.W2, self.b2):
                w.zero_()
            for i, (both, phase) in enumerate(((0, math.pi / 2), (1, math.pi / 2), (0, 0.0), (1, 0.0))):
                self.W1[:, i, 0], self.W1[:, i, 1] = s[0], s[1] * both  # the unit's angle: q1 or q1 + q2
                self.b1[:, i] = c[0] + both * c[1] + phase
            self.W2[:, 0, 0], self.W2[:, 0, 1], self.W2[:, 1, 2], self.W2[:, 1, 3] = l1, l2, l1, l2
            self.scale.fill_(1.0)
        return self

    def tip(self, q: torch.Tensor):
        """x^ (..., N, 2) [m], J^ (..., N, 2, nd) and the hidden layer's (f, f') at q (..., N, nd)."""
        z = (q - self.center) / self.std
        s = torch.einsum("nhd,...nd->...nh", self.W1, z) + self.b1
        t, g = (torch.sin(s), torch.cos(s)) if self.sine else (torch.tanh(s), 1.0 - torch.tanh(s) ** 2)
        x = torch.einsum("nah,...nh->...na", self.W2, t) + self.b2
        J = torch.einsum("nah,...nh,nhd->...nad", self.W2, g, self.W1 / self.std)
        return x, J, t, g

    def forward(self, q: torch.Tensor, qd: torch.Tensor, qdd: torch.Tensor, tip: tuple | None = None) -> torch.Tensor:
        """Psi^ (..., N, 3, nd) of M, B, K at (q, q', q'') (..., N, nd); ``tip``: `tip(q)` when the
        caller has it."""
        x, J, t, g = self.tip(q) if tip is None else tip
        r = torch.einsum("nhd,...nd->...nh", self.W1 / self.std, qd)
        f2 = -t if self.sine else -2.0 * t * g  # f''
        jdv = torch.einsum("nah,...nh->...na", self.W2, f2 * r * r)
        acc = torch.einsum("...nad,...nd->...na", J, qdd) + jdv
        psi_m = torch.einsum("...nad,...na->...nd", J, acc)
        psi_b = J[..., 0, :] * torch.einsum("...nd,...nd->...n", J[..., 0, :], qd)[..., None]
        psi_k = J[..., 0, :] * x[..., 0:1]
        return torch.stack([psi_m, psi_b, psi_k], dim=-2) * self.scale[..., None]
