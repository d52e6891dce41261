"""Scheme 2 (Section 5, Fig. 14): an estimation network outputs the object's physical
parameters, expert preprocessing Psi turns them into the feedforward command, all trained by
feedback-error-learning with u_fb as the command error.

    u_ff = tau_known(desired) + sum_j p_hat_j Psi_j(desired)                        (eqn 11)

Cart: Psi_M, Psi_B, Psi_K = x_d'', x_d', x_d (the 1-DOF case of eqn 11; the paper's Fig. 16
estimates M alone). Arm: tau_known = tau_idm, the bare arm's analytic inverse dynamics (eqn
10, checked against mj_inverse by `manip verify`), and Psi either the verified analytic
eqns 12-17 or small expert networks learned jointly. Parameters not estimated are known:
their training range is a single value, used in tau_known.

``estimator`` replaces the paper's network by the rungs of a ladder measured the same way
(manip.estimators); the test phase measures recognition after switches (manip.recognition).
"""
from __future__ import annotations

import dataclasses
import json
import math
import time
from pathlib import Path

import numpy as np
import torch

from . import convergence, recognition, runs, sensors, twolink
from .dynamics import body_of
from .errors import InputError
from .estimators import ESTIMATORS, Consts, Epoch, Experts, Memory, Net, PlantIO, est_epoch, est_step
from .evidence import Evidence
from .fel import CAUSES, N_SOMATIC
from .loop import ArrayRecorder, BatchedPlants, Kind, load_rng_states, rng_states
from .loop import train as loop_train
from .networks import EstimationNetwork, HistoryNetwork, PsiExperts
from .payloads import Payload
# EXPERIMENTS too: like scheme1, this module names its experiments beside its train (cli, reproduce)
from .scheme2_config import (EXPERIMENTS, PARAMS, EstimationConfig, config_from_json, config_to_json,  # noqa: F401
                             known_and_psi, psi_features, psi_rms)
from .trajectory import POS, VEL, OUSpec, OUTrajectory

HISTORY_INIT_LOG_WEIGHT = math.log(1e-3)  # initial block weight of the history network: the prior rules at first




def reference_update(est: EstimationNetwork, experts: PsiExperts | None, x, psi, tau_known, u_fb, eta_est, eta_psi,
                     held=None, hold2=None):
    """The network's update by autograd: gradient descent on 1/2 |u_target - u_ff|^2 with the
    fixed target u_target = u_ff + u_fb (feedback-error-learning), i.e. d w = eta u_fb . d u_ff/d w.
    ``psi`` is the analytic Psi (N, P, ndof), or the Psi experts' features (N, F) when learned.
    With ``held``/``hold2`` the estimate used is held + beta (p_hat - held) (manip.estimators.est_step)."""
    p_hat = est(x)
    ps = experts(psi) if experts is not None else psi
    if held is not None:
        psi2 = (ps.detach() ** 2).sum(-1)
        p_hat = held + psi2 / (psi2 + hold2) * (p_hat - held)
    u_ff = tau_known + torch.einsum("np,npi->ni", p_hat, ps)
    loss = 0.5 * (((u_ff + u_fb).detach() - u_ff) ** 2).sum()
    params = [est.V1, est.c1, est.V2, est.c2] + ([experts.A1, experts.a1, experts.A2, experts.a2] if experts else [])
    grads = torch.autograd.grad(loss, params)
    with torch.no_grad():
        for i, (p, g) in enumerate(zip(params, grads)):
            p -= (eta_est if i < 4 else eta_psi) * g


# ---- the closed loop -----------------------------------------------------------------------
class Scheme2(BatchedPlants):
    """The closed loop of Fig. 14 for N seeds; holds every piece of state needed to resume."""

    def __init__(self, cfg: EstimationConfig, seed_seqs: list[np.random.SeedSequence], threads: int | None = None,
                 compiled: bool = True):
        n = len(seed_seqs)
        super().__init__(cfg.model, n, threads if threads is not None else cfg.threads, compiled)
        self.cfg = cfg
        streams = [s.spawn(4) for s in seed_seqs]  # per seed: trajectory, task (objects), init, sensor noise
        self.T = int(round(cfg.epoch / self.dt))
        self.T_hold = int(round(cfg.test_hold / self.dt))
        self.spec = OUSpec(cfg.traj_lam, cfg.traj_std, cfg.traj_center)
        self.traj = OUTrajectory(self.spec, self.dt, [np.random.default_rng(s[0]) for s in streams])
        self.task_rngs = [np.random.default_rng(s[1]) for s in streams]
        init = [np.random.default_rng(s[2]) for s in streams]
        self.noise_rngs = [np.random.default_rng(s[3]) for s in streams]
        self.noise_std = sensors.noise_std(cfg.sensor_noise, cfg.model)
        nd, est = cfg.ndof, cfg.est_index
        P = len(est)
        self.ranges = cfg.ranges()
        self.known = self.ranges.mean(axis=1)  # used only where a parameter is known
        self.start = self.known[est]  # every estimate starts in the middle of its range
        pscale = self.ranges[est, 1]
        self.est = EstimationNetwork(n, 16 * nd, cfg.hidden, (2 * pscale).tolist()).init_(init, start=self.start.tolist())
        F = 3 * nd
        self.experts = PsiExperts(n, P, F, cfg.psi_hidden if cfg.psi == "learned" else 1, nd).init_(init)
        self.arm = twolink.arm_params(self.plants[0].model) if cfg.model == "arm" else None
        rms = psi_rms(cfg, self.spec, self.known, self.arm)
        B = cfg.history_blocks if cfg.estimator == "history" else 0
        self.history = HistoryNetwork(n, B, P, self.start * rms).init_(HISTORY_INIT_LOG_WEIGHT)
        kp, kd = np.array(cfg.kp, float), np.array(cfg.kd, float)
        Q = P * P + P + 1
        self.mem = Memory(
            soma=np.zeros((n, (N_SOMATIC - 1) * cfg.somatic_stride + 1, nd, 4)), last=np.zeros((n, nd, 4)),
            est=np.tile(self.start, (n, 1)), phi=np.zeros((n, P, nd)), y=np.zeros((n, nd)),
            window=np.zeros((n, cfg.window_samples(self.dt) if cfg.estimator == "least-squares" else 1, Q)),
            total=np.zeros((n, Q)), blocks=np.zeros((n, B + cfg.history_horizon + 1 if B else 1, Q)))
        known = self.known.copy()
        known[est] = 0.0
        self.consts = Consts(
            estimator=ESTIMATORS[cfg.estimator], body=body_of(cfg.model, self.arm), dt=self.dt,
            top=self.est.top.numpy(), pscale=pscale, unit=1.0 / rms, prior=self.history.prior.numpy(),
            hold2=(cfg.hold * rms) ** 2,
            gamma=cfg.adapt_rate / rms**2, est_idx=np.array(est, dtype=np.int64), known=known, kp=kp, kd=kd,
            lam=kp / kd, kd_mean=float(kd.mean()), composite=cfg.composite_weight,
            scale=np.array(cfg.somatic_scale, dtype=float).reshape(nd, 4), center=np.array(cfg.traj_center, float),
            stride=cfg.somatic_stride, tap=max(1, int(round(cfg.history_tap / self.dt))), horizon=cfg.history_horizon,
            rates=np.array([cfg.eta_est, cfg.eta_psi, cfg.eta_hist]),
            flags=np.array([1, 1, int(cfg.psi == "learned"), int(cfg.normalize_samples), int(cfg.error_signal == "exact")],
                           dtype=np.int64))
        self.trace = np.zeros((n, self.T, 3 * nd + P))
        self.k_reset = 0
        self.test_traj: OUTrajectory | None = None
        self.test_noise_rngs: list | None = None
        self.net = Net(*(p.detach().numpy() for p in (self.est.V1, self.est.c1, self.est.V2, self.est.c2)))
        self.xp = Experts(*(p.detach().numpy() for p in (self.experts.A1, self.experts.a1, self.experts.A2,
                                                          self.experts.a2)))
        self.ev = Evidence(*(t.detach().numpy() for t in (self.history.theta, self.history.log_prec, self.history.grad,
                                                            self.history.msq)))

    def draw_training_payloads(self) -> np.ndarray:
        """(N, 3): one of cfg.objects per seed, or M, B, K uniform in their ranges."""
        if self.cfg.objects:
            return np.array([self.cfg.objects[r.integers(len(self.cfg.objects))].params for r in self.task_rngs])
        lo, hi = self.ranges[:, 0], self.ranges[:, 1]
        return np.array([lo + (hi - lo) * r.random(3) for r in self.task_rngs])

    def reset_memory(self) -> None:
        """Empty every buffer and restart each estimate in the middle of its range (after a reset)."""
        for name, a in self.mem._asdict().items():
            a[:] = self.start if name == "est" else 0.0
        self.k_reset = self.step_count

    def start_test_pass(self, seed: int) -> None:
        """Start a pass of the test phase: a fresh stream of desired trajectory and sensor noise
        per seed (the same for every pass), plant at the trajectory's start, buffers empty."""
        key = lambda i, s: np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(i, s)))  # noqa: E731
        self.test_traj = OUTrajectory(self.spec, self.dt, [key(i, 2) for i in range(self.n)])
        self.test_noise_rngs = [key(i, 4) for i in range(self.n)]
        self.reset(*self.test_traj.position_velocity())
        self.reset_memory()

    def run_epoch(self, payloads: np.ndarray, xd: np.ndarray, learn: bool, use_ff: bool = True,
                  noise_rngs: list | None = None) -> None:
        """Hold payloads (N, 3) for desired trajectory xd (N, T, ndof, 3); sensor noise from
        ``noise_rngs`` (default: the learning phase's)."""
        cfg, n, T = self.cfg, self.n, xd.shape[1]
        self.set_payloads(payloads)
        tau_known, psi = known_and_psi(cfg.model, xd, self.known, cfg.est_index, self.arm)
        feat = psi_features(xd, self.consts.scale, self.consts.center) if cfg.psi == "learned" else np.zeros((n, T, 1))
        noise = (sensors.draw(noise_rngs or self.noise_rngs, T, cfg.ndof, self.noise_std) if any(self.noise_std)
                 else np.zeros(xd.shape))
        ep = Epoch(xd, psi, tau_known, feat, noise, np.ascontiguousarray(payloads[:, cfg.est_index]))
        if self.step_count == 0:
            self.reset(xd[:, 0, :, POS], xd[:, 0, :, VEL])
        self.consts.flags[0], self.consts.flags[1] = int(learn), int(use_ff)
        if self.trace.shape[1] != T:
            self.trace = np.zeros((n, T, self.trace.shape[2]))
        self.trace.fill(np.nan)
        k_reset = self.k_reset

        def args_of(g, p):
            return (Epoch(*(a[g] for a in ep)), PlantIO(p.qpos, p.qvel, p.qacc, p.ctrl),
                    Memory(*(a[g] for a in self.mem)), Net(*(a[g] for a in self.net)),
                    Experts(*(a[g] for a in self.xp)), Evidence(*(a[g] for a in self.ev)), self.consts,
                    self.status[g], self.trace[g])
        self.run(lambda *a: est_epoch(*a[:4], k_reset, *a[4:]), lambda j, k, *a: est_step(j, k, k_reset, *a),
                 args_of, T)
        self.epochs_done += 1

    def p_hat(self) -> np.ndarray:
        """Estimates used in the command (N, T, P) in the epoch just run."""
        return self.trace[:, :, 3 * self.cfg.ndof:]

    def tracking_sq_error(self, xd: np.ndarray) -> np.ndarray:
        """Sum over the epoch and dofs of (x_d - x)^2, per seed (N,)."""
        nd = self.cfg.ndof
        return ((xd[..., POS] - self.trace[:, :, 2 * nd: 3 * nd]) ** 2).sum(axis=(1, 2))

    def state_dict(self) -> dict:
        s = {**super().state_dict(), "est": self.est.state_dict(), "experts": self.experts.state_dict(),
             "history": self.history.state_dict(),
             "memory": {k: torch.from_numpy(v.copy()) for k, v in self.mem._asdict().items()},
             "k_reset": self.k_reset, "traj_state": torch.from_numpy(self.traj.state.copy()),
             "rngs": rng_states((*self.traj.rngs, *self.task_rngs, *self.noise_rngs))}
        if self.test_traj is not None:
            s["test_traj_state"] = torch.from_numpy(self.test_traj.state.copy())
            s["test_rngs"] = rng_states((*self.test_traj.rngs, *self.test_noise_rngs))
        return s

    def load_state_dict(self, s: dict) -> None:
        super().load_state_dict(s)
        self.est.load_state_dict(s["est"])  # copies into the same memory: the kernel's views stay valid
        self.experts.load_state_dict(s["experts"])
        self.history.load_state_dict(s["history"])
        for k, v in self.mem._asdict().items():
            v[:] = s["memory"][k].numpy()
        self.k_reset = s["k_reset"]
        self.traj.state[:] = s["traj_state"].numpy()
        load_rng_states((*self.traj.rngs, *self.task_rngs, *self.noise_rngs), s["rngs"])
        if "test_traj_state" in s:
            self.test_traj = OUTrajectory(self.spec, self.dt, [np.random.default_rng(0) for _ in range(self.n)])
            self.test_noise_rngs = [np.random.default_rng(0) for _ in range(self.n)]
            self.test_traj.state[:] = s["test_traj_state"].numpy()
            load_rng_states((*self.test_traj.rngs, *self.test_noise_rngs), s["test_rngs"])


# ---- the test phase: holds -----------------------------------------------------------------
def test_schedule(cfg: EstimationConfig) -> np.ndarray:
    """Object index of every hold of a test pass, the warm-up hold first (manip.recognition)."""
    return recognition.hold_sequence(len(cfg.test_objects), cfg.test_holds, cfg.seed)


def n_test_epochs(cfg: EstimationConfig) -> int:
    """Two passes over the holds: with the estimate's feedforward, then with feedback alone."""
    return 2 * len(test_schedule(cfg))


class Recorder2(ArrayRecorder):
    """Learning metrics, the last seconds of learning, and the test holds (checkpointed)."""

    def __init__(self, cfg: EstimationConfig, n: int, T: int, T_hold: int, n_learn: int):
        P, nd = len(cfg.estimate), cfg.ndof
        self.cfg, self.T, self.T_hold, self.n_learn = cfg, T, T_hold, n_learn
        self.seq = test_schedule(cfg)
        H = len(self.seq) - 1
        self.per_window = max(1, int(round(cfg.metric_every / cfg.epoch)))
        W = -(-n_learn // self.per_window)
        self.n_trace = min(n_learn, max(1, int(round(cfg.trace_seconds / cfg.epoch))))
        C = 3 * nd + P
        dt = cfg.test_hold / T_hold
        G = recognition.error_curve(np.zeros((T_hold, 1)), dt).shape[0]
        self.a = {
            "window_end_s": np.full(W, np.nan), "ufb_ms": np.full((W, n), np.nan),
            "est_rel_err": np.full((W, n, P), np.nan), "acc_ufb": np.zeros(n), "acc_err": np.zeros((n, P)),
            "acc_n": np.zeros(1),
            "learn_trace": np.full((self.n_trace * T, C), np.nan),
            "learn_desired": np.full((self.n_trace * T, nd, 3), np.nan), "learn_true": np.full((self.n_trace, 3), np.nan),
            "hold_err": np.full((n, H, len(recognition.PROBES) + 1, P), np.nan), "hold_rec": np.full((n, H), np.nan),
            "hold_curve": np.full((n, H, G, P), np.nan), "hold_est": np.full((n, H, P), np.nan),
            "hold_sq_learned": np.full((n, H), np.nan), "hold_sq_fb": np.full((n, H), np.nan),
            "test_trace": np.full((H + 1, T_hold, C), np.nan), "test_desired": np.full((H + 1, T_hold, nd, 3), np.nan),
            "test_fb_trace": np.full((H + 1, T_hold, C), np.nan),  # the feedback-only pass (side-by-side video)
        }

    def learning_epoch(self, e: int, sim: Scheme2, payloads: np.ndarray, xd: np.ndarray) -> None:
        a, cfg, T = self.a, self.cfg, self.T
        half = sim.p_hat()[:, T // 2:].mean(axis=1)  # (N, P): mean estimate over the epoch's second half
        true = payloads[:, cfg.est_index]
        a["acc_ufb"] += (sim.trace[:, :, cfg.ndof:2 * cfg.ndof] ** 2).mean(axis=(1, 2))
        with np.errstate(divide="ignore", invalid="ignore"):
            a["acc_err"] += np.abs(half - true) / true
        a["acc_n"] += 1
        if (e + 1) % self.per_window == 0 or e + 1 == self.n_learn:
            w = e // self.per_window
            a["window_end_s"][w] = (e + 1) * cfg.epoch
            a["ufb_ms"][w], a["est_rel_err"][w] = a["acc_ufb"] / a["acc_n"], a["acc_err"] / a["acc_n"]
            for k in ("acc_ufb", "acc_err", "acc_n"):
                a[k][...] = 0
        te = e - (self.n_learn - self.n_trace)
        if te >= 0:
            span = slice(te * T, (te + 1) * T)
            a["learn_trace"][span], a["learn_desired"][span], a["learn_true"][te] = sim.trace[0], xd[0], payloads[0]

    def test_hold(self, h: int, fb_only: bool, sim: Scheme2, payloads: np.ndarray, xd: np.ndarray) -> None:
        """Hold h of a test pass (0: the warm-up, not measured)."""
        a = self.a
        if fb_only:
            a["test_fb_trace"][h] = sim.trace[0]
        else:
            a["test_trace"][h], a["test_desired"][h] = sim.trace[0], xd[0]
        if h == 0:
            return
        i = h - 1
        if fb_only:
            a["hold_sq_fb"][:, i] = sim.tracking_sq_error(xd)
            return
        dt = self.cfg.test_hold / self.T_hold
        rel = recognition.relative_error(sim.p_hat(), payloads[:, self.cfg.est_index])  # (N, T, P)
        a["hold_err"][:, i] = rel[:, recognition.probe_indices(self.T_hold, dt)]
        a["hold_rec"][:, i] = recognition.recognition_time(rel, dt)
        a["hold_curve"][:, i] = recognition.error_curve(rel, dt)
        a["hold_est"][:, i] = sim.p_hat()[:, self.T_hold // 2:].mean(axis=1)
        a["hold_sq_learned"][:, i] = sim.tracking_sq_error(xd)

    def save(self, out: Path, traces: bool = True) -> None:
        """metrics.npz (when there was learning), recognition.npz, and with ``traces`` the trace files."""
        a, cfg = self.a, self.cfg
        if self.n_learn:
            runs.write_npz(out / "metrics.npz", **{k: a[k] for k in ("window_end_s", "ufb_ms", "est_rel_err")},
                           estimate=np.array(list(cfg.estimate)))
        true = np.array([o.params for o in cfg.test_objects])
        runs.write_npz(out / "recognition.npz", **{k: a[k] for k in ("hold_err", "hold_rec", "hold_curve")},
                       hold_object=self.seq[1:], probes=np.array(recognition.PROBES), curve_dt=recognition.CURVE_DT,
                       true=true, estimate=np.array(list(cfg.estimate)),
                       in_range=np.array([_in_range(o, cfg.ranges()) for o in cfg.test_objects]))
        if not traces:
            return
        if self.n_learn:
            runs.write_npz(out / "trace_learn.npz", trace=a["learn_trace"], desired=a["learn_desired"],
                           true=a["learn_true"], dt=np.array(cfg.epoch / self.T))
        runs.write_npz(out / "trace_test.npz", trace=a["test_trace"], desired=a["test_desired"],
                       trace_fb=a["test_fb_trace"], dt=np.array(cfg.test_hold / self.T_hold), true=true, hold_object=self.seq)


def _in_range(o: Payload, ranges: np.ndarray) -> bool:
    return bool(all(lo <= v <= hi for v, (lo, hi) in zip(o.params, ranges)))


def psi_fit(sim: Scheme2, n_steps: int = 2000) -> list[dict]:
    """Learned Psi experts against the analytic Psi on a fresh desired trajectory: per seed and
    parameter the best scale c (Psi ~ c Psi_hat, least squares) and the relative residual
    |c Psi_hat - Psi| / |Psi|, and the relative residual of the best linear combination of all
    the experts, mix_residual (the feedforward sum_j p_hat_j Psi_hat_j alone cannot tell
    Psi_hat from an invertible mix A Psi_hat with p_hat A^-1)."""
    cfg = sim.cfg
    seqs = [np.random.SeedSequence(cfg.seed, spawn_key=(i, 3)) for i in range(sim.n)]
    xd = OUTrajectory(sim.spec, sim.dt, [np.random.default_rng(s) for s in seqs]).sample(n_steps)
    _, psi = known_and_psi(cfg.model, xd, sim.known, cfg.est_index, sim.arm)  # (N, T, P, nd)
    f = torch.from_numpy(psi_features(xd, sim.consts.scale, sim.consts.center)).transpose(0, 1)  # (T, N, F)
    with torch.no_grad():
        learned = sim.experts(f).numpy().transpose(1, 0, 2, 3)  # (N, T, P, nd)
    out = []
    for m in range(sim.n):
        row = {}
        mix = learned[m].transpose(0, 2, 1).reshape(-1, len(cfg.estimate))  # (T nd, P): every expert, rows (t, d)
        for p, name in enumerate(cfg.estimate):
            a, b = learned[m, :, p].ravel(), psi[m, :, p].ravel()
            c = float(a @ b / (a @ a)) if a @ a > 0 else float("nan")
            fit = mix @ np.linalg.lstsq(mix, b, rcond=None)[0]
            row[name] = {"scale": c, "rel_residual": float(np.linalg.norm(c * a - b) / np.linalg.norm(b)),
                         "mix_residual": float(np.linalg.norm(fit - b) / np.linalg.norm(b))}
        out.append(row)
    return out


def _num(x) -> float | None:
    return float(x) if np.isfinite(x) else None


def feedback_alone_ms(cfg: EstimationConfig) -> np.ndarray:
    """Mean square of u_fb [N^2 or (N m)^2, mean over joints] per seed with feedback alone on
    the payloads, trajectories and sensor noise of the first epochs of each seed's learning
    phase: the reference of manip.convergence, which no learning rule affects."""
    sim = Scheme2(cfg, runs.seed_sequences(cfg.seed, cfg.seeds)[0])
    n, nd = convergence.reference_epochs(cfg), cfg.ndof
    acc = np.zeros(sim.n)
    for _ in range(n):
        payloads = sim.draw_training_payloads()
        sim.run_epoch(payloads, sim.traj.sample(sim.T), learn=False, use_ff=False)
        acc += (sim.trace[:, :, nd:2 * nd] ** 2).mean(axis=(1, 2))
    return acc / n


def summarise(cfg: EstimationConfig, sim: Scheme2, rec: Recorder2, wall: float, status: str, sim_seconds: float) -> dict:
    """summary.json: per seed and test object the mean estimate over the second halves of its
    holds, error_vs_time and recognition_time (medians over its holds), tracking RMSE."""
    a = rec.a
    ranges = cfg.ranges()
    trained = {o.params for o in cfg.objects}
    fits = psi_fit(sim) if cfg.psi == "learned" else None
    done = status == "complete"
    labels = [f"{t:g}" for t in recognition.PROBES] + ["end"]
    ref = feedback_alone_ms(cfg) if done and rec.n_learn else None
    ttc = convergence.time_to_criterion(a["window_end_s"], a["ufb_ms"], ref) if ref is not None else None
    per_seed = []
    for m in range(sim.n):
        alive, step, cause = sim.status[m]
        row = {"seed": m, "status": "ok" if alive else "diverged"}
        if ref is not None:  # Section 6.2
            row["ufb_ms_feedback_alone"], row["time_to_criterion"] = float(ref[m]), ttc[m] if alive else None
        if not alive:
            row["diverged_at_step"], row["diverged_cause"] = int(step), CAUSES.get(int(cause), "MuJoCo warning")
        tests = []
        for i, o in enumerate(cfg.test_objects if done else ()):
            hs = np.flatnonzero(rec.seq[1:] == i)
            est = {p: _num(a["hold_est"][m, hs, j].mean()) for j, p in enumerate(cfg.estimate)}
            n = len(hs) * rec.T_hold * cfg.ndof
            err = np.median(a["hold_err"][m, hs], axis=0)  # (probes + 1, P)
            t = {"object": o.name, "trained": o.params in trained, "in_range": _in_range(o, ranges),
                 "true": o.as_dict(), "estimated": est,
                 "rel_err": {p: abs(v - getattr(o, p)) / getattr(o, p) if getattr(o, p) and v is not None else None
                             for p, v in est.items()},
                 "error_vs_time": {lab: {p: _num(err[r, j]) for j, p in enumerate(cfg.estimate)}
                                   for r, lab in enumerate(labels)},
                 "recognition_time": recognition.median_time(a["hold_rec"][m, hs]) if alive else None,
                 "rmse_learned": _num(np.sqrt(a["hold_sq_learned"][m, hs].sum() / n)),
                 "rmse_feedback_only": _num(np.sqrt(a["hold_sq_fb"][m, hs].sum() / n))}
            if fits is not None:
                t["estimated_rescaled"] = {p: v / fits[m][p]["scale"] if v is not None else None for p, v in est.items()}
            tests.append(t)
        row["test"] = tests
        if fits is not None:
            row["psi_fit"] = fits[m]
        per_seed.append(row)
    return {"experiment": cfg.experiment, "status": status, "model": cfg.model, "estimate": cfg.estimate,
            "psi": cfg.psi, "estimator": cfg.estimator, "error_signal": cfg.error_signal, "sensor_noise": cfg.sensor_noise,
            "noise_std": list(sim.noise_std), "root_seed": cfg.seed, "seeds": list(range(sim.n)),
            "sim_seconds": sim_seconds, "test_hold": cfg.test_hold, "test_holds": cfg.test_holds,
            "wall_seconds": wall, "train_ranges": {p: list(r) for p, r in zip(PARAMS, ranges)},
            "objects": {o.name: o.as_dict() for o in cfg.test_objects}, "per_seed": per_seed}




def _n_learn(cfg: EstimationConfig) -> int:
    return int(round(cfg.sim_seconds / cfg.epoch)) if cfg.learns else 0


def _build(cfg: EstimationConfig):
    sim = Scheme2(cfg, runs.seed_sequences(cfg.seed, cfg.seeds)[0])
    n_learn = _n_learn(cfg)
    return sim, Recorder2(cfg, sim.n, sim.T, sim.T_hold, n_learn), n_learn, n_test_epochs(cfg)


def _epoch_seconds(cfg: EstimationConfig, e: int, n_learn: int) -> float:
    return cfg.epoch if e < n_learn else cfg.test_hold


def _epoch(cfg: EstimationConfig, sim: Scheme2, rec: Recorder2, e: int, n_learn: int) -> str:
    if e < n_learn:
        payloads, xd = sim.draw_training_payloads(), sim.traj.sample(sim.T)
        sim.consts.rates[:] = np.array([cfg.eta_est, cfg.eta_psi, cfg.eta_hist]) * cfg.eta_final ** (e / n_learn)
        sim.run_epoch(payloads, xd, learn=True)
        rec.learning_epoch(e, sim, payloads, xd)
        if e % 10:
            return ""
        with np.errstate(divide="ignore", invalid="ignore"):
            err = np.nanmedian(np.abs(sim.p_hat()[:, sim.T // 2:].mean(1) - payloads[:, cfg.est_index]) /
                               payloads[:, cfg.est_index])
        return f"learn u_fb^2 {np.nanmedian((sim.trace[:, :, cfg.ndof:2 * cfg.ndof] ** 2).mean((1, 2))):.3g} " \
               f"|p_hat-p|/p {err:.3f}"
    fb_only, h = divmod(e - n_learn, len(rec.seq))
    if h == 0:
        sim.start_test_pass(cfg.seed)
    obj = cfg.test_objects[rec.seq[h]]
    payloads = np.tile(obj.params, (sim.n, 1))
    xd = sim.test_traj.sample(sim.T_hold)
    sim.run_epoch(payloads, xd, learn=False, use_ff=not fb_only, noise_rngs=sim.test_noise_rngs)
    rec.test_hold(h, bool(fb_only), sim, payloads, xd)
    return f"test {obj.name}{' feedback only' if fb_only else ''}"


def _figures(out: Path):
    from . import figures

    return figures.scheme2_figures(out)


KIND = Kind(config_to_json, config_from_json, _build, _epoch, summarise, _figures, _epoch_seconds)


def train(cfg: EstimationConfig | None = None, out: Path | None = None, resume: Path | None = None,
          stop_after_epochs: int | None = None, quiet: bool = False) -> Path:
    """Run (or resume) a scheme-2 experiment into a run folder (manip.loop.train)."""
    return loop_train(KIND, cfg, out, resume, stop_after_epochs, quiet)


def evaluate(run: Path, objects: tuple[Payload, ...], set_name: str = "custom", out: Path | None = None,
             quiet: bool = False) -> Path:
    """The frozen test phase of a trained scheme-2 run on other objects: holds cycling through
    ``objects`` (and the run's own test objects when fewer than two are given, so that every
    hold is entered from another object). Writes a folder with the fields of `train`'s summary."""
    run = Path(run)
    ckpt = runs.load_checkpoint(run / "checkpoint.pt")
    trained = runs.read_summary(run)
    if trained.get("status") != "complete":
        raise InputError(f"{run}: the run is not complete (status {trained.get('status')}); resume it first")
    base = config_from_json(json.loads(ckpt["config"]))
    objs = tuple(objects)
    if len(objs) < 2:
        objs += tuple(o for o in base.test_objects if o.name not in {x.name for x in objs})
    cfg = dataclasses.replace(base, test_objects=objs).resolved()  # checks the objects against what is known
    out = runs.check_new_run_dir(Path(out) if out else run / f"eval-{set_name}")
    sim = Scheme2(cfg, runs.seed_sequences(cfg.seed, cfg.seeds)[0])
    sim.load_state_dict(ckpt["sim"])
    rec = Recorder2(cfg, sim.n, sim.T, sim.T_hold, 0)
    n_test = n_test_epochs(cfg)
    t0 = time.perf_counter()
    with runs.lock(run), runs.staged_dir(out) as tmp, runs.progress(n_test * cfg.test_hold, 0, f"eval {set_name}", quiet) as bar:
        for e in range(n_test):
            _epoch(cfg, sim, rec, e, 0)
            bar.update(cfg.test_hold)
        summary = summarise(cfg, sim, rec, time.perf_counter() - t0, "complete", trained["sim_seconds"])
        summary.update({"evaluated_on": set_name, "trained_run": runs.relative(run, out)})
        runs.write_json(tmp / "config.json", {"command": "eval", "trained_run": runs.relative(run, out), "set": set_name,
                                              **config_to_json(cfg), **runs.metadata()})
        runs.write_json(tmp / "summary.json", summary)
        rec.save(tmp)
        _figures(tmp)
    return out

