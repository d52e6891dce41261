"""The output-error estimator (manip.estimators.output_error) against the bound
(manip.estimators.bound) on simulated holds: the efficiency ratio median |error| / (0.674 x median
bound std) per object and parameter at 0.1, 0.25, 0.5 (and 1) s after the switch, pooled (the
median over objects), and the estimator's cost per seed-sample. Beside it, unclipped, and with each
error divided by its own hold's bound before the median (1 for an efficient estimator however
different the holds' bounds are; the issue's ratio divides medians, which holds of very different
bounds pull away from 1).

Each hold: one of the experiment's test objects on the desired trajectory of a root seed, the
switch at its start, PD feedback plus the bare arm's feedforward on the exact state
(bound.proxy_hold), so that the command does not depend on the noise and the bound is exactly that
of the hold. Measured q: the true q plus white noise (``realistic``: 3e-5 rad arm, 1e-4 m cart) or
rounded to the encoder's count (``encoder``; its bound with count / sqrt 12 is a reference, not a
strict limit). The estimator is reset at the switch with q0 = the measured q there (std sigma),
q0' = the true value plus an error of 0.1 (std 0.5) and the payload's prior the middle of the
ranges (std range / sqrt 12); it is given the switch time.

    .venv/bin/python scripts/bound_efficiency.py [--model arm|cart] [--sensing realistic|encoder]
        [--draws 8] [--seeds 0,1,2] [--seconds 0.5] [--tau T] [--budget B] [--feedback exact|measured]
"""
from __future__ import annotations

import argparse
import time

import numba
import numpy as np

from manip.estimators import bound
from manip.estimators.output_error import OutputError
from manip.estimators.output_error_members import step_members
from manip.physics import sensors, twolink
from manip.physics.feedback import GAINS
from manip.physics.plant import Plant
from manip.physics.trajectory import DEFAULT_SPECS, POS, VEL, OUTrajectory

OBJECTS = {
    "arm": {"alpha": (1, 2, 8), "beta": (5, 7, 4), "gamma": (8, 3, 1), "alpha'": (2, 3, 7), "beta'": (4, 6, 5),
            "gamma'": (9, 2, 2)},
    "cart": {"m1": (1, 0, 0), "m2": (2, 0, 0), "m4.5": (4.5, 0, 0), "m5": (5, 0, 0), "m6.5": (6.5, 0, 0),
             "m8": (8, 0, 0), "m9": (9, 0, 0)},
}
PROBES = (0.1, 0.25, 0.5, 1.0)


def holds(model: str, seeds, seconds: float):
    """(names, payloads (H, 3), q0, qd0 (H, nd), u (H, T, nd), q (H, T + 1, nd) the true q)."""
    names, pay, rows = [], [], []
    for s in seeds:
        for name, p in OBJECTS[model].items():
            names.append(name)
            pay.append(p)
            rows.append(bound.proxy_hold(model, p, seconds, seed=s))
    pay = np.array(pay, float)
    q0, qd0, u = (np.array([r[i] for r in rows]) for i in range(3))
    q = np.stack([bound.replay(bound.replay_plant(model, 1), pay[i:i + 1], q0[i:i + 1], qd0[i:i + 1], u[i:i + 1],
                               np.zeros(1, np.int64))[0] for i in range(len(pay))])
    return names, pay, q0, qd0, u, q


def measure(q: np.ndarray, spec: sensors.SensorSpec, rng) -> np.ndarray:
    """The measured q: white noise of the setting's q std, or the encoder's rounding."""
    if spec.encoder:
        return spec.count * np.rint(q / spec.count)
    return q + spec.std[0] * rng.standard_normal(q.shape)


def closed_loop(model: str, pay: np.ndarray, seeds, seconds: float, spec: sensors.SensorSpec, rng):
    """The holds of ``holds`` (same objects, trajectories, switch) with PD feedback on the measured
    state: q measured as ``measure`` does, q' with the setting's white noise (realistic) or the
    encoder's filtered difference (sensors.derive's form). The command now depends on the noise.
    Returns (q0, qd0, u (H, T, nd), q, y (H, T + 1, nd))."""
    H, dt = len(pay), 0.002
    T = int(round(seconds / dt))
    xd = np.stack([OUTrajectory(DEFAULT_SPECS[model], dt, [bound.trajectory_rng(s)]).sample(T)[0]
                   for s in seeds for _ in OBJECTS[model]])  # (H, T, nd, 3)
    plant = Plant(model, H)
    ff = (twolink.arm_inverse_dynamics(xd[..., POS], xd[..., VEL], xd[..., 0], twolink.arm_params(plant.model))
          if model == "arm" else np.zeros(xd.shape[:3]))
    kp, kd = (np.asarray(g, float) for g in GAINS[model])
    plant.set_payloads(pay)
    plant.reset(xd[:, 0, :, POS], xd[:, 0, :, VEL])
    q, y, u = np.empty((H, T + 1, plant.ndof)), np.empty((H, T + 1, plant.ndof)), np.empty((H, T, plant.ndof))
    q0, qd0 = plant.qpos.copy(), plant.qvel.copy()
    alpha = dt / (sensors.DERIVATIVE_TAU + dt)
    v = np.zeros((H, plant.ndof))
    for k in range(T + 1):
        q[:, k] = plant.qpos
        y[:, k] = measure(plant.qpos, spec, rng)
        if spec.encoder:
            v = v + alpha * ((y[:, k] - y[:, k - 1]) / dt - v) if k else np.zeros_like(v)
        else:
            v = plant.qvel + spec.std[1] * rng.standard_normal(v.shape)
        if k < T:
            u[:, k] = ff[:, k] + kp * (xd[:, k, :, POS] - y[:, k]) + kd * (xd[:, k, :, VEL] - v)
            plant.step(u[:, k])
    return q0, qd0, u, q, y


def run(oe: OutputError, y, u, q0_prior, qd0_prior, known, probes_n):
    """Estimates (H, n_probe, P) at the probe samples, raw (unclipped) too, and the update time [s]."""
    H, T = u.shape[:2]
    oe.reset(q0=q0_prior, qd0=qd0_prior, qd0_std=0.5, known=known)
    out = np.empty((H, len(probes_n), oe.P))
    raw = np.empty_like(out)
    wall, k = 0.0, 0
    for i, n in enumerate(probes_n):  # blocks of samples up to each probe (compiled), then the raw step
        t = time.process_time()
        est = oe.update_many(u[:, k:n], y[:, k + 1:n + 1]) if n > k else oe.estimate[:, None]
        wall += time.process_time() - t
        out[:, i] = est[:, -1]
        raw[:, i] = oe.st.ref[:, :oe.P] + oe.st.scale[:, :oe.P] * oe.st.z[:, :oe.P]
        k = n
    if k < T:
        t = time.process_time()
        oe.update_many(u[:, k:], y[:, k + 1:])
        wall += time.process_time() - t
    return out, raw, wall


@numba.njit(cache=True)
def _physics_only(step, m_ptrs, d_ptrs, reps, u):
    """Each seed's replica stepped once per sample through u (N, T, nd): the extension's physics alone."""
    for k in range(u.shape[1]):
        for s in range(u.shape[0]):
            step_members(step, m_ptrs[s], d_ptrs[s], reps[s], u[s, k])


def physics_floor(oe: OutputError, u, clock=time.process_time) -> float:
    """[s] of CPU per seed-sample of stepping each seed's 1 + n_theta members once (no estimation),
    the best of 3."""
    args = oe.kernel_args()
    _physics_only(args[0], args[2], args[3], args[4], u[:, :2])
    best = np.inf
    for _ in range(3):
        t = clock()
        _physics_only(args[0], args[2], args[3], args[4], u)
        best = min(best, clock() - t)
    return best / (u.shape[0] * u.shape[1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default="arm", choices=("arm", "cart"))
    ap.add_argument("--sensing", default="realistic")
    ap.add_argument("--draws", type=int, default=8)
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--seconds", type=float, default=0.5)
    ap.add_argument("--tau", type=float, default=None, help="OutputError's tau (default its TAU)")
    ap.add_argument("--budget", type=float, default=None, help="OutputError's budget (default its BUDGET)")
    ap.add_argument("--feedback", default="exact", choices=("exact", "measured"),
                    help="PD on the exact state (the bound is the proxy hold's) or on the measured one (each draw "
                         "its own command and bound)")
    args = ap.parse_args()
    model, spec = args.model, sensors.parse(args.sensing, args.model)
    sigma = spec.q_error_std
    est = bound.ESTIMATED[model]
    pnames = [bound.PARAMS[j] for j in est]
    seeds = [int(s) for s in args.seeds.split(",")]
    names, pay, q0, qd0, u, q = holds(model, seeds, args.seconds)
    probes = [t for t in PROBES if t <= args.seconds + 1e-12]
    n = bound.probe_samples(probes, 0.002, u.shape[1])
    std = bound.hold_bounds(model=model, payloads=pay, q0=q0, qd0=qd0, u=u, sigma=sigma, probes=probes)
    opts = {k: v for k, v in (("tau", args.tau), ("budget", args.budget)) if v is not None}
    oe = OutputError(model=model, n=len(pay), sigma=sigma, **opts)
    rng = np.random.default_rng(12345)
    known = np.where(np.isin(np.arange(3), est), 0.0, pay)
    errs, raws, wall = [], [], 0.0
    run(oe, measure(q, spec, rng), u, q[:, 0], qd0, known, n)  # compile
    stds = []
    for _ in range(args.draws):
        if args.feedback == "measured":
            q0, qd0, u, q, y = closed_loop(model, pay, seeds, args.seconds, spec, rng)
            std = bound.hold_bounds(model=model, payloads=pay, q0=q0, qd0=qd0, u=u, sigma=sigma, probes=probes)
        else:
            y = measure(q, spec, rng)
        stds.append(std)
        e, r, w = run(oe, y, u, y[:, 0], qd0 + 0.1 * np.sign(rng.standard_normal(qd0.shape)), known, n)
        errs.append(np.abs(e - pay[:, None, est]) / pay[:, None, est])
        raws.append(np.abs(r - pay[:, None, est]) / pay[:, None, est])
        wall += w
    errs, raws = np.stack(errs, 1), np.stack(raws, 1)  # (H, draws, n_probe, P)
    std_d = np.stack(stds, 1)  # (H, draws, n_probe, P): each draw's own bound
    per = wall / (args.draws * len(pay) * u.shape[1])
    floor = physics_floor(oe, u)
    R = oe.plants[0].n
    print(f"{model}, {args.sensing} (sigma {sigma:.3g}), {len(pay)} holds x {args.draws} draws, "
          f"{u.shape[1]} samples: {1e6 * per:.1f} us CPU per seed-sample (N = {len(pay)} seeds; stepping the {R} "
          f"members once per sample alone: {1e6 * floor:.1f} us, so {per / floor:.2f}x that), replays per hold "
          f"{oe.replays[:, 0].mean():.1f}, replay member-steps per sample {oe.replays[:, 1].mean() / u.shape[1]:.1f}")
    objs = list(OBJECTS[model])
    for i, t in enumerate(probes):
        print(f"  {t:.2f} s after the switch: ratio median|error| / (0.674 median bound) with the estimate clipped "
              "[unclipped; unclipped with each error over its own hold's bound]")
        ratios = []
        for o in objs:
            sel = [h for h, nm in enumerate(names) if nm == o]
            med_e = np.median(errs[sel, :, i].reshape(-1, len(est)), axis=0)
            med_r = np.median(raws[sel, :, i].reshape(-1, len(est)), axis=0)
            med_b = np.median(std_d[sel, :, i].reshape(-1, len(est)), axis=0)
            per_hold = np.median((raws[sel, :, i] / std_d[sel, :, i]).reshape(-1, len(est)), axis=0) / 0.674
            ratios.append((med_e / (0.674 * med_b), med_r / (0.674 * med_b), per_hold))
            print(f"    {o:7}" + "".join(
                f"  {pn} {ratios[-1][0][j]:5.2f} [{ratios[-1][1][j]:5.2f}; {per_hold[j]:4.2f}] "
                f"(err {100 * med_e[j]:.3g} %, bound {100 * med_b[j]:.3g} %)" for j, pn in enumerate(pnames)))
        pooled = [np.median(np.array([r[c] for r in ratios]), axis=0) for c in range(3)]
        print("    pooled " + "  ".join(f"{pn} {pooled[0][j]:.2f} [{pooled[1][j]:.2f}; {pooled[2][j]:.2f}]"
                                        for j, pn in enumerate(pnames)))


if __name__ == "__main__":
    main()
