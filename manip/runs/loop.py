"""What both schemes share: N seeds stepped in parallel groups, and a training run with
checkpoints, exact resume, interruption and a progress bar."""
from __future__ import annotations

import contextlib
import json
import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import mujoco
import numpy as np
import torch

from ..errors import InputError
from ..physics.plant import Plant
from ..physics.stepping import mujoco_step_function
from . import folders


class BatchedPlants:
    """N seeds split into ``threads`` groups, each its own Plant, stepped by a compiled epoch
    (``compiled=True``: MuJoCo's mj_step called from numba without the GIL) or by the plain
    Python loop (the reference path). Grouping never changes a result: seeds are independent.
    ``status`` (N, 3) int: [alive, step of divergence, cause] (physics.stepping.CAUSES; 3 = MuJoCo warning)."""

    def __init__(self, model: str, n: int, threads: int = 0, compiled: bool = True):
        if isinstance(threads, bool) or not isinstance(threads, int) or threads < 0:
            raise InputError(f"threads={threads!r}: expected an integer >= 0 (0: one group per core)")
        threads = threads or os.cpu_count() or 1
        bounds = np.linspace(0, n, min(threads, n) + 1).round().astype(int)
        self.groups = [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:])]
        self.plants = [Plant(model, g.stop - g.start) for g in self.groups]
        self.step_fn = mujoco_step_function() if compiled else None
        self._pool = None
        self.status = np.zeros((n, 3), dtype=np.int64)
        self.status[:, 0] = 1
        self.step_count = 0
        self.epochs_done = 0
        self.warnings: list[tuple[int, str]] = []

    @property
    def n(self) -> int:
        return len(self.status)

    @property
    def dt(self) -> float:
        return self.plants[0].dt

    def set_payloads(self, params: np.ndarray) -> None:
        """params (N, 3) of (M [kg], B [N s/m], K [N/m])."""
        for g, p in zip(self.groups, self.plants):
            p.set_payloads(params[g])

    def reset(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Every seed to joint positions/velocities (N, ndof)."""
        for g, p in zip(self.groups, self.plants):
            p.reset(qpos[g], qvel[g])

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of every seed's joint positions and velocities (N, ndof) [rad, rad/s or m, m/s]."""
        return (np.concatenate([p.qpos for p in self.plants]).copy(), np.concatenate([p.qvel for p in self.plants]).copy())

    def run(self, group_fn: Callable, steps: int) -> None:
        """Run ``steps`` samples in every group, the groups in parallel threads:
        ``group_fn(group_slice, plant)`` steps one group's plant (through its kernel's front door)."""
        if len(self.plants) == 1:
            group_fn(self.groups[0], self.plants[0])
        else:
            if self._pool is None:
                self._pool = ThreadPoolExecutor(len(self.plants))
            list(self._pool.map(group_fn, self.groups, self.plants))
        self.advance(steps)

    @property
    def compiled(self) -> bool:
        """The groups are stepped by compiled loops that call mj_step (else by the Python reference loop)."""
        return self.step_fn is not None

    def advance(self, steps: int) -> None:
        """Count ``steps`` samples stepped (by `run`, or by a caller's own loop over the plants)
        and check MuJoCo's warnings."""
        self.step_count += steps
        self._check_warnings()

    def _check_warnings(self) -> None:
        """A MuJoCo warning marks the seed it names (via lastinfo) diverged; counters reset."""
        for g, plant in zip(self.groups, self.plants):
            for i, w in enumerate(plant.data.warning):
                if w.number:
                    per = plant.model.nu // plant.n if i == mujoco.mjtWarning.mjWARN_BADCTRL else plant.ndof
                    member = g.start + min(max(int(w.lastinfo), 0) // per, plant.n - 1)
                    if self.status[member, 0]:
                        self.status[member] = (0, self.step_count, 3)
                    self.warnings.append((member, mujoco.mjtWarning(i).name))
                    w.number = 0

    def state_dict(self) -> dict:
        cat = lambda f: torch.from_numpy(np.concatenate([getattr(p.data, f) for p in self.plants]))  # noqa: E731
        return {"qpos": cat("qpos"), "qvel": cat("qvel"), "qacc": cat("qacc"), "time": float(self.plants[0].data.time),
                "status": torch.from_numpy(self.status.copy()), "step_count": self.step_count,
                "epochs_done": self.epochs_done}

    def load_state_dict(self, s: dict) -> None:
        for g, p in zip(self.groups, self.plants):
            nd = p.ndof
            rows = slice(g.start * nd, g.stop * nd)
            p.data.qpos[:], p.data.qvel[:], p.data.qacc[:] = (s[k].numpy()[rows] for k in ("qpos", "qvel", "qacc"))
            p.data.time = s["time"]
        self.status[:] = s["status"].numpy()
        self.step_count, self.epochs_done = s["step_count"], s["epochs_done"]


class ArrayRecorder:
    """A recorder whose whole state is the dict of numpy arrays ``self.a`` (checkpointed as is)."""

    a: dict

    def state_dict(self) -> dict:
        return {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in self.a.items()}

    def load_state_dict(self, s: dict) -> None:
        for k, v in s.items():
            self.a[k][...] = v.numpy()


def rng_states(rngs) -> str:
    return json.dumps([r.bit_generator.state for r in rngs])


def load_rng_states(rngs, s: str) -> None:
    for r, st in zip(rngs, json.loads(s)):
        r.bit_generator.state = st


@dataclass
class Kind:
    """What `train` needs from a scheme: build (sim, recorder), run one epoch, summarise."""

    config_to_json: Callable
    config_from_json: Callable
    build: Callable        # (cfg) -> (sim, recorder, n_learn, n_test); sim has .epochs_done
    epoch: Callable        # (cfg, sim, rec, e, n_learn) -> postfix text for the progress bar
    summarise: Callable    # (cfg, sim, rec, wall, status, sim_seconds) -> dict
    epoch_seconds: Callable | None = None  # (cfg, e, n_learn) -> simulated seconds of epoch e; None: cfg.epoch


def train(kind: Kind, cfg=None, out: Path | None = None, resume: Path | None = None,
          stop_after_epochs: int | None = None, quiet: bool = False) -> Path:
    """Run (or resume) an experiment into a run folder; returns the folder.

    The folder is valid at every checkpoint: config.json, seeds.json, checkpoint.pt (networks,
    plant, buffers, random generators, recorder, config and step), metrics, and summary.json
    with status "running", then "interrupted" (SIGINT/SIGTERM or ``stop_after_epochs``) or
    "complete". Resuming continues exactly as if the run had not stopped, from whatever a kill
    at any moment left (a run killed before its first checkpoint is refused: nothing to resume).
    Everything is validated (and built) before the folder is created; one process at a time
    writes a folder (folders.lock)."""
    with contextlib.ExitStack() as held:
        if resume is not None:
            out = Path(resume)
            if not out.is_dir():
                raise InputError(f"--resume {out}: not a folder")
            _resume_state(kind, out)  # refuse a broken folder before touching it (the lock file included)
            held.enter_context(folders.lock(out))
            t_build = time.perf_counter()
            cfg, ckpt, (sim, rec, n_learn, n_test) = _resume_state(kind, out)  # what we now own
            folders.remove_partial_files(out)
            wall0 = ckpt["wall_seconds"]
        else:
            cfg = cfg.resolved()
            out = folders.check_new_run_dir(Path(out) if out else folders.default_run_dir(cfg.experiment))
            t_build = time.perf_counter()
            sim, rec, n_learn, n_test = _build(kind, cfg)
            folders.new_run_dir(out)
            held.enter_context(folders.lock(out))
            folders.check_new_run_dir(out)  # still empty now that it is ours (but for the lock file)
            folders.write_json(out / "config.json", {"command": "train", **kind.config_to_json(cfg), **folders.metadata()})
            wall0 = 0.0
        folders.write_json(out / "seeds.json", folders.seed_sequences(cfg.seed, cfg.seeds)[1])
        return _run(kind, cfg, out, (sim, rec, n_learn, n_test), t_build, wall0, stop_after_epochs, quiet)


def _build(kind: Kind, cfg):
    """kind.build(cfg), with a configuration too large for this machine as one line."""
    try:
        return kind.build(cfg)
    except MemoryError:
        raise InputError("the configuration needs more memory than this machine has (seeds, hidden, sim_seconds, "
                         "epoch, trace_seconds, metric_every)") from None


def _resume_state(kind: Kind, out: Path):
    """(config, checkpoint, sim, recorder) of the run folder ``out``, restored from checkpoint.pt
    and checked against config.json and seeds.json; or one line saying what is missing."""
    if not (out / "checkpoint.pt").exists():
        if (out / "config.json").exists():
            raise InputError(f"{out}: no checkpoint.pt: the run stopped before its first checkpoint "
                             "(checkpoint_every); nothing to resume, train it again into a new folder")
        raise InputError(f"{out}: no checkpoint.pt or config.json (is this a run folder?)")
    ckpt = folders.load_checkpoint(out / "checkpoint.pt")
    try:
        cfg = kind.config_from_json(json.loads(ckpt["config"])).resolved()
    except (ValueError, KeyError, TypeError, AttributeError) as exc:
        raise InputError(f"{out / 'checkpoint.pt'}: its config is not one of this experiment "
                         f"({type(exc).__name__}: {str(exc)[:200]})") from None
    recorded = folders.read_json(out / "config.json")
    saved = json.loads(json.dumps(kind.config_to_json(cfg), default=folders._jsonable))
    try:  # a field added since the run was made counts as its default
        recorded = {**json.loads(json.dumps(kind.config_to_json(kind.config_from_json(recorded)),
                                            default=folders._jsonable)), **recorded}
    except (ValueError, KeyError, TypeError, AttributeError):
        pass  # not a configuration: the comparison below refuses it
    if any(recorded.get(k) != v for k, v in saved.items()):
        raise InputError(f"{out}: checkpoint.pt and config.json describe different runs; refusing to resume")
    if folders.read_seeds(out) != json.loads(json.dumps(folders.seed_sequences(cfg.seed, cfg.seeds)[1])):
        raise InputError(f"{out / 'seeds.json'}: not the seeds of config.json; refusing to resume")
    built = sim, rec, n_learn, n_test = _build(kind, cfg)
    try:
        sim.load_state_dict(ckpt["sim"])
        rec.load_state_dict(ckpt["recorder"])
        ok = isinstance(sim.epochs_done, int) and 0 < sim.epochs_done <= n_learn + n_test
    except (KeyError, TypeError, ValueError, RuntimeError, AttributeError, IndexError) as exc:
        raise InputError(f"{out / 'checkpoint.pt'}: does not match its config ({type(exc).__name__}: "
                         f"{str(exc)[:200]})") from None
    if not ok:
        raise InputError(f"{out / 'checkpoint.pt'}: epochs_done {sim.epochs_done!r} is not a step of this run")
    return cfg, ckpt, built


def _run(kind: Kind, cfg, out: Path, built, t_build: float, wall0: float, stop_after_epochs, quiet: bool) -> Path:
    """The epochs from sim.epochs_done on, with checkpoints, then summary.json."""
    sim, rec, n_learn, n_test = built
    per_ckpt = max(1, int(round(cfg.checkpoint_every / cfg.epoch)))
    total = n_learn + n_test
    seconds = [kind.epoch_seconds(cfg, e, n_learn) if kind.epoch_seconds else cfg.epoch for e in range(total)]
    status = "complete"
    t0 = time.perf_counter()
    with folders.StopRequest() as stop, folders.progress(sum(seconds), sum(seconds[:sim.epochs_done]), cfg.experiment,
                                                    quiet) as bar:
        for e in range(sim.epochs_done, total):
            postfix = kind.epoch(cfg, sim, rec, e, n_learn)
            bar.update(seconds[e])
            if postfix and e % 10 == 0:
                bar.set_postfix_str(postfix, refresh=False)
            last = e + 1 == total
            interrupted = stop.requested is not None or (stop_after_epochs is not None and e + 1 >= stop_after_epochs)
            if last or interrupted or (e + 1) % per_ckpt == 0:
                wall = wall0 + time.perf_counter() - t0
                folders.save_checkpoint(out / "checkpoint.pt", {
                    "config": json.dumps(kind.config_to_json(cfg)), "sim": sim.state_dict(),
                    "recorder": rec.state_dict(), "wall_seconds": wall})
                if interrupted and not last:
                    status = "interrupted"
                if last or interrupted:
                    break
                rec.save(out, traces=False)  # the checkpoint holds the traces in between
                # a readable summary even if the process dies before the next checkpoint
                folders.write_json(out / "summary.json", kind.summarise(cfg, sim, rec, wall, "running",
                                                                     min(sim.epochs_done, n_learn) * cfg.epoch))
    rec.save(out, traces=True)  # also when resumed after the last checkpoint: a kill may have cut it short
    wall = wall0 + time.perf_counter() - t0
    summary = kind.summarise(cfg, sim, rec, wall, status, min(sim.epochs_done, n_learn) * cfg.epoch)
    summary["setup_seconds"] = t0 - t_build  # model compile and numba cache load, apart from the run
    folders.write_json(out / "summary.json", summary)
    return out
