#!/usr/bin/env python3
"""anchor_shift.py RUN: is a structured run's spring expert off in its shape or in where its
spring is slack? Per seed, on the trajectory psi_fit measures on (docs/learned-psi.md, "Under
noise, second pass"): K's expert against the analytic Psi_K after the best scale, and after the
best scale and a shift of the anchor (the regressor -J^_x^T, the derivative of Psi^_K by a shift
of x^_x), with that shift [mm]."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from manip.physics.trajectory import OUTrajectory
from manip.runs import folders
from manip.scheme2 import summary
from manip.scheme2.config import config_from_json
from manip.scheme2.loop import Scheme2


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a run folder of psi=structured")
    run = ap.parse_args().run
    ckpt = folders.load_checkpoint(run / "checkpoint.pt")
    cfg = config_from_json(json.loads(ckpt["config"])).resolved()
    if cfg.psi != "structured":
        raise SystemExit(f"{run}: psi={cfg.psi}, not structured")
    sim = Scheme2(cfg, folders.seed_sequences(cfg.seed, cfg.seeds)[0])
    sim.load_state_dict(ckpt["sim"])
    psi, learned = summary.psi_along_trajectory(sim)  # (N, T, P, nd)
    seqs = [np.random.SeedSequence(cfg.seed, spawn_key=(i, 3)) for i in range(sim.n)]  # as psi_along_trajectory
    xd = OUTrajectory(sim.spec, sim.dt, [np.random.default_rng(s) for s in seqs]).sample(summary.FIT_STEPS)
    with torch.no_grad():
        J = sim.kinematics.tip(torch.from_numpy(np.ascontiguousarray(xd[..., 2].transpose(1, 0, 2))))[1]
    shift = (-J[..., 0, :] * sim.kinematics.scale[:, 2, None]).numpy().transpose(1, 0, 2)  # (N, T, nd)
    k = cfg.estimate.index("K")
    for m in range(sim.n):
        a, b = learned[m, :, k].ravel(), psi[m, :, k].ravel()
        c = a @ b / (a @ a)
        A = np.stack([a, shift[m].ravel()], 1)
        coef = np.linalg.lstsq(A, b, rcond=None)[0]
        alone = np.linalg.norm(c * a - b) / np.linalg.norm(b)
        print(f"seed {m}: K's expert {alone:.4f} from Psi after the best scale, "
              f"{np.linalg.norm(A @ coef - b) / np.linalg.norm(b):.4f} with the anchor shifted by "
              f"{1000 * coef[1] / coef[0]:.1f} mm")


if __name__ == "__main__":
    main()
