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
(manip.estimators.rungs, manip.kernels.step); the test phase measures recognition after switches
(manip.scheme2.record, manip.estimators.recognition). This module holds the closed loop.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import torch

from ..errors import InputError
from ..estimators import weakform
from ..estimators.evidence import Evidence
from ..estimators.rungs import ESTIMATORS
from ..integrated.look import Look, VisualPrior, image, uniform_variance
from ..kernels import output_error_rung
from ..kernels.state import Consts, Epoch, Experts, Memory, Net, StepState, new_carry, new_scratch
from ..kernels.step import run_samples
from ..learned_psi.experts import KinematicExperts, PsiExperts, skip_init
from ..learned_psi.kinematic import Kinematics
from ..learned_psi.tip_learning import TipLearner
from ..paper import N_SOMATIC
from ..physics import sensors, twolink
from ..physics.dynamics import body_of, inertial_rows
from ..physics.feedforward import known_and_psi, psi_features
from ..physics.measure import COMMAND, MEAS_A, MEAS_Q, MEAS_V, RING_FIELDS, ring_slots, sensing_of
from ..physics.payloads import RIGID_PARAMS, class_set, draw_shapes
from ..physics.stepping import PlantIO
from ..physics.trajectory import POS, VEL, OUSpec, OUTrajectory
from ..runs.loop import BatchedPlants, load_rng_states, rng_states
from .config import EstimationConfig, psi_rms
from .networks import EstimationNetwork, HistoryNetwork

HISTORY_INIT_LOG_WEIGHT = math.log(1e-3)  # initial block weight of the history network: the prior rules at first
WEAK_INIT_LOG_WEIGHT = math.log(1e-6)     # the same on the weak-form evidence, whose statistics are larger
OE_INIT_LOG_WEIGHT = 0.0                  # on the output-error evidence: the Fisher information itself
LOG_HEAD = 64  # samples of the epoch before at the front of a structured run's log (a detected segment's start
               # lies at most 32 behind its detection: manip.kernels.output_error_rung.RING)
SIGMA_FLOOR = 1e-9  # [rad or m] the q error the switch detector assumes of exact sensing (the weak form's rounding)




def reference_update(est: EstimationNetwork, experts: PsiExperts | None, x, psi, tau_known, u_fb, eta_est, eta_psi,
                     held=None, hold2=None):
    """The network's update by autograd: gradient descent on 1/2 |u_target - u_ff|^2 with the
    fixed target u_target = u_ff + u_fb (feedback-error-learning), i.e. d w = eta u_fb . d u_ff/d w.
    ``psi`` is the analytic Psi (N, P, ndof), or the Psi experts' features (N, F) when learned.
    With ``held``/``hold2`` the estimate used is held + beta (p_hat - held) (manip.kernels.step.network_estimate)."""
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
        self.noise_rngs = [np.random.default_rng(s[3]) for s in streams]
        self.sensor = sensors.parse(cfg.sensor_noise, cfg.model)
        self.noise_std = self.sensor.std
        self.ranges = cfg.ranges()
        self.lin_ranges = cfg.linear_ranges()  # (P, 2) of the estimated linear parameters
        # the known parameters' values (the middle of their ranges; a rigid payload's are all estimated)
        self.known = np.zeros(len(RIGID_PARAMS)) if cfg.rigid else self.ranges.mean(axis=1)
        self.start = self.lin_ranges.mean(axis=1)  # every estimate starts in the middle of its range
        self.arm = controller_arm(cfg, self.plants[0].model)
        self.weak_on = cfg.weak_evidence
        rms = psi_rms(cfg, self.spec, self.known, self.arm)
        self._build_learners([np.random.default_rng(s[2]) for s in streams], rms, seed_seqs)
        self.mem, self.seg = self._buffers()
        self.consts = self._consts(rms)
        self._build_look(seed_seqs)
        self.oe_rungs = {g.start: output_error_rung.Rung(
            model=cfg.model, n=g.stop - g.start, nd=cfg.ndof, sigma=self.sensor.q_error_std,
            ranges=self.lin_ranges, estimate=cfg.params) for g in self.groups} \
            if cfg.output_error else {}  # per group of seeds, the output-error estimator
        self.oe_items = np.zeros((n, weakform.N_ITEMS, self.mem.total.shape[1]))  # the history layer's on it
        self.trace = np.zeros((n, self.T, 3 * cfg.ndof + len(cfg.est_index)))
        self.k_reset = 0
        self.test_traj: OUTrajectory | None = None
        self.test_noise_rngs: list | None = None
        self.log = np.zeros((n, 1, cfg.ndof, 4))  # structured Psi: the measured samples of the epoch just run,
        self.age = np.zeros((n, 1), dtype=np.int64)  # and their segment's age, after LOG_HEAD of the one before
        self.n_calibration = 0  # epochs of the calibration object after learning (manip.scheme2.training sets it)

    def _build_learners(self, init: list[np.random.Generator], rms: np.ndarray, seed_seqs) -> None:
        """The networks the rung learns with, and only those (est, experts, kinematics, history,
        tip_learner; None where unused), and the arrays the kernel reads of them (net, xp, kin,
        ev; empty placeholders where unused). Each seed's ``init`` stream draws the initial
        weights in a fixed order (estimation network, Psi experts, tip network); a network a run
        does not build has its draws skipped where a later one draws (networks.skip_init), so
        every run starts from the weights it always started from."""
        cfg, n, nd = self.cfg, self.n, self.cfg.ndof
        P = len(cfg.est_index)
        psi_nets = cfg.psi != "analytic"
        self.est = None
        if cfg.estimator in ("network", "supervised"):
            top = (2 * self.ranges[cfg.est_index, 1]).tolist()
            self.est = EstimationNetwork(n, 16 * nd, cfg.hidden, top).init_(init, start=self.start.tolist())
        elif psi_nets:
            skip_init(init, EstimationNetwork.shapes(16 * nd, cfg.hidden, P))
        self.experts = PsiExperts(n, P, 3 * nd, cfg.psi_hidden, nd).init_(init) if cfg.psi == "learned" else None
        self.kinematics = None
        if cfg.psi == "structured":
            skip_init(init, PsiExperts.shapes(P, 3 * nd, 1, nd))
            self.kinematics = KinematicExperts(n, cfg.psi_hidden, cfg.traj_center, cfg.traj_std,
                                               cfg.psi_activation == "sin").init_(init)
        B = (weakform.N_ITEMS if self.weak_on else cfg.history_blocks) if cfg.estimator == "history" else 0
        log_weight = OE_INIT_LOG_WEIGHT if cfg.history_evidence == "output-error" else \
            WEAK_INIT_LOG_WEIGHT if self.weak_on else HISTORY_INIT_LOG_WEIGHT
        self.history = HistoryNetwork(n, B, P, self.start * rms).init_(log_weight) if B else None
        self.net = net_arrays(self.est, n, P)
        self.xp = expert_arrays(self.experts, n, P, nd)
        self.kin = kinematics_arrays(self.kinematics, n, nd)
        self.ev = evidence_arrays(self.history, n, P)
        self.tip_learner = TipLearner(self.kinematics, self.arm, cfg.eta_psi, n, self.T, nd, seed_seqs,
                                      dt=0.0 if self.sensor.exact else self.dt) if self.kinematics is not None else None

    def _buffers(self) -> tuple[Memory, weakform.Segment]:
        """The buffers carried from sample to sample (manip.kernels.state.Memory) and the weak-form
        segment (manip.estimators.weakform), each sized for what the rung stores."""
        cfg, n, nd = self.cfg, self.n, self.cfg.ndof
        P, B = len(cfg.est_index), self.ev.theta.shape[1]
        Q = P * P + P + 1
        delay = int(round(cfg.sensor_delay / self.dt))
        mem = Memory(
            soma=np.zeros((n, (N_SOMATIC - 1) * cfg.somatic_stride + 1, nd, 4)),
            ring=np.zeros((n, ring_slots(delay), nd, RING_FIELDS)),
            est=np.tile(self.start, (n, 1)), phi=np.zeros((n, P, nd)), y=np.zeros((n, nd)),
            window=np.zeros((n, cfg.window_samples(self.dt) if cfg.estimator == "least-squares" else 1, Q)),
            total=np.zeros((n, Q)),
            blocks=np.zeros((n, B + cfg.history_horizon + 1 if B and not self.weak_on else 1, Q)))
        return mem, weakform.segment_arrays(n, nd, P, self._tap() if self.weak_on else 1, self.start,
                                            inertial_rows(cfg.rigid), weak_functions(cfg))

    def _tap(self) -> int:
        """Samples per history block (and per weak-form block)."""
        return max(1, int(round(self.cfg.history_tap / self.dt)))

    def _consts(self, rms: np.ndarray) -> Consts:
        """The run's settings as the compiled step reads them (manip.kernels.state.Consts)."""
        cfg, nd, est = self.cfg, self.cfg.ndof, self.cfg.est_index
        kp, kd = np.array(cfg.kp, float), np.array(cfg.kd, float)
        known = self.known.copy()
        known[est] = 0.0
        tap, delay = self._tap(), int(round(cfg.sensor_delay / self.dt))
        return Consts(
            estimator=ESTIMATORS[cfg.estimator], body=body_of(cfg.model, self.arm), dt=self.dt,
            top=2 * self.lin_ranges[:, 1], bottom=2 * np.minimum(self.lin_ranges[:, 0], 0.0),
            pscale=np.ascontiguousarray(self.lin_ranges[:, 1]), unit=1.0 / rms, prior=self.start * rms,
            hold2=(cfg.hold * rms) ** 2,
            gamma=cfg.adapt_rate / rms**2, est_idx=np.array(est, dtype=np.int64), known=known, kp=kp, kd=kd,
            lam=kp / kd, kd_mean=float(kd.mean()), composite=cfg.composite_weight,
            scale=np.array(cfg.somatic_scale, dtype=float).reshape(nd, 4), center=np.array(cfg.traj_center, float),
            stride=cfg.somatic_stride, tap=tap, horizon=cfg.history_horizon,
            eta_est=cfg.eta_est, eta_psi=cfg.eta_psi, eta_hist=cfg.eta_hist, learn=True, use_ff=True,
            learned_psi=cfg.psi == "learned", kinematic=cfg.psi == "structured", normalize=cfg.normalize_samples,
            exact_error=cfg.error_signal == "exact",
            oe_items=cfg.estimator == "history" and cfg.history_evidence == "output-error",
            rigid=cfg.rigid, n_inertial=inertial_rows(cfg.rigid), sensing=sensing_of(self.sensor, self.dt, delay),
            weak=weakform.weak_form(max(self.sensor.q_error_std, SIGMA_FLOOR), tap, self.dt, weak_functions(cfg),
                                    cfg.psi_model_error if cfg.psi == "structured" else 0.0,
                                    whiten=weak_whitened(cfg)),
            weak_on=self.weak_on,
            cue_on=cfg.cue == "on", prior_only=cfg.evidence == "off",
            prior_var=uniform_variance(self.lin_ranges), range_prior=cfg.history_prior == "range")

    def _build_look(self, seed_seqs) -> None:
        """Section 7: the object classes, what each seed saw last, and the visual prior
        (manip.integrated.look; None with cue=off). The look in force is empty until a cue is seen."""
        cfg, n, P = self.cfg, self.n, len(self.cfg.est_index)
        self.classes = class_set(cfg.classes) if cfg.classes else ()
        self.prev_class = np.full(n, -1)  # the class of each seed's last learning hold
        self.last_cue = np.full(n, -1)    # the cue shown in the last epoch (-1: none since the reset)
        self.look = Look(np.zeros((n, P)), np.ones((n, P)), np.zeros(n, dtype=np.int64))
        self.visual = VisualPrior(n, cfg.modules, self.ranges[cfg.est_index],
                                  [np.random.default_rng(s.spawn(1)[0])
                                   for s in seed_seqs]) if cfg.cue == "on" else None

    def draw_training_payloads(self) -> np.ndarray:
        """(N, 3): per seed a class other than its last one (self.prev_class) and M, B, K uniform in
        its box (cfg.classes); or one of cfg.objects; or M, B, K uniform in their ranges. A rigid
        payload's rows are (N, 6), its shape drawn in the shape's ranges (payloads.draw_shapes)."""
        if self.classes:
            out = np.empty((self.n, 3))
            for m, r in enumerate(self.task_rngs):
                k = int(r.integers(len(self.classes) - 1))
                k += k >= self.prev_class[m] >= 0  # any class but the last
                self.prev_class[m] = k
                out[m] = np.asarray(self.classes[k][1]) * (1.0 + self.cfg.class_box * (2.0 * r.random(3) - 1.0))
            return out
        if self.cfg.objects:
            return np.array([self.cfg.payload_row(self.cfg.objects[r.integers(len(self.cfg.objects))])
                             for r in self.task_rngs])
        lo, hi = self.ranges[:, 0], self.ranges[:, 1]
        mbk = np.array([lo + (hi - lo) * r.random(3) for r in self.task_rngs])
        if not self.cfg.rigid:
            return mbk
        return np.array([[*p, *draw_shapes(r, p[0])[0]] for p, r in zip(mbk, self.task_rngs)])  # (N, 6) with shape

    def reset_memory(self) -> None:
        """Empty every buffer and restart each estimate in the middle of its range (after a reset)."""
        for name, a in self.mem._asdict().items():
            a[:] = self.start if name == "est" else 0.0
        weakform.clear(self.seg, self.start)
        for rung in self.oe_rungs.values():
            rung.clear()
        self.oe_items[:] = 0.0
        self.look.on[:] = 0
        self.last_cue[:] = -1
        self.k_reset = self.step_count

    def start_test_pass(self, seed: int) -> None:
        """Start a pass of the test phase: a fresh stream of desired trajectory and sensor noise
        per seed (the same for every pass), plant at the trajectory's start, buffers empty."""
        key = lambda i, s: np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(i, s)))  # noqa: E731
        self.test_traj = OUTrajectory(self.spec, self.dt, [key(i, 2) for i in range(self.n)])
        self.test_noise_rngs = [key(i, 4) for i in range(self.n)]
        self.reset(*self.test_traj.position_velocity())
        self.reset_memory()

    def class_cues(self) -> np.ndarray:
        """(N,) the cue of each seed's last drawn class (draw_training_payloads)."""
        return np.array([self.classes[k][2] for k in self.prev_class])

    def see(self, cues: np.ndarray) -> None:
        """The cues (N,) seen from this epoch's first sample on, at the position of this epoch:
        where a seed's cue changed, the visual prior of what it shows is put in force and its
        weak-form segment restarts at the epoch's first sample (a change of look announces a
        switch); without the visual prior (cue=off) nothing changes."""
        changed = cues != self.last_cue
        self.last_cue[:] = cues
        if self.visual is None or not changed.any():
            return
        mean, var = self.visual.look(np.array([image(int(c), self.epochs_done) for c in cues]), self.consts.unit)
        self.look.mean[changed], self.look.var[changed], self.look.on[changed] = mean[changed], var[changed], 1
        for m in np.flatnonzero(changed):
            weakform.announce_switch(self.seg, m, self.step_count - self.k_reset)

    def prepare_epoch(self, payloads: np.ndarray, xd: np.ndarray, learn: bool, use_ff: bool = True,
                      noise_rngs: list | None = None) -> Epoch:
        """Set up an epoch holding payloads (N, 3) for desired trajectory xd (N, T, ndof, 3): the
        payloads set, the feedforward's Psi and known torque, sensor noise from ``noise_rngs``
        (default: the learning phase's), the plant at the trajectory's start (first epoch), the
        trace emptied. Returns the Epoch the kernel steps through."""
        cfg, n, T = self.cfg, self.n, xd.shape[1]
        self.set_payloads(payloads)
        tau_known, psi = known_and_psi(cfg.model, xd, self.known, cfg.est_index, self.arm, cfg.rigid)
        feat = psi_features(xd, self.consts.scale, self.consts.center) if cfg.psi == "learned" else np.zeros((n, T, 1))
        noise = (sensors.draw(noise_rngs or self.noise_rngs, T, cfg.ndof, self.noise_std) if any(self.noise_std)
                 else np.zeros(xd.shape))
        if cfg.psi == "structured":  # the last epoch's LOG_HEAD samples at the front (segment_fit reaches back)
            log, age = np.full((n, LOG_HEAD + T, cfg.ndof, 4), np.nan), np.full((n, LOG_HEAD + T), -1, dtype=np.int64)
            if self.log.shape[1] >= LOG_HEAD:
                log[:, :LOG_HEAD], age[:, :LOG_HEAD] = self.log[:, -LOG_HEAD:], self.age[:, -LOG_HEAD:]
            self.log, self.age = log, age
        ep = Epoch(xd, psi, tau_known, feat, noise, cfg.true_params(payloads), self.log, self.age)
        if self.step_count == 0:
            self.reset(xd[:, 0, :, POS], xd[:, 0, :, VEL])
        self.consts = self.consts._replace(learn=learn, use_ff=use_ff)
        if self.trace.shape[1] != T:
            self.trace = np.zeros((n, T, self.trace.shape[2]))
        self.trace.fill(np.nan)
        self.epoch_start = self.joint_state()  # the state the epoch starts from (its switch, in a test hold)
        return ep

    def step_args(self, ep: Epoch, g: slice, p) -> StepState:
        """The StepState of the seeds of group g, stepped in plant p, for epoch ep (a fresh Scratch)."""
        n_in, n_hid = self.net.V1T.shape[1], self.net.V1T.shape[2]
        P, nd = self.consts.top.shape[0], ep.xd.shape[2]
        return StepState(
            Epoch(*(a[g] for a in ep)), PlantIO(p.qpos, p.qvel, p.qacc, p.ctrl_rows), Memory(*(a[g] for a in self.mem)),
            weakform.Segment(*(a[g] for a in self.seg)), Look(*(a[g] for a in self.look)),
            Net(*(a[g] for a in self.net)), Experts(*(a[g] for a in self.xp)),
            self.kin._replace(**{f: getattr(self.kin, f)[g] for f in ("W1", "b1", "W2", "b2", "scale")}),
            Evidence(*(a[g] for a in self.ev)), self.consts, self.status[g], self.trace[g],
            new_scratch(n_hid, P, nd, self.kin.W1.shape[1], self.consts.rigid),
            new_carry(self.status[g].shape[0], n_in, n_hid, P, nd, self.xp.A1.shape[2], self.ev.theta.shape[1],
                      self.consts.rigid), self.oe_items[g])

    def run_epoch(self, payloads: np.ndarray, xd: np.ndarray, learn: bool, use_ff: bool = True,
                  noise_rngs: list | None = None, cues: np.ndarray | None = None) -> None:
        """Hold payloads (N, 3), seen with cues (N,) (None: no look), for desired trajectory xd
        (N, T, ndof, 3), every sample compiled (prepare_epoch says what is set up)."""
        ep = self.prepare_epoch(payloads, xd, learn, use_ff, noise_rngs)
        if cues is not None:
            self.see(cues)
        if self.cfg.switch == "known" and not learn:  # the oracle: every hold's switch announced at its first sample
            for m in range(self.n):
                weakform.announce_switch(self.seg, m, self.step_count - self.k_reset)
        k0, k_reset = self.step_count, self.k_reset
        if self.oe_rungs and use_ff:  # feedback alone: the estimate is not used
            self.run(lambda g, p: output_error_rung.run_samples(
                plant=p, k0=k0, k_reset=k_reset, state=self.step_args(ep, g, p), rung=self.oe_rungs[g.start],
                compiled=self.compiled), xd.shape[1])
        else:
            self.run(lambda g, p: run_samples(plant=p, k0=k0, k_reset=k_reset, state=self.step_args(ep, g, p),
                                              compiled=self.compiled), xd.shape[1])
        self.epochs_done += 1

    def epoch_log(self) -> np.ndarray:
        """(N, T, nd, 4) the measured (q'', q', q, u) of the epoch just run (structured Psi; its sample
        j at row j, the last 1 + delay rows NaN: they complete in the next epoch)."""
        return np.ascontiguousarray(self.log[:, LOG_HEAD:])

    def p_hat(self) -> np.ndarray:
        """Estimates used in the command (N, T, P) in the epoch just run."""
        return self.trace[:, :, 3 * self.cfg.ndof:]

    def tracking_sq_error(self, xd: np.ndarray) -> np.ndarray:
        """Sum over the epoch and dofs of (x_d - x)^2, per seed (N,)."""
        nd = self.cfg.ndof
        return ((xd[..., POS] - self.trace[:, :, 2 * nd: 3 * nd]) ** 2).sum(axis=(1, 2))

    def _modules(self) -> dict:
        """The torch modules the run built, by the key a checkpoint stores them under."""
        built = {"est": self.est, "experts": self.experts, "kinematics": self.kinematics, "history": self.history,
                 "tip_learner": self.tip_learner, "visual": self.visual}
        return {k: v for k, v in built.items() if v is not None}

    def state_dict(self) -> dict:
        s = {**super().state_dict(), **{k: v.state_dict() for k, v in self._modules().items()},
             "memory": {k: torch.from_numpy(v.copy()) for k, v in self.mem._asdict().items()},
             "segment": {k: torch.from_numpy(v.copy()) for k, v in self.seg._asdict().items()},
             "look": {k: torch.from_numpy(v.copy()) for k, v in self.look._asdict().items()},
             "classes_seen": {"prev_class": torch.from_numpy(self.prev_class.copy()),
                              "last_cue": torch.from_numpy(self.last_cue.copy())},
             **({"output_error": {str(k): r.state_dict() for k, r in self.oe_rungs.items()},
                 "oe_items": torch.from_numpy(self.oe_items.copy())} if self.oe_rungs else {}),
             "k_reset": self.k_reset, "traj_state": torch.from_numpy(self.traj.state.copy()),
             "rngs": rng_states((*self.traj.rngs, *self.task_rngs, *self.noise_rngs))}
        if self.test_traj is not None:
            s["test_traj_state"] = torch.from_numpy(self.test_traj.state.copy())
            s["test_rngs"] = rng_states((*self.test_traj.rngs, *self.test_noise_rngs))
        return s

    def load_state_dict(self, s: dict) -> None:
        """Resume from a checkpoint; one written before a module existed (or by a run that built
        every network, before runs built only their own) loads too."""
        super().load_state_dict(s)
        for k, module in self._modules().items():  # copies into the same memory: the kernel's views stay valid
            if k in s:
                module.load_state_dict(s[k])
        memory = dict(s["memory"])
        if "last" in memory and "ring" not in memory:  # a checkpoint from before the sensing ring (manip 0.1.0)
            memory["ring"] = _ring_of_last(memory.pop("last").numpy(), self.mem.ring.shape, s["step_count"])
        for k, v in self.mem._asdict().items():
            v[:] = np.asarray(memory[k])
        for k, v in self.seg._asdict().items() if "segment" in s else ():
            v[:] = s["segment"][k].numpy()
        for k, v in self.look._asdict().items() if "look" in s else ():  # runs before Section 7 have none
            v[:] = s["look"][k].numpy()
        if "classes_seen" in s:
            self.prev_class[:], self.last_cue[:] = (s["classes_seen"][k].numpy() for k in ("prev_class", "last_cue"))
        for k, rung in self.oe_rungs.items():
            rung.load_state_dict(s["output_error"][str(k)])
        if "oe_items" in s:
            self.oe_items[:] = s["oe_items"].numpy()
        self.k_reset = s["k_reset"]
        self.traj.state[:] = s["traj_state"].numpy()
        load_rng_states((*self.traj.rngs, *self.task_rngs, *self.noise_rngs), s["rngs"])
        if "test_traj_state" in s:
            self.test_traj = OUTrajectory(self.spec, self.dt, [np.random.default_rng(0) for _ in range(self.n)])
            self.test_noise_rngs = [np.random.default_rng(0) for _ in range(self.n)]
            self.test_traj.state[:] = s["test_traj_state"].numpy()
            load_rng_states((*self.test_traj.rngs, *self.test_noise_rngs), s["test_rngs"])


def weak_whitened(cfg: EstimationConfig) -> bool:
    """Whether the weak form's weights are orthonormal under the noise each adds: weak_weights=noise,
    or auto under the white q noise they assume (sensor_noise realistic or three stds; not the
    encoder's rounding, nor exact sensing)."""
    return cfg.weak_weights == "noise" or (cfg.weak_weights == "auto" and cfg.white_q_noise)


def weak_functions(cfg: EstimationConfig) -> int:
    """Weights over a weak-form segment: ``weak_functions``, by default two (2 nd equations, enough
    for M, B, K), four for a rigid payload's six parameters or the structured experts (their error
    averages out over more equations), six for those with whitened weights (manip.estimators.weakform)."""
    if cfg.weak_functions:
        return cfg.weak_functions
    if cfg.psi == "structured" and not cfg.rigid:
        return weakform.N_FUNCTIONS_WHITENED if weak_whitened(cfg) else weakform.N_FUNCTIONS_RIGID
    return weakform.N_FUNCTIONS_RIGID if cfg.rigid else weakform.N_FUNCTIONS


def controller_arm(cfg: EstimationConfig, model) -> twolink.ArmParams | None:
    """The controller's model of the bare arm (None for the cart): the packaged arm's, its link
    masses and inertias times (1 + model_error), the lengths exact."""
    if cfg.model != "arm":
        return None
    arm = twolink.arm_params(model)
    if not cfg.model_error:
        return arm
    f = 1.0 + cfg.model_error
    return dataclasses.replace(arm, m1=arm.m1 * f, m2=arm.m2 * f, I1=arm.I1 * f, I2=arm.I2 * f)


def _numpy(module, names) -> list[np.ndarray]:
    return [getattr(module, k).detach().numpy() for k in names]


def net_arrays(est: EstimationNetwork | None, n: int, P: int) -> Net:
    """The estimation network's weights as the kernel reads them (views), or empty placeholders."""
    if est is None:
        return Net(np.zeros((n, 1, 1)), np.zeros((n, 1)), np.zeros((n, P, 1)), np.zeros((n, P)))
    V1T = est.V1.detach().numpy().transpose(0, 2, 1)
    if not V1T.flags.c_contiguous:
        raise InputError("EstimationNetwork.V1: expected its input-major memory (manip.learned_psi.experts)")
    return Net(V1T, *_numpy(est, ("c1", "V2", "c2")))


def expert_arrays(experts: PsiExperts | None, n: int, P: int, nd: int) -> Experts:
    """The learned Psi experts' weights as the kernel reads them (views), or empty placeholders."""
    if experts is None:
        return Experts(np.zeros((n, P, 1, 1)), np.zeros((n, P, 1)), np.zeros((n, P, nd, 1)), np.zeros((n, P, nd)))
    return Experts(*_numpy(experts, ("A1", "a1", "A2", "a2")))


def kinematics_arrays(k: KinematicExperts | None, n: int, nd: int) -> Kinematics:
    """The tip network's parameters as the kernel reads them (views), or empty placeholders."""
    if k is None:
        return Kinematics(np.zeros((n, 1, nd)), np.zeros((n, 1)), np.zeros((n, 2, 1)), np.zeros((n, 2)),
                          np.ones((n, 3)), np.zeros(nd), np.ones(nd), False)
    return Kinematics(*_numpy(k, ("W1", "b1", "W2", "b2", "scale", "center", "std")), k.sine)


def evidence_arrays(history: HistoryNetwork | None, n: int, P: int) -> Evidence:
    """The history network's weights and learning state as the kernel reads them (views), or
    empty placeholders (no block weights)."""
    if history is None:
        return Evidence(np.zeros((n, 0)), np.zeros((n, P)), np.zeros((n, P)), np.zeros((n, P)))
    return Evidence(*_numpy(history, ("theta", "log_prec", "grad", "msq")))


def _ring_of_last(last: np.ndarray, shape: tuple, step_count: int) -> np.ndarray:
    """The sensing ring of a checkpoint that kept only ``last`` (N, nd, 4): the measured x, x',
    the command and the x'' noise of the step just taken (step_count - 1), as its ring slot."""
    ring = np.zeros(shape)
    slot = (step_count - 1) % shape[1]
    ring[:, slot, :, MEAS_Q], ring[:, slot, :, MEAS_V] = last[..., 0], last[..., 1]
    ring[:, slot, :, COMMAND], ring[:, slot, :, MEAS_A] = last[..., 2], last[..., 3]
    return ring
