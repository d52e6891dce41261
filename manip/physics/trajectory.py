"""Desired trajectories from an Ornstein-Uhlenbeck process with consistent derivatives.

The paper (Section 4) draws the desired trajectory x_d (acceleration, velocity, position)
from an Ornstein-Uhlenbeck process without giving its form. A first-order OU process has no
derivatives, and an OU acceleration integrated twice drifts without bound. We use the
multivariate OU process of the state s = (x, x', x'', x''') with four poles at -lam:

    ds = A s dt + b dW,  A the companion matrix of (D + lam)^4,  b = (0, 0, 0, c),

sampled exactly (no integration error) at the 2 ms period. It is stationary and Gaussian,
so position, velocity and acceleration stay bounded (each within a few standard deviations
of its mean), and x' and x'' are the exact derivatives of x: acceleration is continuous
and differentiable, so finite differences of the samples agree to O(dt^2).
Each dof is an independent copy, scaled to stationary standard deviation ``std`` about
``center``. Stationary stds are std * (1, lam/sqrt(5), lam^2/sqrt(5)) for (x, x', x'').
"""
from __future__ import annotations

from dataclasses import dataclass
from math import comb, factorial

import numba
import numpy as np

ACC, VEL, POS = 0, 1, 2  # order of the last axis of a trajectory: (x'', x', x), as eqn inputs
ORDER = 4


@dataclass(frozen=True)
class OUSpec:
    """Desired-trajectory process; one entry per dof in std and center."""

    lam: float = 3.0                 # pole of the 4th-order process [1/s]
    std: tuple[float, ...] = (1.0,)  # stationary standard deviation of position [m or rad]
    center: tuple[float, ...] = (0.0,)  # mean position [m or rad]


def transition(lam: float, dt: float):
    """Exact discretisation of the unit process: (Phi, L, P) with s_{k+1} = Phi s_k + L xi_k,
    xi ~ N(0, I), and P the stationary covariance; position has unit stationary variance."""
    A = np.zeros((ORDER, ORDER))
    A[np.arange(ORDER - 1), np.arange(1, ORDER)] = 1.0
    A[-1] = [-comb(ORDER, k) * lam ** (ORDER - k) for k in range(ORDER)]
    N = A + lam * np.eye(ORDER)  # nilpotent: (A + lam I)^4 = 0 for the companion matrix
    Phi = np.exp(-lam * dt) * sum(np.linalg.matrix_power(N * dt, k) / factorial(k) for k in range(ORDER))
    b = np.zeros(ORDER)
    b[-1] = 1.0
    eye = np.eye(ORDER)
    P = np.linalg.solve(np.kron(eye, A) + np.kron(A, eye), -np.outer(b, b).ravel()).reshape(ORDER, ORDER)
    c2 = 1.0 / P[0, 0]  # noise intensity that gives var(x) = 1
    # one step's innovation covariance Q = c2 int_0^dt e^{As} b b^T e^{A^T s} ds, by Gauss-Legendre
    # quadrature (exact to rounding for this smooth integrand; P - Phi P Phi^T would cancel)
    nodes, weights = np.polynomial.legendre.leggauss(16)
    Q = np.zeros((ORDER, ORDER))
    for z, w in zip(nodes, weights):
        t = dt * (z + 1) / 2
        e = np.exp(-lam * t) * sum(np.linalg.matrix_power(N * t, k) / factorial(k) for k in range(ORDER)) @ b
        Q += (w * dt / 2 * c2) * np.outer(e, e)
    vals, vecs = np.linalg.eigh(Q)  # Q is positive definite but very ill-conditioned
    return Phi, vecs * np.sqrt(np.clip(vals, 0.0, None)), c2 * P


@numba.njit(cache=True)
def _propagate(phi, chol, state, noise, out):
    """s_{k+1} = Phi s_k + L xi_k for every member and dof; out[..., k, :] = s_k."""
    n, steps, ndof, order = noise.shape
    nxt = np.empty(order)
    for m in range(n):
        for d in range(ndof):
            s = state[m, d]
            for k in range(steps):
                out[m, k, d, :] = s
                for i in range(order):
                    acc = 0.0
                    for j in range(order):
                        acc += phi[i, j] * s[j] + chol[i, j] * noise[m, k, d, j]
                    nxt[i] = acc
                s[:] = nxt


class OUTrajectory:
    """Desired trajectories for a batch of N members, each with its own random generator."""

    def __init__(self, spec: OUSpec, dt: float, rngs: list[np.random.Generator]):
        if len(spec.std) != len(spec.center):
            raise ValueError(f"OU spec: std {spec.std} and center {spec.center} need one entry per dof")
        if spec.lam <= 0 or min(spec.std) <= 0:
            raise ValueError(f"OU spec: lam={spec.lam} and std={spec.std} must be > 0")
        self.spec, self.dt, self.rngs = spec, dt, rngs
        self.ndof = len(spec.std)
        self.phi, self.chol, P = transition(spec.lam, dt)
        start = np.linalg.cholesky(P)
        # each member starts from a draw of the stationary distribution: no transient
        self.state = np.stack([rng.standard_normal((self.ndof, ORDER)) @ start.T for rng in rngs])

    def sample(self, n_steps: int) -> np.ndarray:
        """The next ``n_steps`` samples, shape (N, n_steps, ndof, 3), last axis (x'', x', x)."""
        noise = np.empty((len(self.rngs), n_steps, self.ndof, ORDER))
        for rng, buf in zip(self.rngs, noise):
            rng.standard_normal(out=buf)
        s = np.empty_like(noise)
        _propagate(self.phi, self.chol, self.state, noise, s)
        std, center = np.asarray(self.spec.std), np.asarray(self.spec.center)
        out = s[..., 2::-1] * std[:, None]  # (x'', x', x) in units
        out[..., POS] += center
        return out

    def position_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """Position and velocity (N, ndof) of the next sample, without drawing it."""
        std = np.asarray(self.spec.std)
        return self.state[..., 0] * std + np.asarray(self.spec.center), self.state[..., 1] * std

    def stationary_std(self) -> np.ndarray:
        """Stationary standard deviations (ndof, 3) of (x'', x', x)."""
        lam = self.spec.lam
        return np.asarray(self.spec.std)[:, None] * np.array([lam**2 / 5**0.5, lam / 5**0.5, 1.0])


# Default desired trajectories. Cart: x_d has std 1.6 m, x_d' 2.15 m/s, x_d'' 6.44 m/s^2, so
# that M x'', B x' and K x of the paper's objects are of one order (README: this amplitude is
# what gives the paper's sigma its meaning). Arm: joint angles swing 0.3 rad (std) about an
# elbow-bent posture whose tip is 0.31 m from the spring's anchor line x = 0, far from the
# straight-arm singularity.
DEFAULT_SPECS: dict[str, OUSpec] = {
    "cart": OUSpec(lam=3.0, std=(1.6,), center=(0.0,)),
    "arm": OUSpec(lam=3.0, std=(0.3, 0.3), center=(0.3, 1.2)),
}
