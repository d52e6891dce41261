"""Scheme 2 (Section 5): `train` runs the learning phase (estimators that learn nothing skip it)
and the test holds, and writes a run folder; `evaluate` runs a trained run's frozen test phase
on other objects. Neither draws figures: whoever asked for the run draws them from its folder."""
from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..estimators import weakform
from ..integrated.look import image
from ..learned_psi import tip_learning
from ..physics.payloads import Payload
from ..runs import folders
from ..runs.loop import Kind
from ..runs.loop import train as loop_train
from .config import EstimationConfig, config_from_json, config_to_json
from .loop import Scheme2
from .record import Recorder2, n_test_epochs, reported_error, shown_cue
from .summary import psi_along_trajectory, summarise


def _n_learn(cfg: EstimationConfig) -> int:
    return int(round(cfg.sim_seconds / cfg.epoch)) if cfg.learns else 0


def calibration_epochs(cfg: EstimationConfig) -> int:
    """Epochs of the calibration object after learning (psi=structured)."""
    return max(1, int(round(cfg.calibration_seconds / cfg.epoch))) if cfg.calibration_object() else 0


def _build(cfg: EstimationConfig):
    if cfg.estimator == "external":
        raise InputError("estimator=external is a user's estimator in Python: run it with "
                         "`manip ladder FILE.py:CLASS` (manip.ladder.external)")
    sim = Scheme2(cfg, folders.seed_sequences(cfg.seed, cfg.seeds)[0])
    n_learn = _n_learn(cfg)
    sim.n_calibration = calibration_epochs(cfg)
    rec = Recorder2(cfg, sim.n, sim.T, sim.T_hold, n_learn)
    return sim, rec, n_learn, sim.n_calibration + n_test_epochs(cfg)


def _epoch_seconds(cfg: EstimationConfig, e: int, n_learn: int) -> float:
    return cfg.epoch if e < n_learn + calibration_epochs(cfg) else cfg.test_hold


def _epoch(cfg: EstimationConfig, sim: Scheme2, rec: Recorder2, e: int, n_learn: int) -> str:
    if e < n_learn:
        payloads, xd = sim.draw_training_payloads(), sim.traj.sample(sim.T)
        decay = cfg.eta_final ** (e / n_learn)
        sim.consts = sim.consts._replace(eta_est=cfg.eta_est * decay, eta_psi=cfg.eta_psi * decay,
                                         eta_hist=cfg.eta_hist * decay)
        sim.run_epoch(payloads, xd, learn=True)  # the look is not shown: the network learns as with cue=off
        if sim.visual is not None:
            learn_look(cfg, sim, sim.class_cues(), decay)
        rec.learning_epoch(e, sim, payloads, xd)
        if sim.tip_learner is not None:  # the structured experts' variable projection (manip.learned_psi.tip_learning)
            sim.tip_learner.add(sim.epoch_log())
            sim.tip_learner.step(e / n_learn)
            if e == n_learn - 1:
                sim.tip_learner.finish()
        if e % 10:
            return ""
        with np.errstate(divide="ignore", invalid="ignore"):
            err = np.nanmedian(reported_error(cfg, sim.p_hat()[:, sim.T // 2:].mean(1)[:, None], payloads))
        return f"learn u_fb^2 {np.nanmedian((sim.trace[:, :, cfg.ndof:2 * cfg.ndof] ** 2).mean((1, 2))):.3g} " \
               f"|p_hat-p|/p {err:.3f}"
    if e - n_learn < sim.n_calibration:
        return _calibration_epoch(cfg, sim, rec, e - n_learn)
    obj, fb_only = run_test_hold(cfg, sim, rec, e - n_learn - sim.n_calibration)
    return f"test {obj.name}{' feedback only' if fb_only else ''}"


def learn_look(cfg: EstimationConfig, sim: Scheme2, cues: np.ndarray, decay: float) -> None:
    """The visual prior's step at the end of a learning hold whose object was seen with cues
    (N,) (manip.integrated.look): its target is the somatic evidence's own estimate, the least
    squares of the segment since the detected switch (seg.fit), for the seeds whose segment
    covers at least half of the hold (a switch detected late leaves too little to learn from)."""
    count = sim.step_count - sim.k_reset - 1
    ok = (count - sim.seg.first[:, 0] + 1 >= sim.T // 2) & (sim.status[:, 0] == 1)
    img = np.array([image(int(c), sim.epochs_done - 1) for c in cues])
    sim.visual.learn(img, sim.seg.fit.copy(), cfg.eta_module * decay, cfg.eta_gate * decay, ok)


def run_test_hold(cfg: EstimationConfig, sim: Scheme2, rec: Recorder2, i: int, run=None) -> tuple[Payload, bool]:
    """Hold i of the test phase (two passes over rec.seq: with the estimate's feedforward, then
    feedback alone; each pass starts afresh), recorded; ``run`` steps it (default sim.run_epoch,
    with its arguments). Returns the object held and whether the pass is feedback alone."""
    fb_only, h = divmod(i, len(rec.seq))
    if h == 0:
        sim.start_test_pass(cfg.seed)
    obj = cfg.test_objects[rec.seq[h]]
    payloads = np.tile(cfg.payload_row(obj), (sim.n, 1))
    xd = sim.test_traj.sample(sim.T_hold)
    cues = np.full(sim.n, shown_cue(cfg, obj)) if obj.cue is not None else None
    (run or sim.run_epoch)(payloads, xd, learn=False, use_ff=not fb_only, noise_rngs=sim.test_noise_rngs, cues=cues)
    rec.test_hold(h, bool(fb_only), sim, payloads, xd)
    if "fit_learned" in rec.a and fb_only and h == len(rec.seq) - 1:  # the end: learned Psi along a trajectory
        psi, learned = psi_along_trajectory(sim)
        rec.a["fit_analytic"][:], rec.a["fit_learned"][:] = psi[0], learned[0]
    return obj, bool(fb_only)


def _calibration_epoch(cfg: EstimationConfig, sim: Scheme2, rec: Recorder2, i: int) -> str:
    """Epoch i of holding the calibration object after learning (learning frozen). Its known
    parameters p and the measured payload torque y fix each structured expert's unit: the
    factors s_j of the least-squares fit y ~ sum_j p_j s_j Psi^_j over the whole hold multiply
    the experts' scale (recorded as cal_scale), so that the estimates are M, B, K, and the
    history network's prior precision by s_j^2 (its evidence S_jk scales by s_j s_k), so that its
    balance of prior and evidence is the one it learned. The fit is on the evidence the run
    reads: each sample's measured state, or the weak form's equations of each epoch's segment
    (`weak_unit_equations`; a measured q'' under noise would bias a fit per sample)."""
    obj = cfg.calibration_object()
    payloads = np.tile(obj.params, (sim.n, 1))
    if sim.weak_on:  # a segment per epoch: one over the whole hold would weigh its fast torques by slow weights
        for m in range(sim.n):
            weakform.announce_switch(sim.seg, m, sim.step_count - sim.k_reset)
    sim.run_epoch(payloads, sim.traj.sample(sim.T), learn=False)
    p = payloads[:, cfg.est_index]
    A, b = weak_unit_equations(sim.seg.items[:, weakform.SEGMENT], sim.consts.unit, p) if sim.weak_on else \
        tip_learning.unit_equations(sim.kinematics, sim.arm, sim.epoch_log(), p)
    rec.a["cal_A"] += A
    rec.a["cal_b"] += b
    if i + 1 == sim.n_calibration:
        factor = np.array([np.linalg.lstsq(A_m, b_m, rcond=None)[0]
                           for A_m, b_m in zip(rec.a["cal_A"], rec.a["cal_b"])])
        factor = np.where(np.isfinite(factor) & (factor > 0), factor, 1.0)
        sim.kinematics.scale.numpy()[:, cfg.est_index] *= factor
        sim.ev.log_prec[:] += 2.0 * np.log(factor)  # the prior's weight against the evidence, kept in the new units
        rec.a["cal_scale"][:] = factor
    return f"calibration {obj.name}"


def weak_unit_equations(items: np.ndarray, unit: np.ndarray, p: np.ndarray):
    """Normal equations (N, P, P), (N, P) of the factors s that fit the weak form's equations
    y ~ sum_j s_j p_j Phi_j of a known object p (N, P), from a segment's statistics items (N, Q)
    (S of Phi~ = unit Phi and c = Phi~ y, manip.estimators.evidence.sample_stats's layout)."""
    P = p.shape[1]
    S, c = items[:, :P * P].reshape(-1, P, P), items[:, P * P:P * P + P]
    D = p / unit  # p_j Phi_j = D_j Phi~_j
    return D[:, :, None] * S * D[:, None, :], D * c


KIND = Kind(config_to_json, config_from_json, _build, _epoch, summarise, _epoch_seconds)
TEST_FIELDS = ("cue", "evidence")  # what `evaluate` may change of an integrated run's test phase
# Section 7's tests of an integrated run (manip.study.integrated), `manip eval RUN --NAME` making RUN/eval-NAME:
# NAME -> (the cue each test object is shown, EstimationConfig.cue_shown; what the test changes, of TEST_FIELDS;
# what it tests). cue=off (the somatic evidence alone) and evidence=off (the visual prior alone) learn as the
# integrated run does, bit for bit (the look is not shown while learning): they are its test with the cue or
# the evidence off, not runs of their own.
SECTION_7_TESTS = {"cue-off": ("own", {"cue": "off"}, "the somatic evidence alone"),
                   "evidence-off": ("own", {"evidence": "off"}, "the visual prior alone"),
                   "mislead": ("next", {}, "the next class's cue"),
                   "unknown-cue": ("unknown", {}, "the unknown cue")}


def train(cfg: EstimationConfig | None = None, out: Path | None = None, resume: Path | None = None,
          stop_after_epochs: int | None = None, quiet: bool = False) -> Path:
    """Run (or resume) a scheme-2 experiment into a run folder (manip.runs.loop.train)."""
    return loop_train(KIND, cfg, out, resume, stop_after_epochs, quiet)


def evaluate(run: Path, objects: tuple[Payload, ...], set_name: str = "custom", out: Path | None = None,
             quiet: bool = False, cue_shown: str = "own", test: dict | None = None) -> Path:
    """The frozen test phase of a trained scheme-2 run on other objects: holds cycling through
    ``objects`` (and the run's own test objects when fewer than two are given, so that every
    hold is entered from another object; none: the run's own), each shown with the cue
    ``cue_shown`` says (EstimationConfig.cue_shown). ``test``: fields of the test phase to change,
    of TEST_FIELDS (Section 7's rungs: cue="off", the somatic evidence alone; evidence="off", the
    visual prior alone; both learn as the integrated run, so a run of either is this evaluation of
    it). Writes a folder with the fields of `train`'s summary."""
    run = Path(run)
    ckpt = folders.load_checkpoint(run / "checkpoint.pt")
    trained = folders.read_summary(run)
    if trained.get("status") != "complete":
        raise InputError(f"{run}: the run is not complete (status {trained.get('status')}); resume it first")
    base = config_from_json(json.loads(ckpt["config"]))
    objs = tuple(objects)
    if len(objs) < 2:
        objs += tuple(o for o in base.test_objects if o.name not in {x.name for x in objs})
    test = dict(test or {})
    unknown = sorted(set(test) - set(TEST_FIELDS))
    if unknown:
        raise InputError(f"test fields {unknown}: expected some of {', '.join(TEST_FIELDS)}")
    if test and base.cue != "on":
        raise InputError(f"{run}: cue and evidence change the test of an integrated run (cue=on), not of this one")
    cfg = dataclasses.replace(base, test_objects=objs, cue_shown=cue_shown, **test).resolved()  # checks the objects
    out = folders.check_new_run_dir(Path(out) if out else run / f"eval-{set_name}")
    sim = Scheme2(cfg, folders.seed_sequences(cfg.seed, cfg.seeds)[0])
    sim.load_state_dict(ckpt["sim"])
    rec = Recorder2(cfg, sim.n, sim.T, sim.T_hold, 0)
    n_test = n_test_epochs(cfg)
    t0 = time.perf_counter()
    with folders.lock(run), folders.staged_dir(out) as tmp, folders.progress(n_test * cfg.test_hold, 0,
                                                                              f"eval {set_name}", quiet) as bar:
        for e in range(n_test):
            _epoch(cfg, sim, rec, e, 0)
            bar.update(cfg.test_hold)
        summary = summarise(cfg, sim, rec, time.perf_counter() - t0, "complete", trained["sim_seconds"])
        summary.update({"evaluated_on": set_name, "trained_run": folders.relative(run, out)})
        if "calibration" in trained:  # the units the trained run's calibration set, which the checkpoint holds
            summary["calibration"] = trained["calibration"]
        folders.write_json(tmp / "config.json", {"command": "eval", "trained_run": folders.relative(run, out),
                                                 "set": set_name, **config_to_json(cfg), **folders.metadata()})
        folders.write_json(tmp / "summary.json", summary)
        rec.save(tmp)
    return out
