"""What a scheme-1 run concludes: each seed's assessment (the experts hold the objects' M, B, K,
the gate picks them, u_fb shrinks), feedback alone on the same draws (Section 6.2's
reference), and summary.json."""
from __future__ import annotations

import numpy as np
import torch

from ..physics.payloads import Payload
from ..physics.stepping import CAUSES
from ..runs import convergence, folders
from .config import GatingConfig
from .loop import Recorder, Scheme1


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
    the first ``epochs`` (default manip.runs.convergence's reference span) of the trajectories and
    object draws of ``seed_seqs`` (default: the learning phase's): per seed the mean square of
    u_fb [N^2], the reference of Section 6.2 that no learning rule affects, and the tracking
    RMSE [m]."""
    sim = Scheme1(cfg, seed_seqs or folders.seed_sequences(cfg.seed, cfg.seeds)[0])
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
            row["diverged_at_step"], row["diverged_cause"] = int(step), CAUSES.get(int(cause), "MuJoCo warning")
        if alive and ufb_end is not None and cfg.network == "modular":  # a single network has no experts to assess
            row["assessment"] = assess(objects, W[m], gating, row["ufb_ms_start"], ufb_end)
        per_seed.append(row)
    done = [r for r in per_seed if "assessment" in r]
    return {
        "experiment": cfg.experiment, "network": cfg.network, "status": status, "root_seed": cfg.seed,
        "seeds": list(range(sim.n)),
        "sim_seconds": sim_seconds, "test_seconds": cfg.test_seconds, "wall_seconds": wall,
        "objects": {o.name: o.as_dict() for o in objects},
        "success_rate": (sum(r["assessment"]["success"] for r in done) / sim.n) if done else None,
        "nearest_rate": (sum(r["assessment"]["goes_to_nearest"] for r in done) / sim.n) if done else None,
        "per_seed": per_seed,
    }
