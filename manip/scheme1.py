"""Scheme 1 (Sections 3-4): a gating network over linear experts, trained by
feedback-error-learning on the cart, many seeds in one batch.

`train` runs a learning phase (objects change at random every epoch, eqns 1-6 applied at
every 2 ms sample) and then a test phase with learning frozen, and writes a run folder;
`evaluate` runs the test phase of a trained run on another object set (Section 4.4).
"""
from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from . import convergence, fel, monolithic, runs
from .errors import InputError
from .feedback import GAINS
from .loop import ArrayRecorder, BatchedPlants, Kind, load_rng_states, rng_states
from .loop import train as loop_train
from .networks import GatingNetwork, LinearExperts
from .payloads import Payload, object_set
from .retina import CUES, POSITIONS, retina_image
from .trajectory import DEFAULT_SPECS, OUSpec, OUTrajectory

GATE_INPUTS = {"somatic": fel.GATE_SOMATIC, "visual": fel.GATE_VISUAL, "both": fel.GATE_BOTH}
READINGS = {"total": fel.TARGET_TOTAL, "feedforward": fel.TARGET_FEEDFORWARD, "exact": fel.TARGET_EXACT}


@dataclass(frozen=True)
class GatingConfig:
    """One scheme-1 experiment. Defaults are the paper's values where it gives them."""

    experiment: str = "gating-somatic"
    objects: tuple[Payload, ...] = object_set("fig6")  # trained objects, with visual cues
    gate_input: str = "somatic"         # somatic (eqn 7) | visual (eqn 8) | both (eqn 9)
    network: str = "modular"            # modular (gate over experts) | monolithic (one network, Section 6.4:
                                        # the gate's input and the desired, `hidden` units, eta_gate its rate)
    hidden: int = 30                    # gate hidden units (paper: 30; 50 with both inputs)
    n_experts: int = 3
    sigma: float = 0.8                  # variance scaling of eqn 2 [N] (paper 0.8 / 0.7 / 1.0)
    eta_gate: float = 1e-3              # learning rate of eqn 5, per sample (paper 1e-3)
    eta_expert: float = 1e-5            # per sample (paper 1e-5)
    eta_per_sample: bool = True         # False: the rates are per second (eta * dt per sample)
    quasi_target: str = "total"         # eqn 1 reading: total (u = u_ff + u_fb) | feedforward (u = u_ff)
                                        # | exact: the exact command of the held object (Section 6.2; simulation only)
    expert_bias: bool = False           # the paper's experts have none
    expert_init_std: float = 0.1        # initial expert weights ~ N(0, std^2) [kg, N s/m, N/m]
    seeds: int = 16                     # independent seeds, batched in one process
    seed: int = 0                       # root seed
    sim_seconds: float = 6000.0         # learning phase [s]
    test_seconds: float = 100.0         # test phase, learning frozen [s]
    epoch: float = 1.0                  # an object is held this long [s]
    traj_lam: float = DEFAULT_SPECS["cart"].lam     # OU desired trajectory pole [1/s]
    traj_std: float = DEFAULT_SPECS["cart"].std[0]  # OU desired position std [m] (sets the command scale: README)
    kp: float = GAINS["cart"][0][0]     # feedback gains [N/m], [N s/m] (manip.feedback)
    kd: float = GAINS["cart"][1][0]
    somatic_scale: tuple[float, ...] = ()  # divisors of (x'', x', x, u) in the gate input; () = auto
    metric_every: float = 10.0          # metrics window [s]
    trace_seconds: float = 10.0         # full-rate signals kept at the start of learning and of test [s]
    checkpoint_every: float = 1000.0    # [s] of simulated time (about 8 s of wall time at 16 seeds)
    threads: int = 0                    # parallel groups of seeds; 0 = one per core (never changes results)

    def resolved(self) -> "GatingConfig":
        """Validate, and fill the automatic somatic scale (recorded in config.json)."""
        if self.gate_input not in GATE_INPUTS:
            raise InputError(f"gate_input {self.gate_input!r}: expected one of {', '.join(GATE_INPUTS)}")
        if self.network not in ("modular", "monolithic"):
            raise InputError(f"network {self.network!r}: expected modular or monolithic")
        if self.network == "monolithic" and self.n_experts != 1:
            raise InputError(f"network=monolithic has no experts: set n_experts=1 (got {self.n_experts})")
        if self.quasi_target not in READINGS:
            raise InputError(f"quasi_target {self.quasi_target!r}: expected one of {', '.join(READINGS)}")
        for name in ("sigma", "epoch", "traj_lam", "traj_std", "sim_seconds", "test_seconds", "metric_every",
                     "trace_seconds", "checkpoint_every"):
            if not getattr(self, name) > 0:
                raise InputError(f"{name}={getattr(self, name)!r}: expected > 0")
        for name in ("eta_gate", "eta_expert", "expert_init_std", "kp", "kd"):
            if not getattr(self, name) >= 0:
                raise InputError(f"{name}={getattr(self, name)!r}: expected >= 0")
        if self.hidden < 1 or self.n_experts < 1 or self.seeds < 1 or self.seed < 0:
            raise InputError("hidden, n_experts and seeds must be >= 1, seed >= 0")
        if not self.objects:
            raise InputError("objects: expected at least one object")
        if self.gate_input != "somatic" and any(o.cue is None or o.cue >= len(CUES) for o in self.objects):
            raise InputError(f"a visual gate needs each object's cue in 0..{len(CUES) - 1}: there are {len(CUES)} cues")
        scale = self.somatic_scale
        if not scale:
            sa, sv, sx = self.traj_std * np.array([self.traj_lam**2 / 5**0.5, self.traj_lam / 5**0.5, 1.0])
            su = np.sqrt(np.mean([(o.M * sa) ** 2 + (o.B * sv) ** 2 + (o.K * sx) ** 2 for o in self.objects]))
            scale = tuple(round(float(v), 4) for v in (sa, sv, sx, su))
        if len(scale) != 4 or min(scale) <= 0:
            raise InputError(f"somatic_scale {scale}: expected four numbers > 0")
        return dataclasses.replace(self, somatic_scale=scale)

    @property
    def n_inputs(self) -> int:
        return {"somatic": 16, "visual": 16, "both": 32}[self.gate_input] + 3 * (self.network == "monolithic")

    def steps_per_epoch(self, dt: float) -> int:
        return int(round(self.epoch / dt))


def config_to_json(cfg: GatingConfig) -> dict:
    d = dataclasses.asdict(cfg)
    d["objects"] = [dataclasses.asdict(o) for o in cfg.objects]
    return d


def config_from_json(d: dict) -> GatingConfig:
    d = dict(d)
    names = {f.name for f in dataclasses.fields(GatingConfig)}
    d["objects"] = tuple(Payload(**o) for o in d["objects"])
    d["somatic_scale"] = tuple(d["somatic_scale"])
    return GatingConfig(**{k: v for k, v in d.items() if k in names})


# The paper's named experiments (Sections 4.1-4.3).
EXPERIMENTS: dict[str, GatingConfig] = {
    "gating-somatic": GatingConfig(),
    "gating-visual": GatingConfig(experiment="gating-visual", objects=object_set("fig8"), gate_input="visual",
                                  sigma=0.7),
    "gating-both": GatingConfig(experiment="gating-both", objects=object_set("fig10"), gate_input="both",
                                hidden=50, sigma=1.0, sim_seconds=12000.0),
    # Section 6.4: one network with as many weights as the modular one (610 against 612, 1814
    # against 1812); its rate eta_gate [per sample] the best test-phase u_fb shrinkage among 1e-6,
    # 3e-6, 1e-5, 3e-5, 1e-4, 1e-3 on root seed 100, 2 seeds (scripts/monolithic_rate.sh);
    # monolithic-both takes the same rate
    "monolithic-somatic": GatingConfig(experiment="monolithic-somatic", network="monolithic", n_experts=1,
                                       hidden=monolithic.hidden_for(16, 30, 3), eta_gate=3e-6),
    "monolithic-both": GatingConfig(experiment="monolithic-both", objects=object_set("fig10"), gate_input="both",
                                    network="monolithic", n_experts=1, hidden=monolithic.hidden_for(32, 50, 3),
                                    eta_gate=3e-6, sim_seconds=12000.0),
}

# What the paper reports (Figs 6, 8, 10, 12): expert weights (x_d'', x_d', x_d) after learning,
# and which expert (1-based) each object went to.
PAPER = {
    "gating-somatic": {"figure": "Fig. 6", "weights": [[8.1, 2.5, 0.87], [5.0, 6.9, 4.0], [0.97, 1.9, 8.0]],
                       "expert_of": {"alpha": 3, "beta": 2, "gamma": 1}},
    "gating-visual": {"figure": "Fig. 8", "weights": [[4.3, 3.0, -0.34], [1.2, 2.0, 8.0], [8.0, 3.0, 0.99]],
                      "expert_of": {"alpha": 2, "alpha*": 2, "gamma": 3}},
    "gating-both": {"figure": "Fig. 10", "weights": [[8.1, 2.4, 0.8], [5.1, 6.9, 4.0], [1.0, 1.9, 8.0]],
                    "expert_of": {"alpha": 3, "beta*": 2, "gamma": 1}},
    "unknown": {"figure": "Fig. 12", "weights": [[8.1, 2.5, 0.87], [5.0, 6.9, 4.0], [0.97, 1.9, 8.0]],
                "expert_of": {"alpha'": 3, "beta'": 2, "gamma'": 1}},
}


def exact_command(xd: np.ndarray, params: np.ndarray) -> np.ndarray:
    """The command that makes the cart follow the desired trajectory exactly (Fig. 2's
    M x'' + B x' + K x = u): xd (N, T, 3) desired (x'', x', x), params (N, 3) each seed's
    (M, B, K) -> (N, T) [N]. The target of quasi_target=exact (Section 6.2)."""
    return np.einsum("ntc,nc->nt", xd, params)


class Scheme1(BatchedPlants):
    """The closed loop of Fig. 1 for N seeds: MuJoCo cart, OU desired trajectory, feedback
    controller, gate and experts. Holds every piece of state needed to resume exactly."""

    def __init__(self, cfg: GatingConfig, seed_seqs: list[np.random.SeedSequence], threads: int | None = None,
                 compiled: bool = True):
        n = len(seed_seqs)
        super().__init__("cart", n, threads if threads is not None else cfg.threads, compiled)
        self.cfg = cfg
        streams = [s.spawn(3) for s in seed_seqs]  # per seed: trajectory, task (objects, cues), init
        self.T = cfg.steps_per_epoch(self.dt)
        self.traj = OUTrajectory(OUSpec(cfg.traj_lam, (cfg.traj_std,), (0.0,)), self.dt,
                                 [np.random.default_rng(s[0]) for s in streams])
        self.task_rngs = [np.random.default_rng(s[1]) for s in streams]
        init = [np.random.default_rng(s[2]) for s in streams]
        self.gate = GatingNetwork(n, cfg.n_inputs, cfg.hidden, cfg.n_experts).init_(init)
        self.experts = LinearExperts(n, cfg.n_experts, cfg.expert_bias).init_(init, cfg.expert_init_std)
        eta_scale = 1.0 if cfg.eta_per_sample else self.dt
        self.hp = np.array([cfg.kp, cfg.kd, cfg.sigma, cfg.eta_gate * eta_scale, cfg.eta_expert * eta_scale,
                            *cfg.somatic_scale])
        self.flags = np.array([1, READINGS[cfg.quasi_target], GATE_INPUTS[cfg.gate_input], int(cfg.expert_bias)],
                              dtype=np.int64)
        self.soma = np.zeros((n, fel.N_SOMATIC, 4))
        self.last = np.zeros((n, 3))
        self.retina = np.zeros((n, 16))
        self.trace = np.zeros((n, self.T, 4 + cfg.n_experts))
        self.weights = [p.detach().numpy() for p in (self.gate.W1, self.gate.b1, self.gate.W2, self.gate.b2,
                                                     self.experts.W, self.experts.c)]

    def run_epoch(self, objects: tuple[Payload, ...], learn: bool):
        """Hold one object per seed (drawn at random) for one epoch; returns (objects drawn (N,),
        desired trajectory (N, T, 3)). Gate outputs and commands are left in ``self.trace``."""
        obj = np.array([rng.integers(len(objects)) for rng in self.task_rngs])
        where = np.array([rng.integers(len(POSITIONS)) for rng in self.task_rngs])
        params = np.array([objects[i].params for i in obj])
        self.set_payloads(params)
        if self.cfg.gate_input != "somatic":
            self.retina[:] = [retina_image(objects[i].cue, w) for i, w in zip(obj, where)]
        xd = self.traj.sample(self.T)[:, :, 0, :]
        if self.step_count == 0:
            self.reset(xd[:, 0, 2:3], xd[:, 0, 1:2])
        self.flags[0] = int(learn)
        self.trace.fill(np.nan)
        u_exact = exact_command(xd, params)
        kernels = (monolithic.mono_epoch, monolithic.mono_step) if self.cfg.network == "monolithic" else \
            (fel.fel_epoch, fel.fel_step)
        self.run(*kernels, lambda g, p: (
            xd[g], u_exact[g], p.qpos, p.qvel, p.qacc, p.ctrl, self.soma[g], self.last[g], self.retina[g],
            *(w[g] for w in self.weights), self.hp, self.flags, self.status[g], self.trace[g]), self.T)
        self.epochs_done += 1
        return obj, xd

    # ---- exact resume ----------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {**super().state_dict(), "gate": self.gate.state_dict(), "experts": self.experts.state_dict(),
                "soma": torch.from_numpy(self.soma.copy()), "last": torch.from_numpy(self.last.copy()),
                "traj_state": torch.from_numpy(self.traj.state.copy()),
                "rngs": rng_states((*self.traj.rngs, *self.task_rngs))}

    def load_state_dict(self, s: dict) -> None:
        super().load_state_dict(s)
        self.gate.load_state_dict(s["gate"])  # copies into the same memory: self.weights stay valid
        self.experts.load_state_dict(s["experts"])
        self.soma[:], self.last[:] = s["soma"].numpy(), s["last"].numpy()
        self.traj.state[:] = s["traj_state"].numpy()
        load_rng_states((*self.traj.rngs, *self.task_rngs), s["rngs"])


class Recorder(ArrayRecorder):
    """Everything a run folder reports, accumulated epoch by epoch (and checkpointed)."""

    def __init__(self, cfg: GatingConfig, n: int, T: int, n_obj: int, n_learn: int, n_test: int):
        E, self.cfg = cfg.n_experts, cfg
        self.per_window = max(1, int(round(cfg.metric_every / cfg.epoch)))
        W = -(-n_learn // self.per_window)
        self.n_start = min(n_learn, max(1, int(round(10.0 / cfg.epoch))))  # the first 10 s of learning
        self.n_trace = max(1, int(round(cfg.trace_seconds / cfg.epoch)))
        C = 4 + E
        self.a = {
            "window_end_s": np.full(W, np.nan), "ufb_ms": np.full((W, n), np.nan), "uff_ms": np.full((W, n), np.nan),
            "expert_weights": np.full((W, n, E, 3), np.nan), "gate_by_object": np.full((W, n, n_obj, E), np.nan),
            "acc_ufb": np.zeros(n), "acc_uff": np.zeros(n), "acc_g": np.zeros((n, n_obj, E)),
            "acc_gn": np.zeros((n, n_obj)), "acc_n": np.zeros(1),
            "start_ufb": np.zeros(n), "test_ufb": np.zeros(n), "test_sq": np.zeros(n), "test_g": np.zeros((n, n_obj, E)),
            "test_gn": np.zeros((n, n_obj)), "test_n": np.zeros(1),
            "learn_trace": np.full((n, self.n_trace * T, C), np.nan), "learn_desired": np.full((n, self.n_trace * T, 3), np.nan),
            "learn_obj": np.full((n, self.n_trace), -1), "test_trace": np.full((n, self.n_trace * T, C), np.nan),
            "test_desired": np.full((n, self.n_trace * T, 3), np.nan), "test_obj": np.full((n, self.n_trace), -1),
        }
        self.n_learn, self.T = n_learn, T

    def epoch(self, e: int, obj: np.ndarray, xd: np.ndarray, sim: Scheme1) -> None:
        a, tr = self.a, sim.trace
        ufb, uff, g = (tr[:, :, 1] ** 2).mean(1), (tr[:, :, 0] ** 2).mean(1), tr[:, :, 4:].mean(1)
        rows = np.arange(len(obj))
        learn = e < self.n_learn
        te = e if learn else e - self.n_learn
        if te < self.n_trace:
            key = "learn" if learn else "test"
            span = slice(te * self.T, (te + 1) * self.T)
            a[f"{key}_trace"][:, span], a[f"{key}_desired"][:, span], a[f"{key}_obj"][:, te] = tr, xd, obj
        if learn:
            if e < self.n_start:
                a["start_ufb"] += ufb / self.n_start
            a["acc_ufb"] += ufb
            a["acc_uff"] += uff
            a["acc_g"][rows, obj] += g
            a["acc_gn"][rows, obj] += 1
            a["acc_n"] += 1
            if (e + 1) % self.per_window == 0 or e + 1 == self.n_learn:
                w = e // self.per_window
                a["window_end_s"][w] = (e + 1) * self.cfg.epoch
                a["ufb_ms"][w], a["uff_ms"][w] = a["acc_ufb"] / a["acc_n"], a["acc_uff"] / a["acc_n"]
                a["expert_weights"][w] = sim.experts.W.detach().numpy()
                with np.errstate(invalid="ignore"):
                    a["gate_by_object"][w] = a["acc_g"] / a["acc_gn"][..., None]
                for k in ("acc_ufb", "acc_uff", "acc_g", "acc_gn", "acc_n"):
                    a[k][...] = 0
        else:
            a["test_ufb"] += ufb
            a["test_sq"] += ((xd[:, :, 2] - tr[:, :, 2]) ** 2).mean(1)
            a["test_g"][rows, obj] += g
            a["test_gn"][rows, obj] += 1
            a["test_n"] += 1

    def save(self, out: Path, traces: bool = True) -> None:
        """metrics.npz, and with ``traces`` the full-rate trace files."""
        a = self.a
        runs.write_npz(out / "metrics.npz", **{k: a[k] for k in ("window_end_s", "ufb_ms", "uff_ms", "expert_weights",
                                                                 "gate_by_object")})
        for key in ("learn", "test") if traces else ():
            self.save_trace(out, key)

    def save_trace(self, out: Path, key: str) -> None:
        """trace_<key>.npz: the full-rate signals kept at the start of learning or of test."""
        a = self.a
        runs.write_npz(out / f"trace_{key}.npz", trace=a[f"{key}_trace"], desired=a[f"{key}_desired"],
                       obj=a[f"{key}_obj"], dt=np.array(self.cfg.epoch / self.T),
                       channels=np.array(["u_ff", "u_fb", "x", "x'"] + [f"g{i + 1}" for i in range(self.cfg.n_experts)]))


def assess(objects: tuple[Payload, ...], weights, gating_mean: dict, ufb_start: float, ufb_end: float,
           tol: float = 0.10) -> dict:
    """Issue 3's test of one seed: each object's expert is its argmax gate output; objects with
    different physics use different experts, each within ``tol`` relative L2 error of the
    object's (M, B, K); objects with the same physics share one; u_fb's mean square fell 10x."""
    w = np.asarray(weights)
    expert_of, rel_err, nearest = {}, {}, {}
    for o in objects:
        g = gating_mean.get(o.name)
        if g is None or not np.all(np.isfinite(g)):
            continue
        i = int(np.argmax(g))
        p = np.array(o.params)
        expert_of[o.name] = i
        rel_err[o.name] = float(np.linalg.norm(w[i] - p) / np.linalg.norm(p))
        nearest[o.name] = int(np.argmin(np.linalg.norm(w - p, axis=1)))
    reasons = []
    if len(expert_of) < len(objects):
        reasons.append("an object was never seen in the test phase")
    for a in objects:
        for b in objects:
            if a.name < b.name and a.name in expert_of and b.name in expert_of:
                same = a.params == b.params
                if same != (expert_of[a.name] == expert_of[b.name]):
                    reasons.append(f"{a.name} and {b.name} {'should share' if same else 'share'} an expert")
    reasons += [f"{k}: weights {rel_err[k]:.0%} from (M, B, K)" for k in rel_err if rel_err[k] > tol]
    if not ufb_end <= 0.1 * ufb_start:
        reasons.append(f"u_fb mean square fell only to {ufb_end / ufb_start:.2f} of its start")
    return {"expert_of": expert_of, "rel_err": rel_err, "nearest_expert": nearest,
            "goes_to_nearest": all(expert_of.get(k) == v for k, v in nearest.items()) and len(nearest) == len(objects),
            "success": not reasons, "reasons": reasons}


def feedback_alone(cfg: GatingConfig, seed_seqs=None, epochs: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Feedback alone (the experts, or a single network's output layer, at zero: u_ff = 0) over
    the first ``epochs`` (default manip.convergence's reference span) of the trajectories and
    object draws of ``seed_seqs`` (default: the learning phase's): per seed the mean square of
    u_fb [N^2], the reference of Section 6.2 that no learning rule affects, and the tracking
    RMSE [m]."""
    sim = Scheme1(cfg, seed_seqs or runs.seed_sequences(cfg.seed, cfg.seeds)[0])
    with torch.no_grad():
        for p in (sim.experts.W, sim.experts.c) + ((sim.gate.W2, sim.gate.b2) if cfg.network == "monolithic" else ()):
            p.zero_()
    n = epochs or convergence.reference_epochs(cfg)
    ufb, sq = np.zeros(sim.n), np.zeros(sim.n)
    for _ in range(n):
        _, xd = sim.run_epoch(cfg.objects, learn=False)
        ufb += (sim.trace[:, :, 1] ** 2).mean(1)
        sq += ((xd[:, :, 2] - sim.trace[:, :, 2]) ** 2).mean(1)
    return ufb / n, np.sqrt(sq / n)


def summarise(cfg: GatingConfig, sim: Scheme1, rec: Recorder, wall: float, status: str, sim_seconds: float) -> dict:
    a, objects = rec.a, cfg.objects
    W = sim.experts.W.detach().numpy()
    ref = feedback_alone(cfg)[0] if status == "complete" and rec.n_learn else None
    ttc = convergence.time_to_criterion(a["window_end_s"], a["ufb_ms"], ref) if ref is not None else None
    per_seed = []
    for m in range(sim.n):
        with np.errstate(invalid="ignore", divide="ignore"):
            gm = a["test_g"][m] / a["test_gn"][m][:, None]
        gating = {o.name: gm[i].tolist() for i, o in enumerate(objects) if a["test_gn"][m, i] > 0}
        alive, step, cause = sim.status[m]
        ufb_end = float(a["test_ufb"][m] / a["test_n"][0]) if a["test_n"][0] else None
        row = {"seed": m, "status": "ok" if alive else "diverged", "expert_weights": W[m].tolist(),
               "gating_mean": gating, "ufb_ms_start": float(a["start_ufb"][m]), "ufb_ms_end": ufb_end,
               "tracking_rmse_test": float(np.sqrt(a["test_sq"][m] / a["test_n"][0])) if a["test_n"][0] else None}
        if ref is not None:  # Section 6.2
            row["ufb_ms_feedback_alone"], row["time_to_criterion"] = float(ref[m]), ttc[m] if alive else None
        if not alive:
            row["diverged_at_step"], row["diverged_cause"] = int(step), fel.CAUSES.get(int(cause), "MuJoCo warning")
        if alive and ufb_end is not None and cfg.network == "modular":  # a single network has no experts to assess
            row["assessment"] = assess(objects, W[m], gating, row["ufb_ms_start"], ufb_end)
        per_seed.append(row)
    done = [r for r in per_seed if "assessment" in r]
    return {
        "experiment": cfg.experiment, "network": cfg.network, "status": status, "root_seed": cfg.seed, "seeds": list(range(sim.n)),
        "sim_seconds": sim_seconds, "test_seconds": cfg.test_seconds, "wall_seconds": wall,
        "objects": {o.name: o.as_dict() for o in objects},
        "success_rate": (sum(r["assessment"]["success"] for r in done) / sim.n) if done else None,
        "nearest_rate": (sum(r["assessment"]["goes_to_nearest"] for r in done) / sim.n) if done else None,
        "per_seed": per_seed,
    }


def _build(cfg: GatingConfig):
    sim = Scheme1(cfg, runs.seed_sequences(cfg.seed, cfg.seeds)[0])
    n_learn, n_test = int(round(cfg.sim_seconds / cfg.epoch)), int(round(cfg.test_seconds / cfg.epoch))
    return sim, Recorder(cfg, sim.n, sim.T, len(cfg.objects), n_learn, n_test), n_learn, n_test


def _epoch(cfg: GatingConfig, sim: Scheme1, rec: Recorder, e: int, n_learn: int) -> str:
    obj, xd = sim.run_epoch(cfg.objects, learn=e < n_learn)
    rec.epoch(e, obj, xd, sim)
    if e % 10:
        return ""
    return f"{'learn' if e < n_learn else 'test'} u_fb^2 {np.nanmedian((sim.trace[:, :, 1] ** 2).mean(1)):.3g}"


def _figures(out: Path):
    from . import figures

    return figures.scheme1_figures(out)


KIND = Kind(config_to_json, config_from_json, _build, _epoch, summarise, _figures)


def train(cfg: GatingConfig | None = None, out: Path | None = None, resume: Path | None = None,
          stop_after_epochs: int | None = None, quiet: bool = False) -> Path:
    """Run (or resume) a scheme-1 experiment into a run folder (manip.loop.train)."""
    return loop_train(KIND, cfg, out, resume, stop_after_epochs, quiet)


# Figure numbers per experiment: (before learning, after learning, Figs 4-5 exist, table).
FIGURE_NUMBERS = {
    "gating-somatic": (3, 7, True, 6), "gating-visual": (3, 9, True, 8), "gating-both": (3, 11, True, 10),
    "unknown": (None, 13, False, 12), "custom": (3, 7, True, 6),
    "monolithic-somatic": (3, 7, False, None), "monolithic-both": (3, 11, False, None),
}


def evaluate(run: Path, objects: tuple[Payload, ...], set_name: str, out: Path | None = None,
             test_seconds: float | None = None, quiet: bool = False) -> Path:
    """Section 4.4: the test phase (learning frozen) of a trained run on another object set.
    Every seed keeps its trained networks; trajectories and object draws come from a fresh
    stream of its seed. Writes a run folder with the same summary fields as `train`."""
    run = Path(run)
    ckpt = runs.load_checkpoint(run / "checkpoint.pt")
    trained = runs.read_summary(run)
    if trained["status"] != "complete":
        raise InputError(f"{run}: the run is not complete (status {trained['status']}); resume it first")
    base = config_from_json(json.loads(ckpt["config"]))
    # resolved() checks the new objects (cues for a visual gate) and keeps the trained somatic scale
    cfg = dataclasses.replace(base, objects=tuple(objects), test_seconds=test_seconds or base.test_seconds).resolved()
    out = runs.check_new_run_dir(Path(out) if out else run / f"eval-{set_name}")
    seqs = [np.random.SeedSequence(cfg.seed, spawn_key=(i, 1)) for i in range(cfg.seeds)]
    sim = Scheme1(cfg, seqs)
    sim.gate.load_state_dict(ckpt["sim"]["gate"])
    sim.experts.load_state_dict(ckpt["sim"]["experts"])
    sim.status[:] = ckpt["sim"]["status"].numpy()
    n_test = int(round(cfg.test_seconds / cfg.epoch))
    rec = Recorder(cfg, sim.n, sim.T, len(objects), 0, n_test)
    rec.a["start_ufb"][:] = [r["ufb_ms_start"] for r in trained["per_seed"]]
    t0 = time.perf_counter()
    with runs.lock(run), runs.staged_dir(out) as tmp, runs.progress(n_test * cfg.epoch, 0, f"eval {set_name}", quiet) as bar:
        for e in range(n_test):
            obj, xd = sim.run_epoch(cfg.objects, learn=False)
            rec.epoch(e, obj, xd, sim)
            bar.update(cfg.epoch)
        summary = summarise(cfg, sim, rec, time.perf_counter() - t0, "complete", 0.0)
        summary.update({"evaluated_on": set_name, "trained_run": runs.relative(run, out), "sim_seconds": trained["sim_seconds"],
                        "success_rate": None})  # for objects not trained on, nearest_rate is the measure
        for row, rmse in zip(summary["per_seed"], feedback_alone(cfg, seqs, n_test)[1]):
            row["tracking_rmse_feedback_alone"] = float(rmse)  # the same trajectories and objects
        runs.write_json(tmp / "config.json", {"command": "eval", "trained_run": runs.relative(run, out), "set": set_name,
                                              **config_to_json(cfg), **runs.metadata()})
        runs.write_json(tmp / "seeds.json", {"root_seed": cfg.seed, "eval_spawn_keys": [list(s.spawn_key) for s in seqs]})
        runs.write_json(tmp / "summary.json", summary)
        rec.save_trace(tmp, "test")  # no learning phase here: no metrics, no learning trace
        from . import figures

        figures.scheme1_figures(tmp)
    return out
