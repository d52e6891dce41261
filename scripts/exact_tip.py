#!/usr/bin/env python3
"""exact_tip.py RUN --out DIR: where does a structured run's recognition error come from, the learned
experts or the evidence they feed? The run's frozen test phase again (as `manip eval` runs it), with
the tip network as learned or set to the arm's exact tip kinematics (KinematicExperts.exact_, then
the run's calibration object held again to fix the units), optionally without the history network's
prior (its log precisions set to PRIOR_OFF), with each switch told (switch=known, an oracle), and with
the segment's output-error fit at 0.5 s (--segment-fit, manip.learned_psi.segment_fit).
Writes DIR/summary.json (`manip.ladder.table.row` reads it) and prints, per in-range object, the
median error 0.5 s after a switch and 0.674 of the bound's std (docs/learned-psi.md, "Where the
rest of the error was" and "third pass")."""
from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np

from manip.errors import InputError
from manip.ladder.table import by_object, row
from manip.runs import folders
from manip.scheme2 import training
from manip.scheme2.config import config_from_json
from manip.scheme2.loop import Scheme2
from manip.scheme2.record import Recorder2, n_test_epochs
from manip.scheme2.summary import summarise

PRIOR_OFF = -50.0  # log precision of the prior against the evidence: none


def exact_tip(cfg, sim: Scheme2) -> None:
    """The tip network set to the arm's exact kinematics, the units fixed again by the run's
    calibration object (the history network's prior precision first taken back to the units it
    learned in, as training._calibration_epoch moved it)."""
    k = sim.kinematics
    idx = list(cfg.est_index)
    sim.ev.log_prec[:] -= 2.0 * np.log(k.scale.numpy()[:, idx])
    k.exact_(sim.arm.l1, sim.arm.l2)
    rec = Recorder2(cfg, sim.n, sim.T, sim.T_hold, 0)
    sim.n_calibration = training.calibration_epochs(cfg)
    for i in range(sim.n_calibration):
        training._calibration_epoch(cfg, sim, rec, i)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a complete run folder of psi=structured, psi_activation=sin")
    ap.add_argument("--out", type=Path, required=True, help="folder to create")
    ap.add_argument("--tip", choices=("learned", "exact"), default="learned")
    ap.add_argument("--no-prior", action="store_true", help="the history network's prior off")
    ap.add_argument("--switch-known", action="store_true", help="each test switch told (an oracle)")
    ap.add_argument("--segment-fit", action="store_true", help="the segment's output-error fit at 0.5 s too")
    a = ap.parse_args()
    ckpt = folders.load_checkpoint(a.run / "checkpoint.pt")
    cfg = config_from_json(json.loads(ckpt["config"]))
    if cfg.psi != "structured":
        ap.error(f"{a.run}: psi={cfg.psi}, not structured")
    if a.switch_known:
        cfg = dataclasses.replace(cfg, switch="known")
    if a.segment_fit:
        cfg = dataclasses.replace(cfg, segment_fit="output-error")
    cfg = cfg.resolved()
    try:
        out = folders.check_new_run_dir(a.out)
    except InputError as exc:
        ap.error(str(exc))
    sim = Scheme2(cfg, folders.seed_sequences(cfg.seed, cfg.seeds)[0])
    sim.load_state_dict(ckpt["sim"])
    if a.tip == "exact":
        try:
            exact_tip(cfg, sim)
        except ValueError as exc:
            ap.error(str(exc))
    if a.no_prior:
        sim.ev.log_prec[:] = PRIOR_OFF
    rec = Recorder2(cfg, sim.n, sim.T, sim.T_hold, 0)
    sim.n_calibration = 0
    for e in range(n_test_epochs(cfg)):
        training._epoch(cfg, sim, rec, e, 0)
    summary = summarise(cfg, sim, rec, 0.0, "complete", 0.0)
    with folders.staged_dir(out) as tmp:
        folders.write_json(tmp / "summary.json", summary)
    est = list(row(summary)["error"]["0.5"])
    alive = lambda s, t, v: v if s["status"] == "ok" else np.nan  # noqa: E731
    err = by_object(summary, lambda s, t: [alive(s, t, t["error_vs_time"]["0.5"][p]) for p in est])
    bnd = by_object(summary, lambda s, t: [(t.get("bound_vs_time") or {}).get("0.5", {}).get(p, np.nan) for p in est])
    med = {o: np.nanmedian(np.array(v, float), 0) for o, v in err.items()}  # over seeds, as the report takes it
    worst = np.nanmax(list(med.values()), 0)
    print(f"{a.run} tip {a.tip}{', no prior' if a.no_prior else ''}{', switch known' if a.switch_known else ''}: "
          "worst object at 0.5 s " + " / ".join(f"{p} {100 * v:.2g} %" for p, v in zip(est, worst)))
    if a.segment_fit:
        fit = by_object(summary, lambda s, t: [alive(s, t, t["output_error_fit"]["0.5"][p]) for p in est])
        fmed = {o: np.nanmedian(np.array(v, float), 0) for o, v in fit.items()}
        print("  the segment's fit at 0.5 s, worst object " + " / ".join(
            f"{p} {100 * v:.2g} %" for p, v in zip(est, np.nanmax(list(fmed.values()), 0))) + "; per object "
            + ", ".join(f"{o} " + " / ".join(f"{100 * v:.2g}" for v in m) for o, m in fmed.items()))
    for i, p in enumerate(est):
        b = {o: 0.674 * np.nanmedian(np.array(v, float)[:, i]) for o, v in bnd.items()}
        print(f"  {p} at 0.5 s, error / 0.674 bound std [%]: "
              + ", ".join(f"{o} {100 * med[o][i]:.2g} / {100 * b[o]:.2g}" for o in med))


if __name__ == "__main__":
    main()
