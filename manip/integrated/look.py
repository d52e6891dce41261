"""Section 7's visual prior: what the look of an object says about its (M, B, K) before any
movement, for the history network (manip.estimators.evidence, manip.estimators.weakform) to refine by
somatic evidence.

A gate over the retina weighs modules, each a mean and a spread of every estimated parameter; the
prior is the moment-matched Gaussian of the modules the gate gives at least GATE_FLOOR, widened
by BOX (`VisualPrior.prior`). In the test (`look_solve`) a change of cue announces a switch and
the prior enters the history network's layer as a Bayesian prior, until the evidence favours the
training range's prior by LOOK_ODDS or the detector fires. Learning needs no labels
(`VisualPrior.learn`): the segment's own least-squares estimate is the target of a mixture of
experts in the manner of eqns 4-6; a target farther than VIGILANCE from every module recruits a
free one.

The design in full: docs/architecture.md, "The look: Section 7's visual prior"; what it reaches:
docs/integrated.md.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np
import torch

from ..estimators import weakform
from ..estimators.evidence import Space, log_marginal, weighted_solve
from ..physics.retina import POSITIONS, retina_image

VAR_FLOOR = 1e-6  # a module's spread never drops below this fraction of var_broad
BOX = 3.0  # the prior's variance over the mixture's: a Gaussian as wide as a box of that variance (its half width^2)
GATE_FLOOR = 0.2  # the prior leaves out modules the gate gives less (a softmax never gives 0; module doc)
LOOK_ODDS = math.log(100.0)  # the look ends when the evidence favours the range's prior over it this much
VIGILANCE = 0.25  # a target farther than this (in widths of the range, Euclidean) from every module recruits a new one


class Look(NamedTuple):
    """The visual prior in force, per seed, as the compiled loop reads it."""

    mean: np.ndarray       # (N, P) prior mean, in units (p / unit: manip.estimators.evidence)
    var: np.ndarray        # (N, P) prior variance [kg^2, (N s/m)^2, (N/m)^2]
    on: np.ndarray         # (N,) int: 1 while the look holds (set at a change of cue; 0 once look_solve's odds
                           # test or the switch detector ends it)


def uniform_variance(ranges: np.ndarray) -> np.ndarray:
    """(P,) the variance of a uniform draw over each range of ranges (P, 2): the prior of an
    object the look says nothing about."""
    return (ranges[:, 1] - ranges[:, 0]) ** 2 / 12.0


def image(cue: int, hold: int) -> np.ndarray:
    """The retina (16,) showing ``cue`` at the position of hold ``hold`` (the four in turn)."""
    return retina_image(cue, hold % len(POSITIONS))


class VisualPrior:
    """The gate and the modules of N seeds (module doc)."""

    def __init__(self, n: int, n_modules: int, ranges: np.ndarray, rngs: list[np.random.Generator]):
        """ranges (P, 2): low and high of each estimated parameter. Every module starts free (not
        yet recruited: the gate gives it nothing) with the spread of the whole range; the gate's
        weights near 0 (rngs: one per seed)."""
        lo, hi = ranges[:, 0], ranges[:, 1]
        self.width = hi - lo
        self.var_broad = uniform_variance(ranges)
        self.W = np.stack([0.01 * r.standard_normal((n_modules, 17)) for r in rngs])
        self.W[:, :, 16] -= 30.0  # modules not yet recruited: the gate gives them nothing
        self.mu = np.tile((lo + hi) / 2, (n, n_modules, 1))
        self.var = np.tile(self.var_broad, (n, n_modules, 1))
        self.used = np.zeros((n, n_modules), dtype=bool)

    def gate(self, img: np.ndarray) -> np.ndarray:
        """g (N, J): the gate's softmax outputs for retina images img (N, 16)."""
        a = np.einsum("njk,nk->nj", self.W[:, :, :16], img) + self.W[:, :, 16]
        a -= a.max(axis=1, keepdims=True)
        e = np.exp(a)
        return e / e.sum(axis=1, keepdims=True)

    def prior(self, img: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The moment-matched mixture (mean, var), each (N, P), for images img (N, 16)."""
        g = self.gate(img)
        g = np.where(g >= GATE_FLOOR, g, 0.0)  # what the look says: the modules the gate gives a share worth naming
        g = (g / g.sum(axis=1, keepdims=True))[:, :, None]
        mean = (g * self.mu).sum(axis=1)
        var = (g * (self.var + (self.mu - mean[:, None]) ** 2)).sum(axis=1)
        return mean, var

    def look(self, img: np.ndarray, unit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The kernel's Look.mean and Look.var (N, P) for images img: the prior's mean in the
        solvers' units (p / unit) and its variance, BOX times the mixture's."""
        mean, var = self.prior(img)
        return mean / unit, np.maximum(BOX * var, VAR_FLOOR * self.var_broad)

    def learn(self, img: np.ndarray, target: np.ndarray, rate: float, gate_rate: float, ok: np.ndarray) -> None:
        """One step of the mixture of experts toward the somatic estimates target (N, P) of holds
        seen as img (N, 16), for the seeds where ok (N,) holds: h_j ~ N(target; mu_j, var_j) over
        the recruited modules (a target far from all of them recruits a free one), mu_j and var_j
        toward the target's moments by rate h_j, the gate's weights by gate_rate (h - g) [v, 1]."""
        g = self.gate(img)
        d2 = (target[:, None, :] - self.mu) ** 2
        logp = np.where(self.used, -0.5 * (d2 / self.var + np.log(self.var)).sum(axis=2), -np.inf)
        far = np.where(self.used, np.sqrt((d2 / self.width**2).sum(axis=2)), np.inf).min(axis=1) > VIGILANCE
        for m in np.flatnonzero(far & ~self.used.all(axis=1) & ok):  # recruit: the first free module takes the target
            j = int(np.argmin(self.used[m]))
            self.used[m, j], self.mu[m, j], self.var[m, j] = True, target[m], (VIGILANCE * self.width) ** 2 / 12.0
            self.W[m, j, 16] = 0.0
            logp[m] = np.where(np.arange(logp.shape[1]) == j, 0.0, -np.inf)
            d2[m] = 0.0
        logp[~np.isfinite(logp).any(axis=1)] = 0.0  # a seed without a target and no module yet: nothing to learn
        h = np.exp(logp - logp.max(axis=1, keepdims=True))
        h /= h.sum(axis=1, keepdims=True)
        h *= ok[:, None]
        g *= ok[:, None]
        r = rate * h[:, :, None]
        self.mu += r * (target[:, None, :] - self.mu)
        self.var += r * (d2 - self.var)
        np.maximum(self.var, VAR_FLOOR * self.var_broad, out=self.var)
        x = np.concatenate([img, np.ones((img.shape[0], 1))], axis=1)
        self.W += gate_rate * np.einsum("nj,nk->njk", h - g, x)

    def state_dict(self) -> dict:
        return {k: torch.from_numpy(getattr(self, k).copy()) for k in ("W", "mu", "var", "used")}

    def load_state_dict(self, s: dict) -> None:
        for k in ("W", "mu", "var", "used"):
            getattr(self, k)[:] = s[k].numpy()


@numba.njit(cache=True)
def look_solve(m, s, seg, look, ev, c, sp, est, lp, lp0, sol) -> bool:
    """The integrated estimator's solve into ``sol`` for seed m after sample s, while the look
    holds: the history network's layer over its weak-form evidence seg.items with the look's
    prior as a Bayesian prior (weakform.prior_log_precision; est: the previous estimate). At a
    block's end, when the evidence has just grown, the look ends if the evidence's marginal
    likelihood under the training range's prior (mean sp.prior, variance c.prior_var) exceeds
    that under the look's by LOOK_ODDS: the look misled. Returns whether the look still holds
    (False: look.on = 0, sol not to be used). lp, lp0 (P) are scratch."""
    v = weakform.segment_noise(m, s, seg, c, est, ev.theta[m, weakform.SEGMENT])
    weakform.prior_log_precision(v, c.unit, look.var[m], lp)
    seen = Space(sp.unit, sp.top, look.mean[m], sp.tap, sp.horizon, sp.bottom)
    if s >= 0 and (s + 1) % c.tap == 0:
        weakform.prior_log_precision(v, c.unit, c.prior_var, lp0)
        weighted_solve(seg.items[m], sol.idx, ev.theta[m], lp0, sp, sol)
        broad = log_marginal(sol, lp0, sp.prior, v)
        weighted_solve(seg.items[m], sol.idx, ev.theta[m], lp, seen, sol)
        if log_marginal(sol, lp, seen.prior, v) - broad < -LOOK_ODDS:
            look.on[m] = 0
            return False
        return True
    weighted_solve(seg.items[m], sol.idx, ev.theta[m], lp, seen, sol)
    return True
