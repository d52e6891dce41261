"""The project's bound (manip.estimators.bound) against the tool a MuJoCo user would pick:
mujoco.sysid, which fits parameters offline by output-error least squares (`optimize`) and gives
confidence intervals from the Jacobian at its optimum (`calculate_intervals`).

The same holds (proxy holds of `manip bound`, 0.5 s), the same unknowns (the payload's estimated
parameters and the switch state q0, q0', the latter through a custom rollout that starts each
replay from the parameters' state), the same data (measured q_1 .. q_T; sysid's residual drops the
sample at the switch, so the bound is computed without it too, and with it beside). sysid's
half-width is turned into a std with the noise std given rather than estimated:
std = half-width / t_{n-p, 0.975} x (sigma / c) / s, with s its residual std estimate and c the
scale its residual is divided by (sysid divides each channel by ||measured|| / sqrt 2; per-sensor
weights make that one scale c for every joint, so that its residual stays white and equal).

Objects with shape (RIGID_HOLDS, issue 31): sysid fits the physical parameters (M, B, K, the centre of mass,
I_com) and its covariance gives issue 31's report by the delta method (sysid_rigid); the bound's is
hold_bounds_rigid's (the six linear parameters). Measured: within 2.2 %; the output-error estimate at 0.5 s
within 0.4 bound stds of sysid's on beta-s and gamma-s, but up to 5 on alpha'-s (its centre of mass near the
range's edge, the estimate clipped there until late): fully converged (tau 0.01, 13x the replays) 0.2.

Needs the mujoco[sysid] extra (scipy, absl-py, ...). Prints both stds, their ratio, sysid's
estimate's distance from the truth in bound stds, the output-error rung's estimate at the end of the
hold against sysid's (in bound stds), and the wall times.

    .venv/bin/python scripts/bound_sysid.py [--noise-seed 0]
"""
from __future__ import annotations

import argparse
import io
import logging
import time

import mujoco
import numpy as np

from manip.estimators import bound
from manip.estimators.output_error import OutputError
from manip.physics.payloads import physical_of, rigid_params_of
from manip.physics.plant import load_spec, model_info

HOLDS = {"arm": {"alpha": (1, 2, 8), "gamma": (8, 3, 1), "beta'": (4, 6, 5)},
         "cart": {"m1": (1, 0, 0), "m5": (5, 0, 0), "m9": (9, 0, 0)}}
# objects with shape (issue 31): (M, B, K, cx, cy, I_com), the radius of gyration 5-10 cm
RIGID_HOLDS = {"beta-s": (5, 7, 4, 0.05, -0.03, 5 * 0.07**2), "alpha'-s": (2, 3, 7, -0.06, 0.0, 2 * 0.09**2),
               "gamma-s": (8, 3, 1, 0.0, 0.07, 8 * 0.05**2)}
SIGMA = {"arm": 3e-5, "cart": 1e-4}
SECONDS = 0.5


def measured(model: str, p, q0, qd0, u, sigma: float, rng) -> np.ndarray:
    """y (T + 1, nd): the replayed q of the true payload plus white noise of std sigma."""
    q = bound.replay(bound.replay_plant(model, 1), np.array([p], float), q0[None], qd0[None], u[None],
                     np.zeros(1, dtype=np.int64))[0]
    return q + sigma * rng.standard_normal(q.shape)


def sysid_problem(model: str, p, q0, qd0, u, y):
    """(ParameterDict, residual_fn, weights scale c) of sysid for one hold."""
    from mujoco import sysid

    info = model_info(model)
    spec = load_spec(model)
    est = bound.ESTIMATED[model]
    params = sysid.ParameterDict()

    def payload_modifier(j):
        def modify(s: mujoco.MjSpec, prm) -> None:
            v = float(prm.value[0])
            if j == 0:
                s.body("payload").mass = v
            elif info.spring is None:
                jnt = s.joint(info.joints[0])
                field = "damping" if j == 1 else "stiffness"
                vec = np.array(getattr(jnt, field), float)
                vec[0] = v
                setattr(jnt, field, vec)
            else:
                act = s.actuator(info.spring)
                bp = np.array(act.biasprm, float)
                bp[2 if j == 1 else 1] = -v
                act.biasprm = bp
        return modify

    for j in range(3):  # the known ones frozen at their values (the file's are alpha's)
        name = bound.PARAMS[j]
        params.add(sysid.Parameter(name, p[j], 0.2 * p[j], 5 * p[j] + 1e-9, frozen=j not in est,
                                   modifier=payload_modifier(j)))
    if len(p) == 6:  # a shape (the arm): its centre of mass and inertia, physical, as Plant sets them
        def set_com(s: mujoco.MjSpec, prm) -> None:
            s.body("payload").ipos = [float(prm.value[0]), float(prm.value[1]), 0.0]

        def set_inertia(s: mujoco.MjSpec, prm) -> None:
            v = float(prm.value[0])
            s.body("payload").inertia = [v / 2, v / 2, v]
        params.add(sysid.Parameter("com", np.array(p[3:5], float), np.array(p[3:5]) - 0.1, np.array(p[3:5]) + 0.1,
                                   modifier=set_com))
        params.add(sysid.Parameter("I_com", p[5], 0.2 * p[5], 5 * p[5], modifier=set_inertia))
    params.add(sysid.Parameter("q0", q0, q0 - 0.1, q0 + 0.1))
    params.add(sysid.Parameter("qd0", qd0, qd0 - 1.0, qd0 + 1.0))
    m0 = spec.compile()
    T, nd = u.shape
    times = np.arange(T + 1) * m0.opt.timestep
    ctrl = np.zeros((T + 1, m0.nu))
    ctrl[:T, :nd] = u
    names = [f"{j}_qpos" for j in info.joints]
    smap = {n: (sysid.SignalType.MjStateQPos, np.array([i])) for i, n in enumerate(names)}
    control = sysid.TimeSeries(times, ctrl)
    sensordata = sysid.TimeSeries(times, y, smap)
    x0 = sysid.create_initial_state(m0, q0, qd0)
    seqs = [sysid.ModelSequences(model, spec, "hold", x0, control, sensordata, allow_missing_sensors=True)]

    def rollout(models, datas, control_signal, initial_states, param_dicts, rollout_signal_mapping,
                rollout_state_mapping, ctrl_mapping):
        states = [sysid.create_initial_state(mdl, pd["q0"].value, pd["qd0"].value)
                  for mdl, pd in zip(models, param_dicts)]
        return sysid.sysid_rollout(models, datas, control_signal, states, rollout_signal_mapping,
                                   rollout_state_mapping, ctrl_mapping)

    c = np.linalg.norm(y[1:], axis=0) / np.sqrt(2)  # sysid's normalisation of each channel
    weights = c / c[0]                              # ... undone but for one common scale c[0]
    fn = sysid.build_residual_fn(models_sequences=seqs, custom_rollout=rollout, resample_true=False,
                                 sensor_weights=weights, n_threads=1)
    return params, fn, float(c[0])


def sysid_std(model: str, p, q0, qd0, u, y, sigma: float):
    """sysid's fit and its intervals turned into stds (module doc): (estimate, std) of the payload's
    estimated parameters, relative to their true values."""
    from mujoco import sysid
    from scipy import special

    params, fn, c = sysid_problem(model, p, q0, qd0, u, y)
    opt, res = sysid.optimize(params, fn, optimizer="mujoco", verbose=False, output=io.StringIO())
    r = fn(opt.as_vector(), opt)[0]
    J = res.jac
    _, half = sysid.calculate_intervals(r, J)
    rr = np.concatenate(r)
    dof = rr.size - J.shape[1]
    s = np.sqrt(rr @ rr / dof)
    std = half / special.stdtrit(dof, 0.975) * (sigma / c) / s
    P = len(bound.ESTIMATED[model])
    pe = np.array(p, float)[list(bound.ESTIMATED[model])]
    return opt.as_vector()[:P], std[:P] / pe


def sysid_rigid(p, q0, qd0, u, y, sigma: float):
    """sysid's fit of a shaped arm payload p = (M, B, K, cx, cy, I_com), physical (its parameters M, B, K,
    the centre of mass, I_com and the switch state), and its covariance (calculate_intervals' Sigma_X,
    turned to the noise std given as sysid_std does) in issue 31's report (bound.RIGID_REPORT): M, I,
    B, K relative, cx, cy [m], I = I_com + M (cx^2 + cy^2) by the delta method. Returns (estimate (6,)
    physical, std (6,))."""
    from mujoco import sysid

    params, fn, c = sysid_problem("arm", p, q0, qd0, u, y)
    opt, res = sysid.optimize(params, fn, optimizer="mujoco", verbose=False, output=io.StringIO())
    r = fn(opt.as_vector(), opt)[0]
    cov, _ = sysid.calculate_intervals(r, res.jac)
    rr = np.concatenate(r)
    cov = cov * (sigma / c) ** 2 / (rr @ rr / (rr.size - res.jac.shape[1]))  # order M, B, K, cx, cy, I_com, ...
    x = opt.as_vector()
    M, B, K, cx, cy, _ = x[:6]
    g = np.zeros(len(x))
    g[[0, 3, 4, 5]] = cx * cx + cy * cy, 2 * M * cx, 2 * M * cy, 1.0  # d I / d (M, cx, cy, I_com)
    inertia = p[5] + p[0] * (p[3] ** 2 + p[4] ** 2)
    d = np.sqrt(np.diag(cov))
    std = np.array([d[0] / p[0], d[3], d[4], np.sqrt(g @ cov @ g) / inertia, d[1] / p[1], d[2] / p[2]])
    return x[:6], std


def rigid_bound(p, q0, qd0, u, sigma: float) -> np.ndarray:
    """hold_bounds_rigid's report (6,) at the hold's end from the samples q_1 .. q_T (sysid's residual
    drops the switch's): bound.RIGID_REPORT."""
    est = tuple(range(6))
    S = bound.sensitivities("arm", np.array([p], float), q0[None], qd0[None], u[None], est, rigid=True)
    F = bound.information(S[:, 1:], sigma, [len(u) - 1])
    theta = rigid_params_of(np.array([p], float))
    unit = bound.rigid_units(theta)
    Cz, _ = bound.marginal_cov(F, 6)
    return bound.rigid_report(theta, Cz * unit[:, None, :, None] * unit[:, None, None, :])[0, 0]


def report_of(phys) -> np.ndarray:
    """Issue 31's reported values (bound.RIGID_REPORT) of a physical payload (M, B, K, cx, cy, I_com):
    (M, cx, cy, I, B, K) with I = I_com + M (cx^2 + cy^2)."""
    M, B, K, cx, cy, ic = phys
    return np.array([M, cx, cy, ic + M * (cx * cx + cy * cy), B, K])


def output_error_estimate(model: str, q0, qd0, u, y, sigma: float, rigid: bool = False) -> np.ndarray:
    """The output-error rung's estimate (P,) at the end of the hold: reset at the switch with the
    measured q there (std sigma) and the switch velocity off by 0.1 (std 0.5), every sample in turn.
    With ``rigid`` a shape's six linear parameters (M, M cx, M cy, I, B, K) in the experiments' ranges
    (DEFAULT_RIGID_RANGES: the prior is their middle; from the middle of ranges 2-10 times wider, one of
    RIGID_HOLDS is still 50 bound stds off at 0.5 s, the replays' credit spent on the first iterations)."""
    oe = OutputError(model=model, n=1, sigma=sigma, estimate="rigid") if rigid else \
        OutputError(model=model, n=1, sigma=sigma, ranges=[(0.1, 20.0)] * len(bound.ESTIMATED[model]))
    oe.reset(q0=y[0], qd0=qd0 + 0.1, qd0_std=0.5)
    for k in range(len(u)):
        oe.update(u[k][None], y[k + 1][None])
    return oe.estimate[0]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--noise-seed", type=int, default=0)
    args = ap.parse_args()
    logging.getLogger("absl").setLevel(logging.ERROR)
    rng = np.random.default_rng(args.noise_seed)
    worst = 0.0
    for model, holds in HOLDS.items():
        sigma = SIGMA[model]
        names = [bound.PARAMS[j] for j in bound.ESTIMATED[model]]
        for obj, p in holds.items():
            q0, qd0, u = bound.proxy_hold(model, p, SECONDS)
            y = measured(model, p, q0, qd0, u, sigma, rng)
            t = time.perf_counter()
            S = bound.sensitivities(model, np.array([p], float), q0[None], qd0[None], u[None], bound.ESTIMATED[model])
            T = u.shape[0]
            ours = bound.marginal_std(bound.information(S[:, 1:], sigma, [T - 1]), len(names))[0, 0]
            t_ours = time.perf_counter() - t
            with_q0 = bound.marginal_std(bound.information(S, sigma, [T]), len(names))[0, 0]
            t = time.perf_counter()
            est, theirs = sysid_std(model, p, q0, qd0, u, y, sigma)
            t_sysid = time.perf_counter() - t
            pe = np.array(p, float)[list(bound.ESTIMATED[model])]
            t = time.perf_counter()
            mine = output_error_estimate(model, q0, qd0, u, y, sigma)
            t_oe = time.perf_counter() - t
            ratio = ours / theirs
            worst = max(worst, float(np.max(np.abs(ratio - 1))))
            print(f"{model} {obj:6} at {SECONDS} s: " + "  ".join(
                f"{n} bound {100 * a:.4g} % (with q_0 {100 * w:.4g} %) sysid {100 * b:.4g} % ratio {r:.4f}, "
                f"sysid's error {abs(e - v) / (a * v):.2f} bound stds"
                for n, a, w, b, r, e, v in zip(names, ours, with_q0, theirs, ratio, est, pe)))
            print("    output-error estimate - sysid's, in bound stds: " + "  ".join(
                f"{n} {(m - e) / (a * v):+.3f}" for n, m, e, a, v in zip(names, mine, est, ours, pe)))
            print(f"    wall: bound {1e3 * t_ours:.1f} ms, sysid optimize + intervals {t_sysid:.2f} s, "
                  f"output-error online over the hold {1e3 * t_oe:.1f} ms")
    print(f"largest |bound / sysid - 1|: {worst:.4f}")
    print(f"largest |bound / sysid - 1| with shape: {compare_rigid(rng):.4f}")


def compare_rigid(rng) -> float:
    """The shaped holds (RIGID_HOLDS): the bound of issue 31's report (rigid_bound, the six linear
    parameters) against sysid's fit of the physical ones with the delta method (sysid_rigid), sysid's and
    the output-error rung's estimates (the linear parameters) in bound stds; the largest |ratio - 1|."""
    sigma, worst, names = SIGMA["arm"], 0.0, bound.RIGID_REPORT
    scale = np.array([1, 0, 0, 1, 1, 1])  # relative entries (the rest [m])
    for obj, p in RIGID_HOLDS.items():
        q0, qd0, u = bound.proxy_hold("arm", p, SECONDS)
        y = measured("arm", p, q0, qd0, u, sigma, rng)
        t = time.perf_counter()
        ours = rigid_bound(p, q0, qd0, u, sigma)
        t_ours = time.perf_counter() - t
        t = time.perf_counter()
        est, theirs = sysid_rigid(p, q0, qd0, u, y, sigma)
        t_sysid = time.perf_counter() - t
        t = time.perf_counter()
        mine = report_of(physical_of(output_error_estimate("arm", q0, qd0, u, y, sigma, rigid=True)))
        t_oe = time.perf_counter() - t
        truth, theirs_v = report_of(p), report_of(est)
        unit = np.where(scale == 1, truth, 1.0) * ours  # one bound std in model units (m for cx, cy)
        worst = max(worst, float(np.max(np.abs(ours / theirs - 1))))
        print(f"arm {obj:8} at {SECONDS} s: " + "  ".join(
            f"{n} bound {a * (100 if c else 1e3):.4g} {'%' if c else 'mm'} sysid {b * (100 if c else 1e3):.4g} "
            f"ratio {a / b:.4f}, sysid's error {abs(e - v) / w:.2f} bound stds"
            for n, a, b, c, e, v, w in zip(names, ours, theirs, scale, theirs_v, truth, unit)))
        print("    output-error estimate - sysid's, in bound stds: " + "  ".join(
            f"{n} {(m - e) / w:+.3f}" for n, m, e, w in zip(names, mine, theirs_v, unit)))
        print(f"    wall: bound {1e3 * t_ours:.1f} ms, sysid optimize + intervals {t_sysid:.2f} s, "
              f"output-error online over the hold {1e3 * t_oe:.1f} ms")
    return worst


if __name__ == "__main__":
    main()
