"""The central-difference steps of manip.estimators.bound: the sensitivities d q_k / d theta of a
proxy hold (1 s) at each payload step (relative) and state step (rad, rad/s), their relative error
against the Richardson extrapolation of the two largest steps that are still in the smooth regime,
and the bound at 0.5 s that each step gives.

    .venv/bin/python scripts/bound_steps.py [--model arm|cart]
"""
from __future__ import annotations

import argparse

import numpy as np

from manip.estimators import bound

OBJECTS = {"arm": {"alpha": (1, 2, 8), "gamma": (8, 3, 1)}, "cart": {"m1": (1, 0, 0), "m9": (9, 0, 0)}}
SIGMA = {"arm": 3e-5, "cart": 1e-4}


def column_error(S: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Relative error of each column of S (T+1, nd, n_theta) against ref: ||S - ref|| / ||ref||."""
    n = S.shape[-1]
    return np.linalg.norm((S - ref).reshape(-1, n), axis=0) / np.linalg.norm(ref.reshape(-1, n), axis=0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default="arm", choices=("arm", "cart"))
    args = ap.parse_args()
    model = args.model
    est = bound.ESTIMATED[model]
    names = bound.theta_names(model)
    steps = [1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8]
    for obj, p in OBJECTS[model].items():
        q0, qd0, u = bound.proxy_hold(model, p, 1.0)
        S = {h: bound.sensitivities(model, np.array([p], float), q0[None], qd0[None], u[None], est,
                                    rel_step=h, state_step=h)[0] for h in steps}
        # central differences: error ~ h^2, so (4 S_{h/2} - S_h) / 3 ... with steps 10x apart:
        # (100 S_small - S_big) / 99
        ref = (100 * S[1e-3] - S[1e-2]) / 99
        print(f"{model} {obj} {p}: relative error of each column of S vs Richardson(1e-2, 1e-3)")
        print("  step   " + " ".join(f"{n:>9}" for n in names) + "   bound at 0.5 s (relative std)")
        n = bound.probe_samples([0.5], 0.002, u.shape[0])
        for h in steps:
            err = column_error(S[h], ref)
            std = bound.marginal_std(bound.information(S[h][None], SIGMA[model], n), len(est))[0, 0]
            print(f"  {h:5.0e} " + " ".join(f"{e:9.1e}" for e in err) + "   " + " ".join(f"{s:.6e}" for s in std))
        for small, big in zip(steps[2:], steps[1:]):
            rel = column_error(S[small], S[big])
            print(f"  {small:5.0e} vs {big:5.0e}: " + " ".join(f"{e:9.1e}" for e in rel))


if __name__ == "__main__":
    main()
