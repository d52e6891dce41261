#!/usr/bin/env python3
"""learned_members.py RUN: what could the output-error evidence reach with a structured run's learned
experts in place of the physical payload? Per seed and in-range test object, a 0.5 s hold of the real
arm (MuJoCo, PD feedback toward a desired trajectory of the run's kind, noise-free) replayed by the
bare arm's known dynamics (`twolink.arm_inverse_dynamics`) with the experts' payload, p_M s_M J^T (J q''
+ J' q') + p_B s_B J_x^T J_x q' + p_K s_K J_x^T x (its mass term through the mass matrix), stepped as
MuJoCo's Euler steps; then the parameters that make the replay best match the measured q (Gauss-Newton,
the hold's start known). Prints, per object, the median over seeds of the fit's relative error: the
error the learned model alone leaves an output-error fit, noise-free (docs/learned-psi.md, "Where the
rest of the error was" and "third pass"). With --tip exact the experts are eqns 12-17's Psi (a check:
the replay is MuJoCo's to rounding, the fit exact); --exact M,B takes those experts exact and the others as learned
(which expert's error the fit carries). --sigma S adds white noise of std S [rad] to the measured q and
fits the hold's start state too, from the middle of the ranges and the noisy first samples (what the
output-error evidence on the learned model could reach under that noise)."""
from __future__ import annotations

import argparse
import copy
import json
import math
from pathlib import Path

import numpy as np
import torch

from manip.physics import twolink
from manip.physics.plant import Plant
from manip.physics.trajectory import OUTrajectory
from manip.runs import folders
from manip.scheme2.config import config_from_json
from manip.scheme2.loop import Scheme2
from manip.scheme2.record import in_range

HOLD = 250        # samples of a hold (0.5 s at 2 ms)
ITERATIONS = 6    # Gauss-Newton iterations of the fit
REL_STEP = 1e-6   # forward-difference step of each parameter, relative
PAYLOAD_FLOOR = 0.05  # [kg, N s/m, N/m] the fit's payload entries at least this


def replay(experts, arm, dt: float, p: torch.Tensor, q0, v0, u) -> torch.Tensor:
    """q (T, O, N, nd) [rad] of holds started at q0, v0 (O, N, nd) under commands u (T, O, N, nd)
    [N m], payload p (O, N, 3) [kg, N s/m, N/m] of the experts, by MuJoCo's Euler step."""
    q, v, out = q0.clone(), v0.clone(), []
    nd = q.shape[-1]
    eye, zero = torch.eye(nd, dtype=q.dtype), torch.zeros_like(q)
    for k in range(u.shape[0]):
        cols_arm, cols_pay = [], []
        for i in range(nd):
            e = eye[i].expand_as(q)
            cols_arm.append(torch.from_numpy(twolink.arm_inverse_dynamics(q.numpy(), zero.numpy(), e.numpy(), arm)))
            cols_pay.append(experts(q, zero, e)[..., 0, :] * p[..., 0:1])
        A = torch.stack(cols_arm, -1) + torch.stack(cols_pay, -1)  # (O, N, nd, nd): H + M G
        c = torch.from_numpy(twolink.arm_inverse_dynamics(q.numpy(), v.numpy(), zero.numpy(), arm))
        h = (experts(q, v, zero) * p[..., None]).sum(-2)
        a = torch.linalg.solve(A, u[k] - c - h)
        v = v + dt * a
        q = q + dt * v
        out.append(q)
    return torch.stack(out)


def fit(experts, arm, dt, p0, q0, v0, u, y, state: bool = False) -> torch.Tensor:
    """The payload (O, N, 3) whose replay matches y (T, O, N, nd) best, from p0 (Gauss-Newton); with
    ``state`` the hold's start q0, v0 fitted too, from the values given."""
    z = torch.cat([p0, q0, v0], -1) if state else p0.clone()
    nd = q0.shape[-1]

    def run(z):
        if state:
            return replay(experts, arm, dt, z[..., :3], z[..., 3:3 + nd], z[..., 3 + nd:], u)
        return replay(experts, arm, dt, z, q0, v0, u)

    for _ in range(ITERATIONS):
        base = run(z)
        J = []
        for j in range(z.shape[-1]):
            dz = torch.zeros_like(z)
            dz[..., j] = REL_STEP * (z[..., j].abs() + (1e-3 if j >= 3 else 0.0))
            J.append((run(z + dz) - base) / dz[..., j:j + 1])
        J = torch.stack(J, -1)  # (T, O, N, nd, entries)
        r = y - base
        A = torch.einsum("tonds,tondr->onsr", J, J)
        b = torch.einsum("tonds,tond->ons", J, r)
        z = z + torch.linalg.solve(A, b)
        z[..., :3] = z[..., :3].clamp_min(PAYLOAD_FLOOR)  # a negative mass would make the replay's mass matrix singular
    return z[..., :3]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a complete run folder of psi=structured")
    ap.add_argument("--tip", choices=("learned", "exact"), default="learned")
    ap.add_argument("--exact", default="", help="experts taken exact, such as M or M,B (the others as learned)")
    ap.add_argument("--sigma", type=float, default=0.0, help="white noise std on the measured q [rad]; the start "
                    "state fitted too (0: noise-free, the start known)")
    a = ap.parse_args()
    exact_set = {p.strip().upper() for p in a.exact.split(",") if p.strip()}
    if not exact_set <= {"M", "B", "K"} or not a.sigma >= 0:
        ap.error(f"--exact {a.exact!r}: expected some of M,B,K; --sigma {a.sigma}: expected >= 0")
    ckpt = folders.load_checkpoint(a.run / "checkpoint.pt")
    cfg = config_from_json(json.loads(ckpt["config"])).resolved()
    if cfg.psi != "structured" or cfg.model != "arm" or cfg.estimate != "MBK":
        ap.error(f"{a.run}: expected psi=structured on the arm, M, B and K estimated")
    sim = Scheme2(cfg, folders.seed_sequences(cfg.seed, cfg.seeds)[0])
    sim.load_state_dict(ckpt["sim"])
    learned = sim.kinematics if a.tip == "learned" else sim.kinematics.exact_(sim.arm.l1, sim.arm.l2)
    exact = copy.deepcopy(sim.kinematics).exact_(sim.arm.l1, sim.arm.l2)

    def mixed(q, v, acc):  # (..., N, 3, nd): those asked exact from `exact`, the others from `learned`
        lq, eq = learned(q, v, acc), exact(q, v, acc)
        return torch.stack([eq[..., j, :] if p in exact_set else lq[..., j, :] for j, p in enumerate("MBK")], -2)
    experts = mixed if exact_set else learned
    objs = [o for o in cfg.test_objects if in_range(o, cfg.ranges())]
    n_obj, N, nd = len(objs), sim.n, cfg.ndof  # O = n_obj in the shapes
    seqs = [np.random.SeedSequence(cfg.seed, spawn_key=(i, 4)) for i in range(N * n_obj)]
    xd = OUTrajectory(sim.spec, sim.dt, [np.random.default_rng(s) for s in seqs]).sample(HOLD)  # (O N, T, nd, 3)
    plant = Plant("arm", n_obj * N)
    truth = np.repeat(np.array([o.params for o in objs]), N, axis=0)
    plant.set_payloads(truth)
    plant.reset(xd[:, 0, :, 2], xd[:, 0, :, 1])
    q0, v0 = plant.qpos.copy(), plant.qvel.copy()
    kp, kd = np.array(cfg.kp), np.array(cfg.kd)
    u, y = np.empty((HOLD, n_obj * N, nd)), np.empty((HOLD, n_obj * N, nd))
    for k in range(HOLD):
        u[k] = kp * (xd[:, k, :, 2] - plant.qpos) + kd * (xd[:, k, :, 1] - plant.qvel)
        plant.step(u[k])
        y[k] = plant.qpos
    shape = lambda x: torch.from_numpy(np.ascontiguousarray(x.reshape(*x.shape[:-2], n_obj, N, x.shape[-1])))  # noqa: E731
    true = shape(truth)
    with torch.no_grad():
        start = replay(experts, sim.arm, sim.dt, true, shape(q0), shape(v0), shape(u))
        gap = (start - shape(y)).abs().amax((0, 3))  # (O, N) [rad], noise-free
        if a.sigma > 0:  # noisy q; the start from the noisy first samples, the payload from the middle of the ranges
            rng = np.random.default_rng(cfg.seed)
            y = y + a.sigma * rng.standard_normal(y.shape)
            q0n = q0 + a.sigma * rng.standard_normal(q0.shape)
            v0n = v0 + math.sqrt(2.0) * a.sigma / sim.dt * rng.standard_normal(v0.shape)
            mid = torch.from_numpy(cfg.ranges().mean(axis=1)).expand_as(true).clone()
            p = fit(experts, sim.arm, sim.dt, mid, shape(q0n), shape(v0n), shape(u), shape(y), state=True)
        else:
            p = fit(experts, sim.arm, sim.dt, true, shape(q0), shape(v0), shape(u), shape(y))
    err = ((p - true).abs() / true).numpy()
    label = f"tip {a.tip}" + (f", exact {a.exact}" if exact_set else "") + \
        (f", q noise {a.sigma:g} rad, start fitted" if a.sigma else "")
    print(f"{a.run}, {label}: replay at the true payload, max |q - q_MuJoCo| over the hold, median over "
          f"seeds {np.median(gap.numpy()):.2g} rad (the realistic sensor's q std 3e-5)")
    for i, o in enumerate(objs):
        print(f"  {o.name}: the fit's error, median over seeds, M / B / K "
              + " / ".join(f"{100 * np.median(err[i, :, j]):.2g} %" for j in range(3)))


if __name__ == "__main__":
    main()
