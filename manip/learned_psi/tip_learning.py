"""How the structured Psi experts (manip.learned_psi.kinematic) learn, without labels: variable
projection on the measured payload torque of recent segments (one object held each).

Each learning epoch's measured samples (q, q', q'', and the torque y = u - tau_idm(q, q', q'')
that the bare arm's model leaves for the payload; under sensor noise each `smoothed` over 96 ms,
q'' from q alone) join a ring of the last BUFFER segments. After
each epoch, STEPS times: BATCH segments are drawn, each gets the parameters that explain its
torque best given the current experts (least squares, held fixed), and the experts take an Adam
step on what remains, the relative mean square of y - sum_j p*_j Psi^_j, at a rate that decays
to FINAL_RATE of eta_psi by the end of learning.

The spring's anchor (where x^_x = 0) is nearly invisible to that gradient once far off: an
anchor x0 away adds K x0 J^_x^T, a constant force along x, to the spring expert, and its effect
on the residual flattens as x0 grows (a plateau; measured, README). So the fit has a fourth
regressor, -J^_x^T (the derivative of Psi^_K by a shift of x^_x), whose coefficient per segment
is K x0; x0 of the batch by least squares, x^_x moves by ANCHOR_RATE of it per step, a fraction
that decays with the rate (under noise a batch's x0 scatters: at a constant fraction the anchor
ended 8-110 mm off, K's expert 0.061 from Psi; scripts/anchor_shift.py, docs/learned-psi.md).

Under noise the weights jitter with the batches to the end; learning ends on their mean over its
last steps (from AVERAGE_FROM on; `finish`).

A scale per expert is left free by the loss (p* absorbs it): one calibration object after
learning fixes it (``unit_equations``, manip.scheme2.training).
"""
from __future__ import annotations

import json

import numpy as np
import torch

from ..physics import twolink
from .experts import KinematicExperts

BUFFER = 1024     # segments kept (256: the experts' M 0.00069 from Psi, gamma's K 10 % at 0.5 s, against
                  # 0.00071 and 8.2 % under realistic; docs/learned-psi.md)
BATCH = 16        # segments per step
STEPS = 8         # steps per learning epoch (4: the experts about twice as far from Psi; docs/learned-psi.md)
STRIDE = 8        # every STRIDE-th sample of a segment is kept (the torque's content is slow; 4: the same
                  # experts, the steps twice as long, docs/learned-psi.md)
FINAL_RATE = 0.01  # the Adam rate decays exponentially to this fraction of eta_psi by the end of learning
ANCHOR_RATE = 0.1  # fraction of the batch's anchor estimate a step moves x^_x by
SMOOTH = 48       # samples (96 ms) a noisy sample is smoothed over (`smoothed`; 32 and 64: docs/learned-psi.md)
AVERAGE_FROM = 0.8  # learning ends on the experts' weights averaged over its steps from this fraction of it on


def payload_torque(log: np.ndarray, arm: twolink.ArmParams):
    """q, q', q'' and the payload torque y = u - tau_idm(q, q', q'') [N m] that the bare arm's
    model leaves, of measured samples log (N, T, nd, 4): (q'', q', q, u) per joint."""
    a, v, q, u = (log[..., i] for i in range(4))
    return q, v, a, u - twolink.arm_inverse_dynamics(q, v, a, arm)


def unit_equations(experts: KinematicExperts, arm: twolink.ArmParams, log: np.ndarray, p: np.ndarray):
    """Normal equations (N, 3, 3), (N, 3) of the factors s that fit the payload torque of samples
    log (N, T, nd, 4) of a known object p (N, 3) best: y ~ sum_j p_j s_j Psi^_j (incomplete samples left out)."""
    q, v, a, y = payload_torque(log, arm)
    ok = np.isfinite(np.stack([q, v, a, y], -1)).all((-1, -2))  # (N, T)
    with torch.no_grad():
        phi = experts(*(torch.from_numpy(np.nan_to_num(z).transpose(1, 0, 2).copy()) for z in (q, v, a))).numpy()
    phi = phi.transpose(1, 0, 2, 3) * ok[..., None, None] * p[:, None, :, None]  # (N, T, 3, nd): p_j Psi^_j
    y = np.nan_to_num(y) * ok[..., None]
    return np.einsum("ntjd,ntkd->njk", phi, phi), np.einsum("ntjd,ntd->nj", phi, y)


def smooth_weights(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The weights K_i = 16 s^2 (1 - s)^2 (s = i / n, i = 0 .. n, summing to 1) of a window of n
    samples and their second differences (K_{i-1} - 2 K_i + K_{i+1})."""
    s = np.arange(n + 1) / n
    K = 16 * s**2 * (1 - s) ** 2
    K /= K.sum()
    return K, np.diff(np.concatenate([[0.0], K, [0.0]]), 2)


def smoothed(log: np.ndarray, dt: float, n: int = SMOOTH) -> np.ndarray:
    """Measured samples log (N, T, nd, 4), (q'', q', q, u) per joint, as the weighted means over
    the window of n samples centred on each (NaN where the window leaves the epoch): q, q' and u
    by the weights K (`smooth_weights`), q'' from q alone as sum_i (second differences of K)_i q_i
    / dt^2, which is the same weighted mean of the true q'' (MuJoCo's Euler step makes dt^2 q''_k
    the second difference of q at k), so that the torque u = tau(q, q', q'') keeps holding to the
    second order of the window (its content is slow) while q'' carries a measured q's noise times
    |second differences of K| / dt^2 (3e-5 rad over 96 ms: 0.012 rad/s^2, against 0.5 measured)."""
    K, d2 = smooth_weights(n)
    win = np.lib.stride_tricks.sliding_window_view(log, n + 1, axis=1)  # (N, T - n, nd, 4, n + 1)
    out = np.full(log.shape, np.nan)
    mid = slice(n // 2, n // 2 + win.shape[1])
    out[:, mid, :, 1:] = win[:, :, :, 1:] @ K
    out[:, mid, :, 0] = win[:, :, :, 2] @ d2 / dt**2
    return out


class TipLearner:
    """Variable projection for N seeds' KinematicExperts (module doc)."""

    def __init__(self, experts: KinematicExperts, arm: twolink.ArmParams, lr: float, n_seeds: int, T: int, nd: int,
                 seed_seqs, dt: float = 0.0):
        """dt [s] > 0: the sensing is noisy, and each kept sample is `smoothed` from the measured q,
        q' and u over a window of SMOOTH samples (the measured q'' is not read); 0: every STRIDE-th
        measured sample as it is."""
        self.experts, self.arm, self.dt = experts, arm, dt
        self.opt = torch.optim.Adam([experts.W1, experts.b1, experts.W2, experts.b2], lr=lr)
        self.lr = lr
        self.T, self.stride = T, STRIDE
        self.buf = np.full((BUFFER, n_seeds, len(range(0, T, STRIDE)), nd, 4), np.nan)  # (q, q', q'', y) per sample
        self.count = 0
        self.avg, self.n_avg = None, 0  # the experts' weights averaged since AVERAGE_FROM (`finish`)
        self.rng = np.random.default_rng(seed_seqs[0].spawn(1)[0]) if seed_seqs else np.random.default_rng(0)

    def add(self, log: np.ndarray) -> None:
        """An epoch's measured samples log (N, T, nd, 4): (q'', q', q, u) per joint."""
        if self.dt > 0.0:
            log = smoothed(log, self.dt)
        q, v, a, y = payload_torque(log, self.arm)
        self.buf[self.count % len(self.buf)] = np.stack([q, v, a, y], -1)[:, ::self.stride]
        self.count += 1

    def step(self, progress: float) -> float:
        """STEPS variable-projection steps at the rate of ``progress`` (0 to 1) through learning; the mean loss."""
        n = min(self.count, len(self.buf))
        if n < BATCH:
            return float("nan")
        decay = FINAL_RATE ** progress
        for g in self.opt.param_groups:
            g["lr"] = self.lr * decay
        total = 0.0
        for _ in range(STEPS):
            pick = self.rng.choice(n, BATCH, replace=False)
            seg = torch.from_numpy(self.buf[pick].transpose(0, 2, 1, 3, 4))  # (B, T, N, nd, 4)
            ok = torch.isfinite(seg).all(-1).all(-1)  # samples of a complete row (not a seed that diverged)
            seg = torch.nan_to_num(seg)
            tip = self.experts.tip(seg[..., 0])
            phi = self.experts(seg[..., 0], seg[..., 1], seg[..., 2], tip)  # (B, T, N, 3, nd)
            J = tip[1]
            # d Psi^_K / d(x^_x): a shift of the spring's anchor
            anchor = -J[..., 0, :] * self.experts.scale[:, 2, None]
            phi = torch.cat([phi, anchor[..., None, :]], -2) * ok[..., None, None]  # (B, T, N, 4, nd)
            y = seg[..., 3] * ok[..., None]
            A = torch.einsum("btnjd,btnkd->bnjk", phi, phi)
            c = torch.einsum("btnjd,btnd->bnj", phi, y)
            eye = torch.eye(4, dtype=A.dtype) * (1e-12 * A.diagonal(dim1=-2, dim2=-1).sum(-1)[..., None, None] + 1e-30)
            p = torch.linalg.solve(A + eye, c).detach()  # (B, N, 4): the best M, B, K and K x0, held
            r = y - torch.einsum("bnj,btnjd->btnd", p, phi)
            loss = ((r**2).sum((1, 3)) / ((y**2).sum((1, 3)) + 1e-30)).mean(0).sum()
            self.opt.zero_grad()
            loss.backward()
            self.opt.step()
            with torch.no_grad():  # the anchor x0 where the spring is slack, least squares over the batch: x^_x from it
                x0 = (p[..., 2] * p[..., 3]).sum(0) / (p[..., 2] ** 2).sum(0).clamp_min(1e-30)
                self.experts.b2[:, 0] -= ANCHOR_RATE * decay * x0
                if progress >= AVERAGE_FROM:  # the running mean of the weights after each step
                    self.n_avg += 1
                    if self.avg is None:
                        self.avg = [torch.zeros_like(w) for w in self._weights()]
                    for a, w in zip(self.avg, self._weights()):
                        a += (w - a) / self.n_avg
            total += float(loss.detach()) / STEPS / self.buf.shape[1]
        return total

    def _weights(self) -> list:
        """The experts' weights that learning moves."""
        return [self.experts.W1, self.experts.b1, self.experts.W2, self.experts.b2]

    def finish(self) -> None:
        """The end of learning: the experts take their weights averaged since AVERAGE_FROM (in place:
        the compiled loop reads their memory)."""
        if self.avg is not None:
            with torch.no_grad():
                for x, a in zip(self._weights(), self.avg):
                    x.copy_(a)
            self.avg = None

    def state_dict(self) -> dict:
        return {"buf": torch.from_numpy(self.buf.copy()), "stride": self.stride, "count": self.count,
                "opt": self.opt.state_dict(),
                **({"avg": [a.clone() for a in self.avg], "n_avg": self.n_avg} if self.avg is not None else {}),
                "rng": json.dumps(self.rng.bit_generator.state)}

    def load_state_dict(self, s: dict) -> None:
        """A checkpoint's state; one made with another STRIDE or BUFFER keeps its buffer and its stride
        (a checkpoint without one was made at 4, STRIDE until 1256774; BUFFER was 256 until this change)."""
        buf, stride = s["buf"].numpy(), s.get("stride", 4)
        want = (buf.shape[0], self.buf.shape[1], len(range(0, self.T, stride)), *self.buf.shape[3:])
        if buf.shape != want:
            raise ValueError(f"tip learner: a buffer of shape {buf.shape} at stride {stride} does not fit {want}")
        if buf.shape != self.buf.shape:
            self.buf, self.stride = np.empty_like(buf), stride
        self.buf[:] = buf
        self.count = s["count"]
        self.avg, self.n_avg = ([a.clone() for a in s["avg"]], s["n_avg"]) if "avg" in s else (None, 0)
        self.opt.load_state_dict(s["opt"])
        self.rng.bit_generator.state = json.loads(s["rng"])
