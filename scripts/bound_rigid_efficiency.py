"""The output-error estimator of a payload with shape (OutputError(estimate="rigid"): the six linear
parameters M, M cx, M cy, I, B, K) against its bound (bound.hold_bounds_rigid) on shaped holds (issue
31): the efficiency ratio median |error| / (0.674 median bound std) per parameter of the report (M, I,
B, K relative; cx, cy [m], cx = M cx / M of the estimate) at 0.25, 0.5 and 1 s after the switch, pooled
(the median over objects of each object's ratio; beside it, with each error divided by its own hold's
bound before the median, as scripts/bound_efficiency.py prints: 1 for an efficient estimator however
different the holds' bounds), and the cost per seed-sample.

The holds are those of scripts/bound_rigid_table.py (objects x shapes x root seeds, PD plus the bare arm's
feedforward on the exact state, bound.proxy_hold, so that the bound is exactly that of the hold); measured
q: the true q plus white noise (``realistic``, 3e-5 rad). The estimator is reset at the switch as in
scripts/bound_efficiency.py (q0 the measured q, std sigma; q0' off by 0.1 rad/s, std 0.5; the payload's
prior the middle of the ranges, std range / sqrt 12). With --exact, the noise-free error instead.

    .venv/bin/python scripts/bound_rigid_efficiency.py [--draws 4] [--objects 5] [--shapes 2] [--seeds 0,1,2]
        [--exact] [--tau T] [--budget B]
"""
from __future__ import annotations

import argparse

import bound_efficiency as be
import bound_rigid_table as brt
import numpy as np

from manip.estimators import bound
from manip.estimators.output_error import OutputError
from manip.physics import sensors
from manip.physics.payloads import physical_of, rigid_params_of

PROBES = (0.1, 0.25, 0.5, 1.0)


def report_errors(est: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """(..., 6) of bound.RIGID_REPORT: |error| of M, I, B, K relative, of cx, cy [m], for estimates est
    (H, ..., 6) of the linear parameters of payloads rows (H, 6) physical."""
    theta = rigid_params_of(rows).reshape(len(rows), *(1,) * (est.ndim - 2), 6)
    e, t = physical_of(est), physical_of(theta)  # (M, B, K, cx, cy, I_com)
    rel = np.abs(est - theta) / np.abs(theta)
    return np.stack([rel[..., 0], np.abs(e[..., 3] - t[..., 3]), np.abs(e[..., 4] - t[..., 4]), rel[..., 3],
                     rel[..., 4], rel[..., 5]], -1)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--draws", type=int, default=4)
    ap.add_argument("--objects", type=int, default=5)
    ap.add_argument("--shapes", type=int, default=2)
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--shape-seed", type=int, default=31)
    ap.add_argument("--exact", action="store_true", help="noise-free: the largest error at each probe")
    ap.add_argument("--tau", type=float, default=None)
    ap.add_argument("--budget", type=float, default=None)
    args = ap.parse_args()
    spec = sensors.parse("off" if args.exact else "realistic", "arm")
    sigma = spec.q_error_std
    names, rows, q0, qd0, u = brt.shaped_holds(args.objects, args.shapes, [int(s) for s in args.seeds.split(",")],
                                               args.shape_seed)
    q = np.stack([bound.replay(bound.replay_plant("arm", 1), rows[i:i + 1], q0[i:i + 1], qd0[i:i + 1], u[i:i + 1],
                               np.zeros(1, np.int64))[0] for i in range(len(rows))])
    n = bound.probe_samples(PROBES, 0.002, u.shape[1])
    opts = {k: v for k, v in (("tau", args.tau), ("budget", args.budget)) if v is not None}
    oe = OutputError(model="arm", n=len(rows), sigma=sigma, estimate="rigid", **opts)
    rng = np.random.default_rng(12345)
    known = np.zeros((len(rows), 6))
    be.run(oe, be.measure(q, spec, rng), u, q[:, 0], qd0, known, n[:1])  # compile
    errs, wall = [], 0.0
    for _ in range(1 if args.exact else args.draws):
        y = q if args.exact else be.measure(q, spec, rng)
        e, _, w = be.run(oe, y, u, y[:, 0], qd0 + 0.1 * np.sign(rng.standard_normal(qd0.shape)), known, n)
        errs.append(report_errors(e, rows))
        wall += w
    errs = np.stack(errs, 1)  # (H, draws, n_probe, 6)
    per = wall / (errs.shape[1] * len(rows) * u.shape[1])
    print(f"arm, {'exact' if args.exact else 'realistic'} (sigma {sigma:.3g}), {len(rows)} shaped holds x "
          f"{errs.shape[1]} draws: {1e6 * per:.1f} us CPU per seed-sample (N = {len(rows)} seeds, {oe.plants[0].n} "
          f"members), replays per hold {oe.replays[:, 0].mean():.1f}, replay member-steps per sample "
          f"{oe.replays[:, 1].mean() / u.shape[1]:.1f}, lost {int(oe.lost.sum())}")
    cols = bound.RIGID_REPORT
    unit = [(100, "%") if c in ("M", "I", "B", "K") else (1e3, "mm") for c in cols]
    if args.exact:
        for i, t in enumerate(PROBES):
            print(f"  {t:.2f} s: largest error " + "  ".join(f"{c} {errs[:, 0, i, j].max():.2g}"
                                                          + (" m" if s == 1e3 else "") for j, (c, (s, _))
                                                          in enumerate(zip(cols, unit))))
        return
    std = bound.hold_bounds_rigid(payloads=rows, q0=q0, qd0=qd0, u=u, sigma=sigma, probes=PROBES)
    objs = sorted({nm.split("/")[0] for nm in names}, key=[nm.split("/")[0] for nm in names].index)
    for i, t in enumerate(PROBES):
        ratios, own = [], []
        for o in objs:
            sel = [h for h, nm in enumerate(names) if nm.split("/")[0] == o]
            med_e = np.median(errs[sel, :, i].reshape(-1, 6), axis=0)
            med_b = np.median(std[sel, i], axis=0)
            ratios.append(med_e / (0.674 * med_b))
            own.append(np.median((errs[sel, :, i] / std[sel, None, i]).reshape(-1, 6), axis=0) / 0.674)
        pooled, pooled_own = np.median(np.array(ratios), axis=0), np.median(np.array(own), axis=0)
        med_e, med_b = np.median(errs[:, :, i].reshape(-1, 6), axis=0), np.median(std[:, i], axis=0)
        print(f"  {t:.2f} s: pooled ratio [each error over its own hold's bound] " + "  ".join(
            f"{c} {r:.2f} [{r_own:.2f}]" for c, r, r_own in zip(cols, pooled, pooled_own)))
        print("          median error (bound) " + "  ".join(f"{c} {s * e:.3g} ({s * b:.3g}) {un}" for c, e, b, (s, un)
                                                        in zip(cols, med_e, med_b, unit)))


if __name__ == "__main__":
    main()
