"""Scheme 1's closed loop (Fig. 1) for N seeds: MuJoCo cart, OU desired trajectory, feedback,
gate and experts stepped by the compiled kernels, and the recorder of everything a run folder
reports."""
from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import torch

from ..errors import InputError
from ..paper import N_SOMATIC
from ..physics import stepping
from ..physics.payloads import Payload
from ..physics.retina import POSITIONS, retina_image
from ..physics.stepping import PlantIO
from ..physics.trajectory import OUSpec, OUTrajectory
from ..runs import folders
from ..runs.loop import ArrayRecorder, BatchedPlants, load_rng_states, rng_states
from . import fel, monolithic
from .config import GATE_INPUTS, READINGS, GatingConfig
from .networks import GatingNetwork, LinearExperts


def exact_command(xd: np.ndarray, params: np.ndarray) -> np.ndarray:
    """The command that makes the cart follow the desired trajectory exactly (Fig. 2's
    M x'' + B x' + K x = u): xd (N, T, 3) desired (x'', x', x), params (N, 3) each seed's
    (M, B, K) -> (N, T) [N]. The target of quasi_target=exact (Section 6.2)."""
    return np.einsum("ntc,nc->nt", xd, params)


KERNELS = {"modular": (fel.fel_step, fel.fel_epoch), "monolithic": (monolithic.mono_step, monolithic.mono_epoch)}


def run_samples(*, network: str, plant, k0: int, ep: fel.Epoch, io: PlantIO, mem: fel.Memory, w: fel.Weights, c,
                status: np.ndarray, trace: np.ndarray, compiled: bool = True) -> None:
    """Step ``plant`` (a manip.physics.plant.Plant holding one group's seeds) through epoch ``ep``
    from global step k0 with the kernels of ``network`` (modular: manip.scheme1.fel; monolithic:
    manip.scheme1.monolithic): compiled with mj_step called from numba, or (``compiled=False``,
    the reference path) the step then mj_step from Python."""
    if network not in KERNELS:
        raise InputError(f"network {network!r}: expected one of {', '.join(KERNELS)}")
    n = ep.xd.shape[0]
    if not (io.qpos.shape[0] == status.shape[0] == trace.shape[0] == mem.soma.shape[0] == n) or k0 < 0:
        raise InputError(f"scheme 1 step: {n} seeds in ep.xd, {io.qpos.shape[0]} in io, {status.shape[0]} in status, "
                         f"{trace.shape[0]} in trace, {mem.soma.shape[0]} in mem; k0={k0}")
    step, epoch = KERNELS[network]
    if compiled:
        mj_step, model_ptr, data_ptr = stepping.pointers(plant.model, plant.data)
        epoch(mj_step, model_ptr, data_ptr, k0, ep, io, mem, w, c, status, trace)
        return
    for j in range(ep.xd.shape[1]):
        step(j, k0 + j, ep, io, mem, w, c, status, trace)
        mujoco.mj_step(plant.model, plant.data)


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
        self.settings = fel.Settings(
            kp=cfg.kp, kd=cfg.kd, sigma=cfg.sigma, eta_gate=cfg.eta_gate * eta_scale,
            eta_expert=cfg.eta_expert * eta_scale, scale=np.array(cfg.somatic_scale, dtype=float),
            u_scale=float(cfg.somatic_scale[3]), learn=True, reading=READINGS[cfg.quasi_target],
            gate_input=GATE_INPUTS[cfg.gate_input], bias=cfg.expert_bias)
        self.mem = fel.Memory(soma=np.zeros((n, N_SOMATIC, 4)), last=np.zeros((n, 3)))
        self.retina = np.zeros((n, 16))
        self.trace = np.zeros((n, self.T, 4 + cfg.n_experts))
        self.weights = fel.weights_of(self.gate, self.experts)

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
        self.settings = self.settings._replace(learn=learn)
        self.trace.fill(np.nan)
        ep = fel.Epoch(xd, exact_command(xd, params), self.retina)
        k0 = self.step_count
        self.run(lambda g, p: run_samples(
            network=self.cfg.network, plant=p, k0=k0, ep=fel.Epoch(*(a[g] for a in ep)),
            io=PlantIO(p.qpos, p.qvel, p.qacc, p.ctrl_rows), mem=fel.Memory(*(a[g] for a in self.mem)),
            w=fel.Weights(*(a[g] for a in self.weights)), c=self.settings, status=self.status[g], trace=self.trace[g],
            compiled=self.compiled), self.T)
        self.epochs_done += 1
        return obj, xd

    # ---- exact resume ----------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {**super().state_dict(), "gate": self.gate.state_dict(), "experts": self.experts.state_dict(),
                "soma": torch.from_numpy(self.mem.soma.copy()), "last": torch.from_numpy(self.mem.last.copy()),
                "traj_state": torch.from_numpy(self.traj.state.copy()),
                "rngs": rng_states((*self.traj.rngs, *self.task_rngs))}

    def load_state_dict(self, s: dict) -> None:
        super().load_state_dict(s)
        self.gate.load_state_dict(s["gate"])  # copies into the same memory: self.weights stay valid
        self.experts.load_state_dict(s["experts"])
        self.mem.soma[:], self.mem.last[:] = s["soma"].numpy(), s["last"].numpy()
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
            "start_ufb": np.zeros(n), "test_ufb": np.zeros(n), "test_sq": np.zeros(n),
            "test_g": np.zeros((n, n_obj, E)), "test_gn": np.zeros((n, n_obj)), "test_n": np.zeros(1),
            "learn_trace": np.full((n, self.n_trace * T, C), np.nan),
            "learn_desired": np.full((n, self.n_trace * T, 3), np.nan),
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
        folders.write_npz(out / "metrics.npz", **{k: a[k] for k in ("window_end_s", "ufb_ms", "uff_ms",
                                                                 "expert_weights", "gate_by_object")})
        for key in ("learn", "test") if traces else ():
            self.save_trace(out, key)

    def save_trace(self, out: Path, key: str) -> None:
        """trace_<key>.npz: the full-rate signals kept at the start of learning or of test."""
        a = self.a
        folders.write_npz(out / f"trace_{key}.npz", trace=a[f"{key}_trace"], desired=a[f"{key}_desired"],
                       obj=a[f"{key}_obj"], dt=np.array(self.cfg.epoch / self.T),
                       channels=np.array(["u_ff", "u_fb", "x", "x'"]
                                         + [f"g{i + 1}" for i in range(self.cfg.n_experts)]))
