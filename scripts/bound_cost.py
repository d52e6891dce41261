"""The output-error estimator's cost per seed-sample with 8 seeds (issue 30's bench key
output_error_arm_us_per_seed_step), in CPU time (process_time: the machine is shared, and wall time
counts the other agents' load), beside the physics floor measured in the same minute: each seed's
1 + n_theta members stepped once per sample and nothing else. Best of ``--repeats`` passes
over 0.5 s holds (the machine is shared: the best pass is the least disturbed), realistic noise.

With --rigid, the arm's payload with shape (estimate="rigid": six linear parameters, 11 members) on
the shaped holds of scripts/bound_rigid_table.py.

    .venv/bin/python scripts/bound_cost.py [--model arm|cart] [--seeds 8] [--repeats 5] [--seconds 0.5] [--rigid]
"""
from __future__ import annotations

import argparse
import time

import bound_efficiency as be
import bound_rigid_table as brt
import numpy as np

from manip.estimators import bound
from manip.estimators.output_error import OutputError
from manip.physics import sensors


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default="arm", choices=("arm", "cart"))
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=0.5)
    ap.add_argument("--rigid", action="store_true", help="the arm's payload with shape (estimate='rigid')")
    args = ap.parse_args()
    spec = sensors.parse("realistic", args.model)
    if args.rigid:
        _, pay, q0, qd0, u = brt.shaped_holds(5, 2, [0], 31)
        pay, q0, qd0, u = (a[:args.seeds, :int(round(args.seconds / 0.002))] if a.ndim == 3 else a[:args.seeds]
                           for a in (pay, q0, qd0, u))
        q = np.stack([bound.replay(bound.replay_plant("arm", 1), pay[i:i + 1], q0[i:i + 1], qd0[i:i + 1],
                                   u[i:i + 1], np.zeros(1, np.int64))[0] for i in range(len(pay))])
        oe = OutputError(model="arm", n=len(pay), sigma=spec.q_error_std, estimate="rigid")
        known = np.zeros((len(pay), 6))
    else:
        names, pay, q0, qd0, u, q = be.holds(args.model, [0, 1], args.seconds)
        pay, q0, qd0, u, q = (a[:args.seeds] for a in (pay, q0, qd0, u, q))
        oe = OutputError(model=args.model, n=len(pay), sigma=spec.q_error_std)
        known = np.where(np.isin(np.arange(3), oe.cfg.est), 0.0, pay)
    rng = np.random.default_rng(0)
    be.run(oe, be.measure(q, spec, rng), u, q[:, 0], qd0, known, [1])  # compiled, warm
    best, best_floor, steps = np.inf, np.inf, 0.0
    for _ in range(args.repeats):
        y = be.measure(q, spec, rng)
        oe.reset(q0=y[:, 0], qd0=qd0 + 0.1, qd0_std=0.5, known=known)
        t = time.process_time()
        oe.update_many(u, y[:, 1:])
        best = min(best, time.process_time() - t)
        steps = oe.replays[:, 1].mean() / u.shape[1]
        best_floor = min(best_floor, be.physics_floor(oe, u) * len(pay) * u.shape[1])
    per = 1e6 / (len(pay) * u.shape[1])
    R = oe.plants[0].n
    print(f"{args.model}{' rigid' if args.rigid else ''}, {len(pay)} seeds, {u.shape[1]} samples, best of "
          f"{args.repeats}: {best * per:.1f} us per seed-sample of CPU time (OutputError.update_many: a compiled loop "
          f"over the samples); floor ({R} members stepped once per sample) {best_floor * per:.1f} us; ratio "
          f"{best / best_floor:.2f}; replay member-steps per sample {steps:.1f}")


if __name__ == "__main__":
    main()
