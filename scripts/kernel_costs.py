#!/usr/bin/env python3
"""kernel_costs.py: where a training loop's time goes, kernel by kernel (README, "Against the
batched physics floor"). One thread, nothing else should run; every figure the fastest of 5.

Prints, in us per seed-step (or ns per call):
- each loop on one thread at 32 seeds against the batched floor at 32 (manip bench's
  ``ratio_one_thread``): run it on two checkouts to compare kernels;
- scheme 2's compiled sample alone (est_step without mj_step) per live seed, for a few rungs;
- the pieces of the scheme-1 gate's forward pass and update, written as its kernel writes them;
- what an array in a tuple costs a compiled call (reference counting)."""
from __future__ import annotations

import dataclasses
import math
from collections import namedtuple

import numba
import numpy as np

from manip import scheme1, scheme2
from manip.bench import speed as bench
from manip.kernels import step
from manip.runs import folders
from manip.scheme1.loop import Scheme1
from manip.scheme2.loop import Scheme2

N = 32


LOOPS = {"gating-somatic": (scheme1, "cart", {}), "monolithic-somatic": (scheme1, "cart", {}),
         "estimation-arm": (scheme2, "arm", {}), "estimation-arm-history": (scheme2, "arm", {}),
         "estimation-arm-history-realistic": (scheme2, "arm", dict(sensor_noise="realistic"))}


def one_thread(scheme, experiment: str, changes: dict, epochs: int = 4) -> float:
    """A learning epoch's us per seed-step of N seeds on one thread (written against the loops'
    public methods only, so that it runs on older checkouts too)."""
    cfg = dataclasses.replace(scheme.EXPERIMENTS[experiment], seeds=N, threads=1, **changes).resolved()
    seqs = folders.seed_sequences(0, N)[0]
    if scheme is scheme1:
        sim = Scheme1(cfg, seqs)
        return bench._per_step(lambda: [sim.run_epoch(cfg.objects, learn=True) for _ in range(epochs)],
                               epochs * sim.T, repeats=5) / N
    sim = Scheme2(cfg, seqs)
    return bench._per_step(lambda: [sim.run_epoch(sim.draw_training_payloads(), sim.traj.sample(sim.T), learn=True)
                                    for _ in range(epochs)], epochs * sim.T, repeats=5) / N


def ratios() -> None:
    floor = {m: bench.physics_floor(m, N) for m in ("cart", "arm")}
    print(f"floor at {N}: cart {floor['cart']:.3f}, arm {floor['arm']:.3f} us per seed-step")
    for name, (scheme, model, changes) in LOOPS.items():
        us = one_thread(scheme, name.removesuffix("-realistic"), changes)
        print(f"  {name:34s} {us:.3f} us per seed-step, {us / floor[model]:.2f} x the floor (one thread)")


@numba.njit
def _samples(T, state):
    for j in range(T):
        step.est_step(j, j + 1, 0, state)


def scheme2_sample(experiment: str, learn: bool, **changes) -> float:
    """est_step per live seed [us], physics excluded: all seeds alive minus all diverged."""
    cfg = dataclasses.replace(scheme2.EXPERIMENTS[experiment], seeds=N, threads=1, **changes).resolved()
    sim = Scheme2(cfg, folders.seed_sequences(0, N)[0])
    ep = sim.prepare_epoch(sim.draw_training_payloads(), sim.traj.sample(sim.T), learn)
    state = sim.step_args(ep, slice(0, N), sim.plants[0])

    def per_call(alive):
        sim.status[:, 0] = alive
        return bench._per_step(lambda: _samples(sim.T, state), sim.T, repeats=5)
    return (per_call(1) - per_call(0)) / N


@numba.njit
def _sigmoids(H):
    for i in range(H.shape[0]):
        for m in range(H.shape[1]):
            H[i, m] = 1.0 / (1.0 + math.exp(-H[i, m]))


@numba.njit
def _forward(W1, b1, X, H):
    for m in range(W1.shape[0]):
        for i in range(W1.shape[1]):
            a = b1[m, i]
            for q in range(W1.shape[2]):
                a += W1[m, i, q] * X[m, q]
            H[m, i] = a


@numba.njit
def _update(W1, X, D):
    for m in range(W1.shape[0]):
        for i in range(W1.shape[1]):
            di = D[m, i]
            for q in range(W1.shape[2]):
                W1[m, i, q] += di * X[m, q]


def gate_pieces() -> dict:
    """The 16-30 hidden layer of the gate for 32 seeds: ns per seed."""
    rng = np.random.default_rng(0)
    W1, b1, X = rng.random((N, 30, 16)), rng.random((N, 30)), rng.random((N, 16))
    H, D = np.empty((N, 30)), rng.random((N, 30)) * 1e-12
    reps = 20000

    def ns(f, *a):
        f(*a)
        return bench._per_step(lambda: [f(*a) for _ in range(reps)], reps * N, repeats=5) * 1e3
    return {"30 sigmoids": ns(_sigmoids, rng.random((30, N))),
            "480 multiply-adds (forward)": ns(_forward, W1, b1, X, H),
            "480 multiply-adds (update)": ns(_update, W1, X, D)}


Many = namedtuple("Many", [f"a{i}" for i in range(40)])


@numba.njit
def _helper(m, c, out):
    if c.a0[0] > 5.0:
        out[m] += c.a1[0]
    out[m] += 1.0


@numba.njit(inline="always")
def _helper_inlined(m, c, out):
    if c.a0[0] > 5.0:
        out[m] += c.a1[0]
    out[m] += 1.0


@numba.njit
def _helper_floats(m, c, out):
    if c.a0 > 5.0:
        out[m] += c.a1
    out[m] += 1.0


@numba.njit
def _calls(c, out, reps):
    for _ in range(reps):
        for m in range(out.shape[0]):
            _helper(m, c, out)


@numba.njit
def _calls_inlined(c, out, reps):
    for _ in range(reps):
        for m in range(out.shape[0]):
            _helper_inlined(m, c, out)


@numba.njit
def _calls_floats(c, out, reps):
    for _ in range(reps):
        for m in range(out.shape[0]):
            _helper_floats(m, c, out)


def refcount() -> dict:
    """ns per call of a two-line helper given a tuple of 40 arrays (called, inlined by numba),
    and of 40 floats."""
    arrays, floats, out, reps = Many(*[np.zeros(3) for _ in range(40)]), Many(*[0.0] * 40), np.zeros(N), 1000
    out_ns = {}
    for name, f, c in (("40 arrays", _calls, arrays), ("40 arrays, inline='always'", _calls_inlined, arrays),
                       ("40 floats", _calls_floats, floats)):
        f(c, out, 1)
        out_ns[name] = bench._per_step(lambda: f(c, out, reps), reps * N, repeats=5) * 1e3
    return out_ns


if __name__ == "__main__":
    ratios()
    print("scheme 2's sample per live seed, physics excluded [us]:")
    for experiment, learn, changes in (("estimation-cart", False, dict(estimator="true")),
                                       ("estimation-arm", True, {}), ("estimation-arm-history", True, {})):
        print(f"  {experiment} {changes or ''} learn={learn}: {scheme2_sample(experiment, learn, **changes):.3f}")
    print("the scheme-1 gate's hidden layer, per seed [ns]:", {k: round(v) for k, v in gate_pieces().items()})
    print("a call given a tuple of [ns]:", {k: round(v, 1) for k, v in refcount().items()})
