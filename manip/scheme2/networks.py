"""Torch modules of scheme 2 (Fig. 14), batched over N independent seeds, float64: the
estimation network, the learned Psi experts and the estimation network with memory. As in
scheme 1 the compiled loop (manip.kernels.step) updates their memory in place.
"""
from __future__ import annotations

import numpy as np
import torch
from torch import nn

from ..learned_psi.experts import DTYPE, init_layers, param, param_input_major


class EstimationNetwork(nn.Module):
    """Scheme 2's estimation network (Fig. 14): somatic input -> tanh hidden layer -> sigmoid
    outputs scaled to (0, top_j): the object's parameters p_hat_j (M [kg], B [N s/m], K [N/m];
    those estimated). The bound keeps the feedforward finite while the network is wrong."""

    def __init__(self, n_seeds: int, n_in: int, n_hidden: int, top):
        super().__init__()
        P = len(top)
        self.V1, self.c1 = param_input_major(n_seeds, n_hidden, n_in), param(n_seeds, n_hidden)
        self.V2, self.c2 = param(n_seeds, P, n_hidden), param(n_seeds, P)
        self.register_buffer("top", torch.tensor(top, dtype=DTYPE))

    @staticmethod
    def shapes(n_in: int, n_hidden: int, P: int) -> tuple:
        """Per seed, the shapes `_init_layers` draws: V1, c1, V2."""
        return (n_hidden, n_in), (n_hidden,), (P, n_hidden)

    def init_(self, rngs: list[np.random.Generator], start, out_std: float = 0.01) -> "EstimationNetwork":
        """Hidden layer uniform in +-1/sqrt(fan_in); output weights small; output bias such that
        every estimate starts at ``start`` (the middle of its training range)."""
        init_layers(rngs, self.V1, self.c1, self.V2, out_std)
        with torch.no_grad():
            self.c2[:] = torch.logit(torch.tensor(start, dtype=DTYPE) / self.top)
        return self

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """p_hat (N, P) for somatic input x (N, n_in)."""
        h = torch.tanh(torch.einsum("nhd,nd->nh", self.V1, x) + self.c1)
        return self.top * torch.sigmoid(torch.einsum("nph,nh->np", self.V2, h) + self.c2)


class HistoryNetwork(nn.Module):
    """The estimation network with memory (manip.estimators.evidence): a least-squares layer over the
    history of per-block statistics of the measured samples, whose learned weights are a
    memory kernel (log weight theta_b per block age) and a prior precision (log_prec_p); the
    prior mean is fixed (the middle of the training range)."""

    def __init__(self, n_seeds: int, n_blocks: int, n_params: int, prior):
        super().__init__()
        self.theta = param(n_seeds, n_blocks)
        self.log_prec = param(n_seeds, n_params)
        self.register_buffer("prior", torch.as_tensor(prior, dtype=DTYPE))
        # the compiled learning rule's state (manip.estimators.evidence.history_step)
        self.register_buffer("grad", torch.zeros(n_seeds, n_blocks + n_params, dtype=DTYPE))
        self.register_buffer("msq", torch.zeros(n_seeds, n_blocks + n_params, dtype=DTYPE))

    def init_(self, log_weight: float) -> "HistoryNetwork":
        """Every block weight exp(log_weight), unit prior precision."""
        with torch.no_grad():
            self.theta.fill_(log_weight)
            self.log_prec.zero_()
        return self

    def forward(self, S: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
        """p~ (N, P) for block statistics S (N, B, P, P) and c (N, B, P), blocks newest first."""
        w = torch.exp(self.theta)
        lam = torch.exp(self.log_prec)
        A = torch.diag_embed(lam) + torch.einsum("nb,nbpq->npq", w, S)
        r = lam * self.prior + torch.einsum("nb,nbp->np", w, c)
        return torch.linalg.solve(A, r)
