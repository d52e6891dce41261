"""Torch modules of scheme 1 (Fig. 1), batched over N independent seeds, float64.

Parameters carry a leading seed axis, so one module holds the networks of every seed in a
run; checkpoints are their state_dicts. The fast training step (manip.scheme1.fel) updates the
same memory in place through numpy views, so the modules always hold the current weights.
Initial weights come from each seed's own numpy generator, so seed i starts the same
whether it runs alone or in a batch.
"""
from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

DTYPE = torch.float64


def _param(*shape):
    return nn.Parameter(torch.zeros(shape, dtype=DTYPE))


def _param_input_major(n_seeds: int, n_out: int, n_in: int):
    """A (n_seeds, n_out, n_in) weight held in memory as (n_seeds, n_in, n_out): the compiled layer
    (manip.scheme1.fel.sigmoid_layer) then adds each input's column to all units at once, in SIMD."""
    return nn.Parameter(torch.zeros((n_seeds, n_in, n_out), dtype=DTYPE).transpose(1, 2))


class GatingNetwork(nn.Module):
    """Three-layer gate: sigmoid hidden units, softmax output g_i = e^{s_i} / sum_j e^{s_j} (eqn 3).
    Sizes are the paper's 16-30-3 (somatic or visual input) and 32-50-3 (both)."""

    def __init__(self, n_seeds: int, n_in: int, n_hidden: int, n_experts: int):
        super().__init__()
        self.W1, self.b1 = _param_input_major(n_seeds, n_hidden, n_in), _param(n_seeds, n_hidden)
        self.W2, self.b2 = _param(n_seeds, n_experts, n_hidden), _param(n_seeds, n_experts)

    def init_(self, rngs: list[np.random.Generator]) -> "GatingNetwork":
        """Uniform in +-1/sqrt(fan_in) per layer (PyTorch's nn.Linear default), seed by seed."""
        with torch.no_grad():
            for m, rng in enumerate(rngs):
                for p in (self.W1, self.b1, self.W2, self.b2):
                    fan_in = self.W1.shape[2] if p is self.W1 or p is self.b1 else self.W2.shape[2]
                    b = 1.0 / math.sqrt(fan_in)
                    p[m] = torch.from_numpy(rng.uniform(-b, b, p.shape[1:]))
        return self

    def scores(self, x: torch.Tensor) -> torch.Tensor:
        """s (N, n_experts): the weighted input of each output unit, for gate input x (N, n_in)."""
        h = torch.sigmoid(torch.einsum("nhd,nd->nh", self.W1, x) + self.b1)
        return torch.einsum("neh,nh->ne", self.W2, h) + self.b2

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """g (N, n_experts), eqn 3."""
        return torch.softmax(self.scores(x), dim=-1)


class LinearExperts(nn.Module):
    """Linear experts u_i = w_i . (x_d'', x_d', x_d) (+ c_i if biased): after learning, w_i
    should hold an object's (M, B, K) (Figs 6, 8, 10). The paper's experts have no bias."""

    def __init__(self, n_seeds: int, n_experts: int, bias: bool = False):
        super().__init__()
        self.W = _param(n_seeds, n_experts, 3)
        self.c = _param(n_seeds, n_experts)  # stays zero and untrained unless bias
        self.c.requires_grad_(bias)

    def init_(self, rngs: list[np.random.Generator], std: float) -> "LinearExperts":
        """Weights normal with standard deviation ``std``, bias zero, seed by seed."""
        with torch.no_grad():
            for m, rng in enumerate(rngs):
                self.W[m] = torch.from_numpy(rng.normal(0.0, std, self.W.shape[1:]))
        return self

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        """u_i (N, n_experts) for desired (acc, vel, pos) z (N, 3)."""
        return torch.einsum("nep,np->ne", self.W, z) + self.c
