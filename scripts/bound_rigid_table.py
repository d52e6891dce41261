"""Issue 31's table: the Cramer-Rao bound of a payload with shape (manip.estimators.bound.hold_bounds_rigid:
the six linear parameters M, M cx, M cy, I, B, K and the switch state unknown, the measured q alone under
``realistic`` noise) on the proxy hold of `manip bound` (PD plus the bare arm's feedforward on the exact
state, the switch at the trajectory's start), median and worst over objects x shapes x trajectories (root
seeds): M, I (about the hand's axis), B, K relative, cx, cy in mm by the delta method. Shapes: cx, cy uniform
in COM_RANGE (+-8 cm), the radius of gyration uniform in 5-10 cm (I_com = M k^2), drawn per object from
``--shape-seed``. Beside it, the same objects as point masses (M, B, K alone) and the same shaped holds with
the shape known (M, B, K alone).

    .venv/bin/python scripts/bound_rigid_table.py [--objects 5] [--shapes 2] [--seeds 0,1,2] [--sigma 3e-5]
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from manip.estimators import bound
from manip.physics.payloads import COM_RANGE

OBJECTS = {"alpha": (1, 2, 8), "beta": (5, 7, 4), "gamma": (8, 3, 1), "alpha'": (2, 3, 7), "beta'": (4, 6, 5),
           "gamma'": (9, 2, 2)}  # estimation-arm's in-range test objects
GYRATION = (0.05, 0.10)  # [m] the experiments' test objects' radius of gyration
PROBES = (0.1, 0.25, 0.5, 1.0)


def shaped_holds(n_obj: int, n_shapes: int, seeds, shape_seed: int):
    """(names, rows (H, 6) of (M, B, K, cx, cy, I_com), q0, qd0 (H, 2), u (H, T, 2)): every object x
    shape x trajectory, 1 s holds."""
    rng = np.random.default_rng(shape_seed)
    names, rows = [], []
    for name, (M, B, K) in list(OBJECTS.items())[:n_obj]:
        for j in range(n_shapes):
            cx, cy = rng.uniform(*COM_RANGE, size=2)
            k = rng.uniform(*GYRATION)
            names.append(f"{name}/{j}")
            rows.append((M, B, K, cx, cy, M * k * k))
    holds = [(n, r, *bound.proxy_hold("arm", r, PROBES[-1], seed=s)) for s in seeds for n, r in zip(names, rows)]
    q0, qd0, u = (np.array([h[i] for h in holds]) for i in (2, 3, 4))
    return [h[0] for h in holds], np.array([h[1] for h in holds], float), q0, qd0, u


def show(title: str, names, std, scale) -> None:
    """Median (worst) over holds per probe: std (H, n_probe, P), scaled for print (% or mm)."""
    print(title)
    for a, t in enumerate(PROBES):
        med, worst = np.median(std[:, a], axis=0), np.max(std[:, a], axis=0)
        print(f"  {t:4.2f} s  " + "  ".join(f"{n} {s * m:.3g} ({s * w:.3g}){' mm' if s == 1e3 else ' %'}"
                                           for n, s, m, w in zip(names, scale, med, worst)))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--objects", type=int, default=5)
    ap.add_argument("--shapes", type=int, default=2)
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--sigma", type=float, default=3e-5)
    ap.add_argument("--shape-seed", type=int, default=31)
    args = ap.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    names, rows, q0, qd0, u = shaped_holds(args.objects, args.shapes, seeds, args.shape_seed)
    kw = dict(q0=q0, qd0=qd0, u=u, sigma=args.sigma, probes=PROBES)
    t = time.perf_counter()
    rigid = bound.hold_bounds_rigid(payloads=rows, **kw)
    wall = (time.perf_counter() - t) / len(rows)
    print(f"arm, sigma {args.sigma:g}, {len(rows)} holds ({args.objects} objects x {args.shapes} shapes x seeds "
          f"{seeds}), 1 s each: {wall * 1e3:.0f} ms per hold")
    scale = [100 if n in ("M", "I", "B", "K") else 1e3 for n in bound.RIGID_REPORT]
    show("with shape, six linear parameters unknown: median (worst)", bound.RIGID_REPORT, rigid, scale)
    known = bound.hold_bounds(model="arm", payloads=rows, estimate="MBK", **kw)
    show("with shape, the shape known (M, B, K unknown): median (worst)", bound.PARAMS, known, [100] * 3)
    per_seed = rows[:len(rows) // len(seeds)]
    p_holds = [bound.proxy_hold("arm", r[:3], PROBES[-1], seed=s) for s in seeds for r in per_seed]
    point = bound.hold_bounds(model="arm", payloads=rows[:, :3], q0=np.array([h[0] for h in p_holds]),
                              qd0=np.array([h[1] for h in p_holds]), u=np.array([h[2] for h in p_holds]),
                              sigma=args.sigma, probes=PROBES)
    show("the same objects as point masses (M, B, K unknown): median (worst)", bound.PARAMS, point, [100] * 3)


if __name__ == "__main__":
    main()
