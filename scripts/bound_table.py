"""The bound's table for the experiment's test objects on the proxy hold of `manip bound` (PD plus
the bare arm's feedforward on the exact state, the switch at the trajectory's start), median and
worst over objects and trajectories (root seeds), and its cost per hold, one hold at a time and
batched.

    .venv/bin/python scripts/bound_table.py [--model arm|cart] [--seeds 0,1,2] [--sigma 3e-5]
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from manip.estimators import bound

OBJECTS = {
    "arm": {"alpha": (1, 2, 8), "beta": (5, 7, 4), "gamma": (8, 3, 1), "alpha'": (2, 3, 7), "beta'": (4, 6, 5),
            "gamma'": (9, 2, 2)},
    "cart": {"m1": (1, 0, 0), "m2": (2, 0, 0), "m4.5": (4.5, 0, 0), "m5": (5, 0, 0), "m6.5": (6.5, 0, 0),
             "m8": (8, 0, 0), "m9": (9, 0, 0)},
}
SIGMA = {"arm": 3e-5, "cart": 1e-4}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default="arm", choices=("arm", "cart"))
    ap.add_argument("--seeds", default="0")
    ap.add_argument("--sigma", type=float, default=None)
    args = ap.parse_args()
    model, sigma = args.model, args.sigma or SIGMA[args.model]
    seeds = [int(s) for s in args.seeds.split(",")]
    names = [bound.PARAMS[j] for j in bound.ESTIMATED[model]]
    probes = bound.PROBES
    holds = [(o, s, *bound.proxy_hold(model, p, probes[-1], seed=s)) for s in seeds for o, p in OBJECTS[model].items()]
    pay = np.array([OBJECTS[model][h[0]] for h in holds], float)
    q0, qd0, u = (np.array([h[i] for h in holds]) for i in (2, 3, 4))
    bound.hold_bounds(model=model, payloads=pay[:1], q0=q0[:1], qd0=qd0[:1], u=u[:1], sigma=sigma)  # warm up
    t = time.perf_counter()
    one = [bound.hold_bounds(model=model, payloads=pay[i], q0=q0[i], qd0=qd0[i], u=u[i], sigma=sigma)
           for i in range(len(holds))]
    t_one = (time.perf_counter() - t) / len(holds)
    bound.hold_bounds(model=model, payloads=pay, q0=q0, qd0=qd0, u=u, sigma=sigma)  # the batched model built
    t = time.perf_counter()
    std = bound.hold_bounds(model=model, payloads=pay, q0=q0, qd0=qd0, u=u, sigma=sigma)
    t_batch = (time.perf_counter() - t) / len(holds)
    assert np.allclose(std, np.array(one), rtol=1e-10, equal_nan=True)
    print(f"{model}, sigma {sigma:g}, {len(holds)} holds ({len(OBJECTS[model])} objects x seeds {seeds}), "
          f"{u.shape[1]} steps each: {t_one * 1e3:.1f} ms per hold one at a time, {t_batch * 1e3:.1f} ms batched")
    print("per object (seed " + str(seeds[0]) + "), bound std relative to the value [%]:")
    print("  object   t [s]  " + "  ".join(f"{n:>9}" for n in names))
    for i, h in enumerate(holds[:len(OBJECTS[model])]):
        for a, t_p in enumerate(probes[1:], 1):
            print(f"  {h[0]:8} {t_p:5.2f}  " + "  ".join(f"{100 * v:9.4g}" for v in std[i, a]))
    print("median (worst) over holds [%]:")
    for a, t_p in enumerate(probes[1:], 1):
        med, worst = np.median(std[:, a], axis=0), np.max(std[:, a], axis=0)
        print(f"  {t_p:5.2f} s  " + "  ".join(f"{names[j]} {100 * med[j]:.3g} ({100 * worst[j]:.3g})"
                                             for j in range(len(names))))


if __name__ == "__main__":
    main()
