"""`manip simulate`: feedback-only control of one plant, objects taking turns (Fig. 3)."""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..physics.feedback import GAINS, pd_command
from ..physics.payloads import Payload
from ..physics.plant import Plant, model_info
from ..physics.trajectory import DEFAULT_SPECS, POS, VEL, OUSpec, OUTrajectory
from . import folders


@dataclass(frozen=True)
class SimulateConfig:
    model: str = "cart"                  # cart | arm
    objects: tuple[Payload, ...] = ()    # take turns, one per epoch, in order
    seconds: float = 10.0                # simulated time [s]
    seed: int = 0                        # root seed
    epoch: float = 1.0                   # how long each object is held [s]
    trajectory: OUSpec | None = None     # desired trajectory; None: the model's default
    kp: tuple[float, ...] = ()           # feedback gains; empty: feedback.GAINS[model]
    kd: tuple[float, ...] = ()
    model_file: str | None = None        # another MJCF with the same element names

    def resolved(self) -> "SimulateConfig":
        model_info(self.model)
        if not self.objects:
            raise InputError("--object: give at least one object")
        if not (np.isfinite(self.seconds) and self.seconds > 0):
            raise InputError(f"--seconds {self.seconds!r}: expected a number > 0")
        kp, kd = GAINS[self.model]
        return dataclasses.replace(self, trajectory=self.trajectory or DEFAULT_SPECS[self.model],
                                   kp=self.kp or kp, kd=self.kd or kd)


@dataclass
class Signals:
    """Recorded signals of one member, one row per 2 ms sample k (state at the start of k)."""

    t: np.ndarray          # (T,) time [s]
    obj: np.ndarray        # (T,) index of the object held
    desired: np.ndarray    # (T, ndof, 3) x_d'', x_d', x_d
    actual: np.ndarray     # (T, ndof, 3) x'' (during step k), x', x
    u_ff: np.ndarray       # (T, ndof) feedforward command [N or N m]
    u_fb: np.ndarray       # (T, ndof) feedback command
    extra: dict = field(default_factory=dict)


def feedback_rollout(cfg: SimulateConfig) -> Signals:
    """Plain reference loop: u = u_ff + u_fb with u_ff = 0, the plant stepped in MuJoCo."""
    cfg = cfg.resolved()
    plant = Plant(cfg.model, 1, cfg.model_file)
    (ss,), _ = folders.seed_sequences(cfg.seed, 1)
    traj = OUTrajectory(cfg.trajectory, plant.dt, [np.random.default_rng(ss)])
    per_epoch = int(round(cfg.epoch / plant.dt))
    n_epochs = int(np.ceil(cfg.seconds / cfg.epoch))
    T = int(round(cfg.seconds / plant.dt))
    sig = Signals(np.arange(T) * plant.dt, np.zeros(T, int), np.zeros((T, plant.ndof, 3)),
                  np.zeros((T, plant.ndof, 3)), np.zeros((T, plant.ndof)), np.zeros((T, plant.ndof)))
    for e in range(n_epochs):
        plant.set_payloads([cfg.objects[e % len(cfg.objects)]])
        xd = traj.sample(per_epoch)[0]
        if e == 0:
            plant.reset(qpos=xd[None, 0, :, POS], qvel=xd[None, 0, :, VEL])
        for j in range(min(per_epoch, T - e * per_epoch)):
            k = e * per_epoch + j
            pos, vel = plant.qpos[0].copy(), plant.qvel[0].copy()
            u_fb = pd_command(cfg.kp, cfg.kd, xd[j, :, POS], xd[j, :, VEL], pos, vel)
            plant.step(u_fb[None])
            sig.obj[k], sig.desired[k], sig.u_fb[k] = e % len(cfg.objects), xd[j], u_fb
            sig.actual[k, :, 0], sig.actual[k, :, 1], sig.actual[k, :, 2] = plant.qacc[0], vel, pos
    if plant.warnings():
        raise RuntimeError(f"MuJoCo warnings during the simulation: {plant.warnings()}")
    return sig


def save_signals(path: Path, sig: Signals) -> None:
    folders.write_npz(path, t=sig.t, obj=sig.obj, desired=sig.desired, actual=sig.actual,
                   u_ff=sig.u_ff, u_fb=sig.u_fb, **sig.extra)


def load_signals(path: Path) -> Signals:
    try:
        with np.load(path) as z:
            base = {k: z[k] for k in ("t", "obj", "desired", "actual", "u_ff", "u_fb")}
            extra = {k: z[k] for k in z.files if k not in base}
    except (OSError, ValueError, KeyError) as exc:
        raise InputError(f"{path}: not a readable signals file ({exc})") from None
    return Signals(**base, extra=extra)


def simulate(cfg: SimulateConfig, out: Path | None = None) -> Path:
    """Run feedback-only control and write a complete run folder (or none at all); its Fig. 3 is
    manip.show.figures.run_figures's, drawn from the folder."""
    cfg = cfg.resolved()
    out = Path(out) if out else folders.default_run_dir(f"simulate-{cfg.model}")
    folders.check_new_run_dir(out)
    t0 = time.perf_counter()
    sig = feedback_rollout(cfg)
    wall = time.perf_counter() - t0
    _, seeds = folders.seed_sequences(cfg.seed, 1)
    with folders.staged_dir(out) as tmp:
        record = {**dataclasses.asdict(cfg), "objects": [o.record() for o in cfg.objects]}
        folders.write_json(tmp / "config.json", {"command": "simulate", **record, **folders.metadata()})
        folders.write_json(tmp / "seeds.json", seeds)
        save_signals(tmp / "signals.npz", sig)
        err = sig.desired[..., POS] - sig.actual[..., POS]
        folders.write_json(tmp / "summary.json", {
            "command": "simulate", "model": cfg.model, "sim_seconds": cfg.seconds, "wall_seconds": wall,
            "objects": {o.name: o.as_dict() for o in cfg.objects},
            "tracking_rmse": np.sqrt((err**2).mean(axis=0)).tolist(),
            "ufb_ms": (sig.u_fb**2).mean(axis=0).tolist()})
    return out
