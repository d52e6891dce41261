"""Scheme 1 (Sections 3-4): a gating network over linear experts, trained by
feedback-error-learning on the cart, many seeds in one batch.

`train` runs a learning phase (objects change at random every epoch, eqns 1-6 applied at
every 2 ms sample) and then a test phase with learning frozen, and writes a run folder;
`evaluate` runs the test phase of a trained run on another object set (Section 4.4).
Neither draws figures: whoever asked for the run draws them from its folder.
"""
from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..physics.payloads import Payload
from ..runs import folders
from ..runs.loop import Kind
from ..runs.loop import train as loop_train
from .config import GatingConfig, config_from_json, config_to_json
from .loop import Recorder, Scheme1
from .summary import feedback_alone, summarise


def _build(cfg: GatingConfig):
    sim = Scheme1(cfg, folders.seed_sequences(cfg.seed, cfg.seeds)[0])
    n_learn, n_test = int(round(cfg.sim_seconds / cfg.epoch)), int(round(cfg.test_seconds / cfg.epoch))
    return sim, Recorder(cfg, sim.n, sim.T, len(cfg.objects), n_learn, n_test), n_learn, n_test


def _epoch(cfg: GatingConfig, sim: Scheme1, rec: Recorder, e: int, n_learn: int) -> str:
    obj, xd = sim.run_epoch(cfg.objects, learn=e < n_learn)
    rec.epoch(e, obj, xd, sim)
    if e % 10:
        return ""
    return f"{'learn' if e < n_learn else 'test'} u_fb^2 {np.nanmedian((sim.trace[:, :, 1] ** 2).mean(1)):.3g}"


KIND = Kind(config_to_json, config_from_json, _build, _epoch, summarise)


def train(cfg: GatingConfig | None = None, out: Path | None = None, resume: Path | None = None,
          stop_after_epochs: int | None = None, quiet: bool = False) -> Path:
    """Run (or resume) a scheme-1 experiment into a run folder (manip.runs.loop.train)."""
    return loop_train(KIND, cfg, out, resume, stop_after_epochs, quiet)


def evaluate(run: Path, objects: tuple[Payload, ...], set_name: str, out: Path | None = None,
             test_seconds: float | None = None, quiet: bool = False) -> Path:
    """Section 4.4: the test phase (learning frozen) of a trained run on another object set.
    Every seed keeps its trained networks; trajectories and object draws come from a fresh
    stream of its seed. Writes a run folder with the same summary fields as `train`."""
    run = Path(run)
    ckpt = folders.load_checkpoint(run / "checkpoint.pt")
    trained = folders.read_summary(run)
    if trained["status"] != "complete":
        raise InputError(f"{run}: the run is not complete (status {trained['status']}); resume it first")
    base = config_from_json(json.loads(ckpt["config"]))
    # resolved() checks the new objects (cues for a visual gate) and keeps the trained somatic scale
    cfg = dataclasses.replace(base, objects=tuple(objects), test_seconds=test_seconds or base.test_seconds).resolved()
    out = folders.check_new_run_dir(Path(out) if out else run / f"eval-{set_name}")
    seqs = [np.random.SeedSequence(cfg.seed, spawn_key=(i, 1)) for i in range(cfg.seeds)]
    sim = Scheme1(cfg, seqs)
    sim.gate.load_state_dict(ckpt["sim"]["gate"])
    sim.experts.load_state_dict(ckpt["sim"]["experts"])
    sim.status[:] = ckpt["sim"]["status"].numpy()
    n_test = int(round(cfg.test_seconds / cfg.epoch))
    rec = Recorder(cfg, sim.n, sim.T, len(objects), 0, n_test)
    rec.a["start_ufb"][:] = [r["ufb_ms_start"] for r in trained["per_seed"]]
    t0 = time.perf_counter()
    with folders.lock(run), folders.staged_dir(out) as tmp, folders.progress(n_test * cfg.epoch, 0,
                                                                              f"eval {set_name}", quiet) as bar:
        for e in range(n_test):
            obj, xd = sim.run_epoch(cfg.objects, learn=False)
            rec.epoch(e, obj, xd, sim)
            bar.update(cfg.epoch)
        summary = summarise(cfg, sim, rec, time.perf_counter() - t0, "complete", 0.0)
        summary.update({"evaluated_on": set_name, "trained_run": folders.relative(run, out),
                        "sim_seconds": trained["sim_seconds"],
                        "success_rate": None})  # for objects not trained on, nearest_rate is the measure
        for row, rmse in zip(summary["per_seed"], feedback_alone(cfg, seqs, n_test)[1]):
            row["tracking_rmse_feedback_alone"] = float(rmse)  # the same trajectories and objects
        folders.write_json(tmp / "config.json", {"command": "eval", "trained_run": folders.relative(run, out),
                                                 "set": set_name, **config_to_json(cfg), **folders.metadata()})
        folders.write_json(tmp / "seeds.json", {"root_seed": cfg.seed,
                                                "eval_spawn_keys": [list(s.spawn_key) for s in seqs]})
        folders.write_json(tmp / "summary.json", summary)
        rec.save_trace(tmp, "test")  # no learning phase here: no metrics, no learning trace
    return out
