"""What a scheme-2 run concludes: per seed and test object the estimates, their error against
time since a switch, recognition time and tracking RMSE; learned Psi against the analytic;
feedback alone on the same draws (Section 6.2's reference); summary.json."""
from __future__ import annotations

import numpy as np
import torch

from ..estimators import recognition
from ..learned_psi import segment_fit
from ..physics.feedforward import known_and_psi, psi_features
from ..physics.payloads import COM_RANGE, GYRATION_RANGE
from ..physics.stepping import CAUSES
from ..physics.trajectory import OUTrajectory
from ..runs import convergence, folders
from .config import PARAMS, EstimationConfig
from .loop import Scheme2
from .record import FIT_STEPS, Recorder2, in_range, probe_labels, reported_true, shown_cue


def psi_fit(sim: Scheme2, n_steps: int = FIT_STEPS) -> list[dict]:
    """Learned Psi experts against the analytic Psi on a fresh desired trajectory: per seed and
    parameter the best scale c (Psi ~ c Psi_hat, least squares) and the relative residual
    |c Psi_hat - Psi| / |Psi|, and the relative residual of the best linear combination of all
    the experts, mix_residual (the feedforward sum_j p_hat_j Psi_hat_j alone cannot tell
    Psi_hat from an invertible mix A Psi_hat with p_hat A^-1)."""
    cfg = sim.cfg
    psi, learned = psi_along_trajectory(sim, n_steps)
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


def psi_along_trajectory(sim: Scheme2, n_steps: int = FIT_STEPS) -> tuple[np.ndarray, np.ndarray]:
    """The analytic Psi and the learned experts' (N, T, P, nd) along a fresh desired trajectory
    of each seed (spawn key 3), the one psi_fit measures on."""
    cfg = sim.cfg
    seqs = [np.random.SeedSequence(cfg.seed, spawn_key=(i, 3)) for i in range(sim.n)]
    xd = OUTrajectory(sim.spec, sim.dt, [np.random.default_rng(s) for s in seqs]).sample(n_steps)
    return known_and_psi(cfg.model, xd, sim.known, cfg.est_index, sim.arm)[1], learned_psi(sim, xd)


def learned_psi(sim: Scheme2, xd: np.ndarray) -> np.ndarray:
    """The learned experts' Psi^ (N, T, P, nd) along desired trajectories xd (N, T, nd, 3)."""
    cfg = sim.cfg
    with torch.no_grad():
        if cfg.psi == "structured":
            q, v, a = (torch.from_numpy(np.ascontiguousarray(xd[..., i].transpose(1, 0, 2))) for i in (2, 1, 0))
            return sim.kinematics(q, v, a).numpy()[:, :, cfg.est_index].transpose(1, 0, 2, 3)
        f = torch.from_numpy(psi_features(xd, sim.consts.scale, sim.consts.center)).transpose(0, 1)  # (T, N, F)
        return sim.experts(f).numpy().transpose(1, 0, 2, 3)


def _num(x) -> float | None:
    return float(x) if np.isfinite(x) else None


def _error(p: str, est: float | None, true: float) -> float | None:
    """An estimate's error: relative, but a centre of mass's (cx, cy) in metres; None where undefined."""
    if est is None or (not true and p not in ("cx", "cy")):
        return None
    return abs(est - true) if p in ("cx", "cy") else abs(est - true) / true


def bound_vs_time(bounds: np.ndarray, labels: list[str], estimate: str) -> dict:
    """{"bound_vs_time": {probe: {param: the median over an object's holds of the bound std
    relative to the true value}}} from its holds' bounds (holds, probes + 1, P); {} where the
    sensing is exact (no bound recorded) or the run predates the bound."""
    if not np.isfinite(bounds).any():
        return {}
    with np.errstate(invalid="ignore"):
        med = np.median(bounds, axis=0)  # inf where the samples do not determine a parameter
    return {"bound_vs_time": {lab: {p: _num(med[r, j]) for j, p in enumerate(estimate)}
                              for r, lab in enumerate(labels)}}


def feedback_alone_ms(cfg: EstimationConfig) -> np.ndarray:
    """Mean square of u_fb [N^2 or (N m)^2, mean over joints] per seed with feedback alone on
    the payloads, trajectories and sensor noise of the first epochs of each seed's learning
    phase: the reference of manip.runs.convergence, which no learning rule affects."""
    sim = Scheme2(cfg, folders.seed_sequences(cfg.seed, cfg.seeds)[0])
    n, nd = convergence.reference_epochs(cfg), cfg.ndof
    acc = np.zeros(sim.n)
    for _ in range(n):
        payloads = sim.draw_training_payloads()
        sim.run_epoch(payloads, sim.traj.sample(sim.T), learn=False, use_ff=False)
        acc += (sim.trace[:, :, nd:2 * nd] ** 2).mean(axis=(1, 2))
    return acc / n


def summarise(cfg: EstimationConfig, sim: Scheme2, rec: Recorder2, wall: float, status: str,
              sim_seconds: float) -> dict:
    """summary.json: per seed and test object the mean estimate over the second halves of its
    holds, error_vs_time and recognition_time (medians over its holds), tracking RMSE."""
    a = rec.a
    ranges = cfg.ranges()
    trained = {o.params for o in cfg.objects}
    fits = psi_fit(sim) if cfg.psi != "analytic" else None
    done = status == "complete"
    labels = probe_labels(cfg)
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
            est = {p: _num(a["hold_est"][m, hs, j].mean()) for j, p in enumerate(cfg.reported)}
            n = len(hs) * rec.T_hold * cfg.ndof
            err = np.median(a["hold_err"][m, hs], axis=0)  # (probes + 1, P)
            if rec.late:  # the 1 s probe, before the end
                err = np.insert(err, -1, np.median(a["hold_err_late"][m, hs], axis=0), axis=0)
            true = dict(zip(cfg.reported, reported_true(cfg, o)))
            t = {"object": o.name, "trained": o.params in trained, "in_range": in_range(o, ranges),
                 "cue_own": o.cue, "cue_shown": shown_cue(cfg, o) if o.cue is not None else None,
                 "true": true if cfg.rigid else o.as_dict(), "estimated": est,
                 "rel_err": {p: _error(p, v, true[p]) for p, v in est.items()},
                 "error_vs_time": {lab: {p: _num(err[r, j]) for j, p in enumerate(cfg.reported)}
                                   for r, lab in enumerate(labels)},
                 **bound_vs_time(a["hold_bound"][m, hs], labels, cfg.reported),
                 "recognition_time": recognition.median_time(a["hold_rec"][m, hs]) if alive else None,
                 "rmse_learned": _num(np.sqrt(a["hold_sq_learned"][m, hs].sum() / n)),
                 "rmse_feedback_only": _num(np.sqrt(a["hold_sq_fb"][m, hs].sum() / n))}
            if "hold_err_fit" in a:  # segment_fit: the output-error fit 0.5 s after the switch (median over holds)
                fit = np.median(a["hold_err_fit"][m, hs], axis=0)
                t["output_error_fit"] = {f"{segment_fit.PROBE:g}": {p: _num(fit[j])
                                                                    for j, p in enumerate(cfg.reported)}}
            if fits is not None:
                t["estimated_rescaled"] = {p: v / fits[m][p]["scale"] if v is not None else None
                                           for p, v in est.items()}
            tests.append(t)
        row["test"] = tests
        if fits is not None:
            row["psi_fit"] = fits[m]
        if cfg.estimator == "history":  # what the network learned (README, "Recognition under sensor noise")
            row["history_weights"] = {"log_weight": sim.ev.theta[m].tolist(),
                                      "log_prior_precision": sim.ev.log_prec[m].tolist()}
        per_seed.append(row)
    cal = cfg.calibration_object()
    extra = {} if cal is None else {"calibration": {
        "object": cal.as_dict(), "seconds": cfg.calibration_seconds,
        # what each expert's scale was multiplied by
        "unit_factor": [[_num(v) for v in row] for row in a["cal_scale"]]}}
    shape = {"params": list(cfg.reported), "shape_ranges": {"cx": list(COM_RANGE), "cy": list(COM_RANGE),
                                                           "gyration": list(GYRATION_RANGE)}} if cfg.rigid else {}
    return {**extra, **shape, "experiment": cfg.experiment, "status": status, "model": cfg.model,
            "estimate": cfg.estimate,
            "psi": cfg.psi, "estimator": cfg.estimator, "error_signal": cfg.error_signal,
            "sensor_noise": cfg.sensor_noise,
            "evidence": "weak" if sim.weak_on else "sample", "sensor_delay": cfg.sensor_delay,
            "model_error": cfg.model_error,
            "noise_std": list(sim.noise_std), "root_seed": cfg.seed, "seeds": list(range(sim.n)),
            "sim_seconds": sim_seconds, "test_hold": cfg.test_hold, "test_holds": cfg.test_holds,
            "wall_seconds": wall, "train_ranges": {p: list(r) for p, r in zip(PARAMS, ranges)},
            "objects": {o.name: o.as_dict() for o in cfg.test_objects}, "per_seed": per_seed}
