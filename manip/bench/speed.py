"""`manip bench`: speed of the training loops, the Gymnasium environments and the estimator protocol
against the physics, measured side by side."""
from __future__ import annotations

import dataclasses
import multiprocessing
import os
import tempfile
import time
from pathlib import Path

import gymnasium
import mujoco
import numba
import numpy as np
import torch

from .. import scheme1, scheme2
from ..ladder import external
from ..physics import stepping
from ..physics.feedback import GAINS
from ..physics.plant import Plant
from ..physics.trajectory import DEFAULT_SPECS, OUSpec, OUTrajectory
from ..runs import folders
from ..scheme1 import fel
from ..scheme1.loop import Scheme1
from ..scheme1.networks import GatingNetwork, LinearExperts
from ..scheme2.loop import Scheme2
from ..show.video import render_benchmark
from ..study.ladder import ladder_config


def _timings(fn, steps: int, repeats: int = 3) -> list[float]:
    """Microseconds per step of ``fn()``, which runs ``steps`` steps, in each of ``repeats`` timed
    calls after one warm-up call."""
    fn()
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t) / steps * 1e6)
    return out


def _per_step(fn, steps: int, repeats: int = 3) -> float:
    """The fastest of `_timings` (as timeit does: on a shared machine the slower repeats measure
    the neighbours, not the code)."""
    return min(_timings(fn, steps, repeats))


@numba.njit(nogil=True, cache=True)
def _pd_loop(mj_step, model_ptr, data_ptr, xd, qpos, qvel, ctrl, kp, kd):
    for j in range(xd.shape[0]):
        ctrl[0, 0] = kp * (xd[j, 2] - qpos[0, 0]) + kd * (xd[j, 1] - qvel[0, 0])
        mj_step(model_ptr, data_ptr)


def physics_loops(steps: int = 50000) -> dict:
    """(a) The cart under the fixed-gain feedback controller alone, one seed: a plain Python
    loop over mj_step, and the same loop compiled; plus mj_step alone."""
    plant = Plant("cart", 1)
    plant.set_payloads([[5.0, 7.0, 4.0]])
    xd = OUTrajectory(OUSpec(3.0, (1.6,), (0.0,)), plant.dt, [np.random.default_rng(0)]).sample(steps)[0, :, 0]
    (kp,), (kd,) = GAINS["cart"]
    m, d, qpos, qvel, ctrl = plant.model, plant.data, plant.qpos, plant.qvel, plant.ctrl

    def python_loop():
        plant.reset()
        for j in range(steps):
            ctrl[0, 0] = kp * (xd[j, 2] - qpos[0, 0]) + kd * (xd[j, 1] - qvel[0, 0])
            mujoco.mj_step(m, d)

    def mj_step_only():
        for _ in range(steps):
            mujoco.mj_step(m, d)

    step, model_ptr, data_ptr = stepping.pointers(m, d)
    return {"mj_step_us": _per_step(mj_step_only, steps), "python_us": _per_step(python_loop, steps),
            "compiled_us": _per_step(lambda: _pd_loop(step, model_ptr, data_ptr, xd, qpos, qvel, ctrl, kp, kd),
                                     steps)}


def scheme1_step(n_seeds: int, epochs: int = 10, experiment: str = "gating-somatic", learn: bool = True,
                 threads: int = 0, repeats: int = 3) -> float:
    """(b, c) The full scheme-1 training step (physics, feedback, gate and experts forward and
    update, trajectories, payload changes): microseconds per step of all n_seeds on ``threads``
    threads (0: one per core). ``learn`` False: the same without the update (eqns 1, 6, 5)."""
    cfg = dataclasses.replace(scheme1.EXPERIMENTS[experiment], seeds=n_seeds, threads=threads).resolved()
    sim = Scheme1(cfg, folders.seed_sequences(0, n_seeds)[0])
    return _per_step(lambda: [sim.run_epoch(cfg.objects, learn=learn) for _ in range(epochs)], epochs * sim.T,
                     repeats)


def scheme1_train_run(n_seeds: int = 16, sim_seconds: float | None = None) -> float:
    """(c') `manip train gating-somatic` itself at its default budget (recorder, checkpoints,
    summary, all included; its figures are drawn by whoever asked for the run): microseconds per
    seed-step, from its wall time."""
    cfg = dataclasses.replace(scheme1.EXPERIMENTS["gating-somatic"], seeds=n_seeds)
    if sim_seconds is not None:
        cfg = dataclasses.replace(cfg, sim_seconds=sim_seconds, test_seconds=10.0)
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        scheme1.train(cfg, Path(tmp) / "run", quiet=True)
        wall = time.perf_counter() - t
    return wall / (n_seeds * (cfg.sim_seconds + cfg.test_seconds) * 500) * 1e6


def naive_scheme1_step(steps: int = 2000) -> float:
    """(d) The same work done naively for one seed: torch modules forward, autograd of eqn 2
    and an SGD step, every sample, from a Python loop."""
    cfg = scheme1.EXPERIMENTS["gating-somatic"].resolved()
    plant = Plant("cart", 1)
    plant.set_payloads([[5.0, 7.0, 4.0]])
    rng = [np.random.default_rng(0)]
    gate = GatingNetwork(1, 16, cfg.hidden, cfg.n_experts).init_(rng)
    experts = LinearExperts(1, cfg.n_experts).init_(rng, cfg.expert_init_std)
    opt = torch.optim.SGD([*gate.parameters(), experts.W], lr=1.0)
    xd = OUTrajectory(OUSpec(cfg.traj_lam, (cfg.traj_std,), (0.0,)), plant.dt, rng).sample(steps)[0, :, 0]
    scale = torch.tensor(cfg.somatic_scale, dtype=torch.float64)
    soma = torch.zeros(4, 4, dtype=torch.float64)

    def loop():
        for j in range(steps):
            z = torch.from_numpy(xd[j : j + 1])
            g = gate((soma / scale).reshape(1, 16))
            ui = experts(z)
            u_ff = fel.mixture_output(g, ui)
            u_fb = cfg.kp * (xd[j, 2] - plant.qpos[0, 0]) + cfg.kd * (xd[j, 1] - plant.qvel[0, 0])
            u = u_ff.detach() + u_fb
            target = fel.quasi_target(u, u_ff.detach(), torch.tensor([u_fb], dtype=torch.float64))
            loss = -fel.log_likelihood(g, ui, target, cfg.sigma).sum()
            opt.zero_grad()
            loss.backward()
            for p in gate.parameters():
                p.grad *= cfg.eta_gate
            experts.W.grad *= cfg.eta_expert
            opt.step()
            pos, vel = plant.qpos[0, 0], plant.qvel[0, 0]
            plant.ctrl[0, 0] = float(u)
            mujoco.mj_step(plant.model, plant.data)
            soma[1:] = soma[:-1].clone()
            soma[0] = torch.tensor([plant.qacc[0, 0], vel, pos, float(u)])

    return _per_step(loop, steps)


def arm_step(n_seeds: int, epochs: int = 4, experiment: str = "estimation-arm", sensor_noise: str = "off",
             learn: bool = True, threads: int = 0, repeats: int = 3, evidence: str = "auto") -> float:
    """(e) An estimation-arm training step (analytic Psi): microseconds per step of all seeds on
    ``threads`` threads (0: one per core); ``learn`` False: the same without learning; ``evidence``
    the history network's (the noisy loop times the weak form: the output-error rung is (j))."""
    cfg = dataclasses.replace(scheme2.EXPERIMENTS[experiment], seeds=n_seeds, sensor_noise=sensor_noise,
                              threads=threads, evidence=evidence).resolved()
    sim = Scheme2(cfg, folders.seed_sequences(0, n_seeds)[0])

    def run():
        for _ in range(epochs):
            sim.run_epoch(sim.draw_training_payloads(), sim.traj.sample(sim.T), learn=learn)
    return _per_step(run, epochs * sim.T, repeats)


def output_error_step(n_seeds: int = 8, holds: int = 2, repeats: int = 3) -> float:
    """(j) The output-error rung (manip.kernels.output_error_rung) on the arm under realistic
    sensing: microseconds per seed-sample of test holds (one thread, physics and its replays
    included), each hold entered by a switch."""
    cfg = dataclasses.replace(scheme2.EXPERIMENTS["estimation-arm"], estimator="output-error", seeds=n_seeds,
                              sensor_noise="realistic", threads=1).resolved()
    sim = Scheme2(cfg, folders.seed_sequences(0, n_seeds)[0])
    sim.start_test_pass(cfg.seed)
    objects = [o.params for o in cfg.test_objects[:2]]

    def run():
        for h in range(holds):
            sim.run_epoch(np.tile(objects[h % 2], (sim.n, 1)), sim.test_traj.sample(sim.T_hold), learn=False,
                          noise_rngs=sim.test_noise_rngs)
    return _per_step(run, holds * sim.T_hold, repeats) / n_seeds


def physics_floor(model: str, n: int, steps: int = 2000, repeats: int = 3) -> float:
    """The batched physics floor: n copies of the model in one MjModel stepped by one mj_step
    every 2 ms with the fixed PD feedback in numpy, a plain loop on one core; us per seed-step,
    the fastest of ``repeats``."""
    return min(floor_repeats(model, n, steps, repeats))


def floor_repeats(model: str, n: int, steps: int = 2000, repeats: int = 3) -> list[float]:
    """physics_floor's loop timed ``repeats`` times after one warm-up: us per seed-step of each."""
    plant = Plant(model, n)
    plant.set_payloads(np.tile([5.0, 4.5, 5.0], (n, 1)))
    xd = OUTrajectory(DEFAULT_SPECS[model], plant.dt, [np.random.default_rng(i) for i in range(n)]).sample(steps)
    kp, kd = (np.asarray(g) for g in GAINS[model])
    m, d, qpos, qvel, ctrl = plant.model, plant.data, plant.qpos, plant.qvel, plant.ctrl

    def loop():
        plant.reset(xd[:, 0, :, 2], xd[:, 0, :, 1])
        for j in range(steps):
            ctrl[:] = kp * (xd[:, j, :, 2] - qpos) + kd * (xd[:, j, :, 1] - qvel)
            mujoco.mj_step(m, d)
    return [us / n for us in _timings(loop, steps, repeats)]


def _floor_process(jobs, steps, repeats, barrier, results):
    """One process's floor_repeats of each (model, n) of ``jobs`` in turn, started with the others
    at ``barrier``, into ``results``."""
    torch.set_num_threads(1)
    barrier.wait()
    results.put([floor_repeats(model, n, steps, repeats) for model, n in jobs])


def floor_in_processes(jobs: list[tuple[str, int]], steps: int, repeats: int,
                       processes: int) -> list[list[list[float]]]:
    """floor_repeats of each (model, n) of ``jobs`` in ``processes`` fresh processes at once
    (spawned: nothing else of this process runs in them, no thread pool, no compiled kernel):
    per process, one list of repeats per job. One process measures every job, so that a
    benchmark pays for few process starts (each imports the package, about 5 s here)."""
    ctx = multiprocessing.get_context("spawn")
    barrier, results = ctx.Barrier(processes), ctx.Queue()
    procs = [ctx.Process(target=_floor_process, args=(jobs, steps, repeats, barrier, results))
             for _ in range(processes)]
    for p in procs:
        p.start()
    out = [results.get() for _ in procs]
    for p in procs:
        p.join()
    return out


def floor_spread(alone: dict, models: tuple[str, ...], n: int, steps: int, repeats: int = 7) -> dict:
    """For each of ``models``, its floor at n copies: the repeats measured alone in a fresh process
    (``alone``: floors' repeats, keyed (model, n)) and ``repeats`` on every core at once (one such
    process per core): us per seed-step, the best, median and worst of the repeats alone, the best
    per core at once, and floor_two_core_slowdown, the median over cores of their best against the
    best alone (on this VM two busy cores each run slower than one alone: a kernel's ratio to the
    floor is only as good as this)."""
    jobs = [(model, n) for model in models]
    both = floor_in_processes(jobs, steps, repeats, os.cpu_count() or 1)
    out = {}
    for i, model in enumerate(models):
        one = alone[(model, n)]
        cores = [min(process[i]) for process in both]
        out[model] = {"best": min(one), "median": float(np.median(one)), "worst": max(one),
                      "repeats": len(one), "all_cores_best": cores,
                      "floor_two_core_slowdown": float(np.median(cores)) / min(one)}
    return out


FLOOR_SEEDS = (16, 32, 64, 256)  # the batched floor's sizes
LOOP_SEEDS = 64  # the training loops are judged at 64 seeds, against the floor at the seeds one core steps


def _loop(step, experiment: str, **fixed):
    """One training loop for LOOPS: (n seeds, epochs, learn, threads, repeats) -> us per step."""
    return lambda n, epochs, learn, threads, repeats: step(n, epochs, experiment, learn=learn, threads=threads,
                                                           repeats=repeats, **fixed)


# each training loop beside the floor: name -> (model, its timing)
LOOPS = {
    "gating-somatic": ("cart", _loop(scheme1_step, "gating-somatic")),
    "monolithic-somatic": ("cart", _loop(scheme1_step, "monolithic-somatic")),
    "estimation-arm": ("arm", _loop(arm_step, "estimation-arm")),
    "estimation-arm-history": ("arm", _loop(arm_step, "estimation-arm-history")),
    "estimation-arm-history-realistic": ("arm", _loop(arm_step, "estimation-arm-history", sensor_noise="realistic",
                                                      evidence="weak")),
}


def floors(steps: int, repeats: int = 7) -> tuple[dict, dict]:
    """The batched physics floor (physics_floor) of the cart and the arm at FLOOR_SEEDS copies, each
    measured ``repeats`` times in one fresh process on one core, the other idle. Returns (the fastest
    of each, {model: {str(n): us per seed-step}}; every repeat, {(model, n): [us per seed-step]})."""
    jobs = [(model, n) for model in ("cart", "arm") for n in FLOOR_SEEDS]
    repeated = dict(zip(jobs, floor_in_processes(jobs, steps, repeats, 1)[0]))
    out: dict = {}
    for (model, n), us in repeated.items():
        out.setdefault(model, {})[str(n)] = min(us)
    return out, repeated


def against_floor(floor: dict, threads: int, epochs: int, repeats: int = 5) -> dict:
    """Each of LOOPS at LOOP_SEEDS seeds on ``threads`` threads, per core against the floor at the
    seeds one core steps (LOOP_SEEDS / threads): the wall us per seed-step learning and not,
    their ratio per core (threads x wall / floor), and where a core's time goes [us per
    seed-step]: the physics (the floor), the rest of the loop without learning (the forward
    pass, feedback, sensing, buffers, trace: "forward_and_bookkeeping"), and the learning.
    Beside it ``ratio_one_thread``: the seeds of one core on one thread with the other core idle,
    as the floor is measured (on this VM two busy cores each run slower than one alone). Each
    figure is the fastest of ``repeats``."""
    per_core = max(1, LOOP_SEEDS // threads)
    out = {}
    for name, (model, step) in LOOPS.items():
        f = floor[model].get(str(per_core)) or physics_floor(model, per_core)
        learn, still = (step(LOOP_SEEDS, epochs, flag, threads, repeats) / LOOP_SEEDS for flag in (True, False))
        alone = step(per_core, 2 * epochs, True, 1, repeats) / per_core
        out[name] = {"model": model, "us_per_seed_step": learn, "us_per_seed_step_no_learning": still,
                     "floor_seeds": per_core, "floor_us_per_seed_step": f, "ratio_per_core": threads * learn / f,
                     "ratio_one_thread": alone / f,
                     "breakdown_us_per_core": {"physics": f, "forward_and_bookkeeping": threads * still - f,
                                               "learning": threads * (learn - still)}}
    return out


def env_step(n: int = 64, steps: int = 2000, mode: str = "vector_entry_point") -> float:
    """(h) The arm's Gymnasium environment, n of them stepped with step() and zero actions (the
    built-in feedback on; payload switches every 1.5 s): the native vector environment
    (``vector_entry_point``) or gymnasium's SyncVectorEnv over n single ones (``sync``); us per
    environment-step."""
    env = gymnasium.make_vec("manip/PayloadArm-v0", n, vectorization_mode=mode)
    env.reset(seed=0)
    zero = np.zeros((n, 2))

    def loop():
        for _ in range(steps):
            env.step(zero)
    us = _per_step(loop, steps) / n
    env.close()
    return us


def env_render(frames: int = 300, size=(640, 480)) -> float:
    """(f') Frames per second [1/s] of the arm environment's ``render()`` (rgb_array) at ``size``:
    ``frames`` frames, each after a step of frame_skip=10 so the plant moves between them, the
    render() calls alone timed, after one warm-up frame (its GL context)."""
    env = gymnasium.make("manip/PayloadArm-v0", render_mode="rgb_array", frame_skip=10, width=size[0],
                         height=size[1])
    env.reset(seed=0)
    env.render()
    zero, spent = np.zeros(2), 0.0
    for _ in range(frames):
        env.step(zero)
        t = time.perf_counter()
        env.render()
        spent += time.perf_counter() - t
    env.close()
    return frames / spent


class _Null:
    """(i) A trivial estimator for the protocol's cost: its start, every sample."""

    def reset(self, spec):
        self.e = spec.start.copy()

    def update(self, q, qd, qdd, u):
        return self.e


def protocol_overhead(seeds: int, quick: bool = False, repeats: int = 3) -> float:
    """(i) What the estimator protocol (manip ladder; manip.ladder.external) costs per
    seed-sample beyond the estimator's own work, physics and compiled loop included [us]: a
    trivial estimator on the default arm ladder's test holds with ``seeds`` seeds (``quick``: one
    hold per object); the fastest of ``repeats`` after a warm-up run."""
    cfg = external.external_config(ladder_config("arm", [f"seeds={seeds}", *(["test_holds=1"] if quick else [])]))
    external.run_holds(dataclasses.replace(cfg, seeds=1, test_holds=1), _Null, "Null")
    return min(external.run_holds(cfg, _Null, "Null").timing.protocol_us_per_sample for _ in range(repeats))


def run(quick: bool = False) -> dict:
    """Every figure of the benchmark; ``quick`` shortens each measurement (for tests)."""
    t0 = time.perf_counter()
    s = scheme1_step(1, 1)  # first call: numba cache load (or compile), model build
    warmup = time.perf_counter() - t0
    phys = physics_loops(5000 if quick else 50000)
    ep = 1 if quick else 10
    floor, alone = floors(200 if quick else 2000, 3 if quick else 7)
    spread = floor_spread(alone, ("cart", "arm"), LOOP_SEEDS // 2, 200 if quick else 2000, 3 if quick else 7)
    threads = os.cpu_count() or 1
    loops = against_floor(floor, threads, 1 if quick else 4, 1 if quick else 5)
    at_64 = {name: v["us_per_seed_step"] for name, v in loops.items()}  # LOOP_SEEDS seeds on every core
    out = {
        "floor_cart_us_per_seed_step": floor["cart"],
        "floor_arm_us_per_seed_step": floor["arm"],
        "floor_spread_us_per_seed_step": spread,
        "floor_two_core_slowdown": {model: v["floor_two_core_slowdown"] for model, v in spread.items()},
        "loops_against_floor": loops,
        "warmup_seconds": warmup,
        "mj_step_us": phys["mj_step_us"],
        "physics_us_per_step": phys["compiled_us"],
        "physics_python_us_per_step": phys["python_us"],
        "train_us_per_step": scheme1_step(1, ep) if not quick else s,
        "train_us_per_seed_step": {"16": scheme1_step(16, ep) / 16, "64": at_64["gating-somatic"],
                                   "256": scheme1_step(256, max(1, ep // 5)) / 256},
        "train_run_us_per_seed_step": scheme1_train_run(16, 20.0 if quick else None),
        "naive_us_per_step": naive_scheme1_step(200 if quick else 2000),
        "arm_us_per_step": arm_step(1, 1 if quick else 4),
        "arm_us_per_seed_step_64": at_64["estimation-arm"],
        "history_arm_us_per_seed_step": at_64["estimation-arm-history"],
        "history_arm_noisy_us_per_seed_step": at_64["estimation-arm-history-realistic"],
        "vector_env_us_per_env_step": env_step(64, 200 if quick else 2000),
        "sync_env_us_per_env_step": env_step(64, 20 if quick else 200, "sync"),
        "vector_env_floor_us_per_env_step": floor["arm"]["64"],
        "protocol_overhead_us_per_sample": protocol_overhead(8, quick, 1 if quick else 3),
        "protocol_overhead_us_per_sample_1_seed": protocol_overhead(1, quick, 1 if quick else 3),
        "output_error_arm_us_per_seed_step": output_error_step(8, 1 if quick else 2, 1 if quick else 3),
        "render_fps": render_benchmark("cart", (640, 480), 30 if quick else 300),
        "render_fps_arm": render_benchmark("arm", (640, 480), 30 if quick else 300),
        "render_fps_chart": render_benchmark("cart", (640, 480), 30 if quick else 300, chart=True),
        "render_env_fps": env_render(30 if quick else 300),
        "threads": threads,
    }
    out["ratio_train_to_physics"] = out["train_us_per_step"] / out["physics_us_per_step"]
    out["ratio_train_to_physics_python"] = out["train_us_per_step"] / out["physics_python_us_per_step"]
    out["ratio_naive_to_train"] = out["naive_us_per_step"] / out["train_us_per_step"]
    out["ratio_train_run_to_mj_step"] = out["train_run_us_per_seed_step"] / out["mj_step_us"]
    out["ratio_vector_env_to_floor"] = out["vector_env_us_per_env_step"] / out["vector_env_floor_us_per_env_step"]
    return out


def format_table(r: dict) -> str:
    a = r["physics_us_per_step"]
    rows = [
        ("(a) physics + feedback, compiled loop, 1 seed", r["physics_us_per_step"]),
        ("(a') physics + feedback, Python loop, 1 seed", r["physics_python_us_per_step"]),
        ("    mj_step alone, Python loop, 1 cart", r["mj_step_us"]),
        ("(b) scheme-1 training step, 1 seed", r["train_us_per_step"]),
        *((f"(c) scheme-1 training, {n} seeds, per seed-step", v) for n, v in r["train_us_per_seed_step"].items()),
        ("(c') manip train gating-somatic, 16 seeds, per seed-step", r["train_run_us_per_seed_step"]),
        ("(d) naive: torch autograd + SGD, 1 seed", r["naive_us_per_step"]),
        ("(e) estimation-arm training step, 1 seed", r["arm_us_per_step"]),
        ("(e) estimation-arm training, 64 seeds, per seed-step", r["arm_us_per_seed_step_64"]),
        ("(g) estimation-arm-history training, 64 seeds, per seed-step", r["history_arm_us_per_seed_step"]),
        ("(g') the same with sensor_noise=realistic (weak-form evidence)", r["history_arm_noisy_us_per_seed_step"]),
        ("(h) arm Gymnasium env, native vector of 64, per env-step", r["vector_env_us_per_env_step"]),
        ("(h') the same, gymnasium's SyncVectorEnv over 64 single envs", r["sync_env_us_per_env_step"]),
        ("(h'') the batched arm physics floor at 64, per seed-step", r["vector_env_floor_us_per_env_step"]),
        ("(i) estimator protocol, trivial estimator, 8 seeds, per seed-sample", r["protocol_overhead_us_per_sample"]),
        ("(i') the same, 1 seed", r["protocol_overhead_us_per_sample_1_seed"]),
        ("(j) output-error rung, arm, realistic, 8 seeds, per seed-sample", r["output_error_arm_us_per_seed_step"]),
    ]
    lines = [f"{'loop':54s} {'us/step':>9s} {'steps/s':>11s} {'x (a)':>7s}"]
    lines += [f"{name:54s} {v:9.3f} {1e6 / v:11.0f} {v / a:7.2f}" for name, v in rows]
    lines += ["", f"the batched physics floor, one core, us per seed-step at {' / '.join(map(str, FLOOR_SEEDS))} "
              "copies: cart " + " / ".join(f"{v:.3f}" for v in r["floor_cart_us_per_seed_step"].values()) +
              ", arm " + " / ".join(f"{v:.3f}" for v in r["floor_arm_us_per_seed_step"].values()),
              *(f"  {model} at {LOOP_SEEDS // 2} copies alone, {v['repeats']} repeats: best {v['best']:.3f}, median "
                f"{v['median']:.3f}, worst {v['worst']:.3f}; on every core at once, each core's best "
                + " / ".join(f"{b:.3f}" for b in v["all_cores_best"])
                + f": floor_two_core_slowdown {v['floor_two_core_slowdown']:.2f}"
                for model, v in r["floor_spread_us_per_seed_step"].items()),
              f"training at {LOOP_SEEDS} seeds on {r['threads']} threads, per core against the floor at the seeds "
              "one core steps (us per seed-step of one core):",
              f"  {'loop':34s} {'x floor':>7s} {'1 thread':>8s} {'physics':>8s} {'fwd+book':>8s} {'learning':>8s}"]
    lines += [f"  {name:34s} {v['ratio_per_core']:7.2f} {v['ratio_one_thread']:8.2f} " + " ".join(
        f"{x:8.3f}" for x in v["breakdown_us_per_core"].values()) for name, v in r["loops_against_floor"].items()]
    lines += ["", f"(f) rendering 640x480: cart {r['render_fps']:.0f} frames/s, arm {r['render_fps_arm']:.0f} "
              f"frames/s; cart with the strip chart {r['render_fps_chart']:.0f} frames/s; the arm environment's "
              f"render() {r['render_env_fps']:.0f} frames/s",
              f"first call (numba cache load or compile, model build): {r['warmup_seconds']:.2f} s",
              f"targets: (b)/(a) = {r['ratio_train_to_physics']:.2f} (<= 5); (c) at 64 = "
              f"{r['train_us_per_seed_step']['64']:.3f} us (<= 1.0); (g) {r['history_arm_us_per_seed_step']:.2f} us "
              f"(<= 5); (g') {r['history_arm_noisy_us_per_seed_step']:.2f} us (<= 5); "
              f"render {r['render_fps']:.0f} fps (>= 100); (h)/(h'') = {r['ratio_vector_env_to_floor']:.2f} (<= 3), "
              f"(h) < (h') {r['vector_env_us_per_env_step'] < r['sync_env_us_per_env_step']}; "
              f"(i) {r['protocol_overhead_us_per_sample']:.1f} us (<= 20); "
              f"(j) {r['output_error_arm_us_per_seed_step']:.1f} us (<= 50); per core x floor: gating-somatic "
              f"{r['loops_against_floor']['gating-somatic']['ratio_per_core']:.2f} (<= 2.5), estimation-arm "
              f"{r['loops_against_floor']['estimation-arm']['ratio_per_core']:.2f} and history "
              f"{r['loops_against_floor']['estimation-arm-history']['ratio_per_core']:.2f} (<= 3)"]
    return "\n".join(lines)
