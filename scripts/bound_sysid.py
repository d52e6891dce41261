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
from manip.physics.plant import load_spec, model_info

HOLDS = {"arm": {"alpha": (1, 2, 8), "gamma": (8, 3, 1), "beta'": (4, 6, 5)},
         "cart": {"m1": (1, 0, 0), "m5": (5, 0, 0), "m9": (9, 0, 0)}}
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
        states = [sysid.create_initial_state(mdl, pd["q0"].value, pd["qd0"].value) for mdl, pd in zip(models, param_dicts)]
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


def output_error_estimate(model: str, q0, qd0, u, y, sigma: float) -> np.ndarray:
    """The output-error rung's estimate (P,) at the end of the hold: reset at the switch with the
    measured q there (std sigma) and the switch velocity off by 0.1 (std 0.5), every sample in turn."""
    oe = OutputError(model=model, n=1, sigma=sigma, ranges=[(0.1, 20.0)] * len(bound.ESTIMATED[model]))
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


if __name__ == "__main__":
    main()
