"""Bring your own estimator: a user's estimator in Python, run on exactly the scheme-2 ladder's
test holds (the rung ``external``) and scored like the built-in rungs.

The protocol. A class with

    reset(spec)                    once per seed, before the test phase's warm-up hold (never at a switch)
    update(q, qd, qdd, u) -> est   one completed sample: q, qd the measured state [rad, rad/s or m, m/s]
                                   the command u [N m or N] was applied at, qdd the acceleration u
                                   produced [rad/s^2 or m/s^2], each as the sensor setting measures it;
                                   returns the estimate of spec.params, shape (P,)

One instance per seed; a class with ``batched = True`` gets one instance for all seeds, arrays
with a leading seed axis (N, nd), and returns (N, P). ``spec`` is an `EstimatorSpec`. An estimate
that is NaN keeps the previous one (per parameter; the first is the middle of the range,
``spec.start``) and one out of bounds (+-inf too) is clipped to ``spec.bounds``, as the built-in
rungs do. An
update that raises, or returns the wrong shape, is one line of InputError.

How it runs. The compiled loop (manip.kernels.step, estimator ``external``) measures,
stores the completed sample and commands exactly as for the built-in rungs; its estimate is
Memory.est, written here before each sample. A hold runs compiled (`external_hold`) and calls
the user's updates back from compiled code (a ctypes callback) once per sample, after the sample
completes and before the command that uses its estimate, as the built-in least squares sees it.
The feedback-alone pass does not depend on the estimate and runs compiled as for any rung.

Under ``encoder`` sensing only q is measured; qd and qdd are the controller's derived ones
(manip.physics.sensors.derive), what every built-in rung sees (``spec.measured`` says which are
measured). Nothing is NaN today: every setting gives all three.
"""
from __future__ import annotations

import ctypes
import dataclasses
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, NamedTuple

import mujoco
import numba
import numpy as np

from .. import jit
from ..errors import InputError
from ..estimators import recognition
from ..kernels.step import check_state, completed_samples, est_step
from ..physics import stepping
from ..physics.dynamics import Body, bare_torque, payload_regressor
from ..runs import folders
from ..scheme2.config import PARAMS, EstimationConfig, config_to_json
from ..scheme2.loop import Scheme2
from ..scheme2.record import Recorder2, n_test_epochs
from ..scheme2.summary import summarise
from ..scheme2.training import run_test_hold


# ---- what an estimator is told ---------------------------------------------------------------
@dataclass(frozen=True)
class EstimatorSpec:
    """What `reset` receives: the plant, the sensing and the estimated parameters."""

    model: str                            # cart | arm
    dt: float                             # sample period [s]
    params: tuple[str, ...]               # the estimated parameters, in the order of an estimate:
                                          # ("M", "B", "K") or ("M",)
    ndof: int                             # joints (arm 2, cart 1)
    seed: int                             # this instance's seed (0 .. seeds - 1); -1 for a batched estimator
    seeds: int                            # seeds in the run
    sensor_noise: str                     # the sensing setting (manip.physics.sensors)
    measured: tuple[str, ...]             # what the sensors measure: ("q", "qd", "qdd"), or ("q",) for an encoder
    noise_std: tuple[float, float, float]  # white-noise std of the measured (q, qd, qdd); 0 for an encoder
    q_error_std: float                    # std of the measured q's error [rad or m] (an encoder's count / sqrt 12)
    bounds: np.ndarray                    # (P, 2) each estimate is clipped to [0, 2 x the top of its training range]
    start: np.ndarray                     # (P,) the estimate before the first update (the middle of each range)
    known: dict                           # the parameters not estimated, with their values [kg, N s/m, N/m]
    unit: np.ndarray                      # (P,) 1 / RMS of each Psi_j over the desired trajectory: the scale the
                                          # built-in evidence estimators solve in (manip.estimators.evidence)
    config: EstimationConfig              # the run's configuration (manip.scheme2.config), e.g. config.window
    body: Body                            # the controller's model of the bare plant (manip.physics.dynamics)
    est_idx: np.ndarray                   # (P,) int: which of M, B, K each estimate is
    known3: np.ndarray                    # (3,) M, B, K where known, 0 where estimated

    def payload_regressor(self, q, qd, qdd) -> np.ndarray:
        """Psi of the estimated parameters at a measured state: (P, nd) for one sample (nd,),
        (N, P, nd) for rows (N, nd); the payload's torque is sum_p p_p Psi_p [N m or N]."""
        return self._both(q, qd, qdd)[0]

    def known_torque(self, q, qd, qdd) -> np.ndarray:
        """tau_known at a measured state: the bare arm's inverse dynamics (arm; 0 for the cart)
        plus the known parameters' terms [N m or N]; (nd,), or (N, nd) for rows."""
        return self._both(q, qd, qdd)[1]

    def _both(self, q, qd, qdd):
        x = [np.asarray(a, dtype=float) for a in (q, qd, qdd)]
        if not (x[0].shape == x[1].shape == x[2].shape and x[0].shape[-1:] == (self.ndof,) and x[0].ndim <= 2):
            raise InputError(f"payload_regressor/known_torque: expected q, qd, qdd of shape ({self.ndof},) or "
                             f"(N, {self.ndof}), got {x[0].shape}, {x[1].shape}, {x[2].shape}")
        one = x[0].ndim == 1
        rows = [np.ascontiguousarray(a.reshape(-1, self.ndof)) for a in x]
        n = rows[0].shape[0]
        psi, tau = np.empty((n, len(self.params), self.ndof)), np.empty((n, self.ndof))
        regressors(self.body, self.est_idx, self.known3, rows[0], rows[1], rows[2], psi, tau)
        return (psi[0], tau[0]) if one else (psi, tau)


@numba.njit(cache=True)
def regressors(body, est_idx, known, q, qd, qdd, psi, tau):
    """Per row n of the measured (q, qd, qdd) (N, nd): psi[n] (P, nd), Psi of the estimated
    parameters (manip.physics.dynamics.payload_regressor), and tau[n] (nd), the bare torque plus
    the known parameters' terms, as the compiled loop's store_sample computes them."""
    nd, P = q.shape[1], est_idx.shape[0]
    Y, t0 = np.empty((3, nd)), np.empty(nd)
    for n in range(q.shape[0]):
        payload_regressor(body, q[n], qd[n], qd[n], qdd[n], Y)
        bare_torque(body, q[n], qd[n], qd[n], qdd[n], t0)
        for d in range(nd):
            a = t0[d]
            for i in range(3):
                a += known[i] * Y[i, d]
            tau[n, d] = a
            for p in range(P):
                psi[n, p, d] = Y[est_idx[p], d]


def spec_of(sim: Scheme2, seed: int) -> EstimatorSpec:
    """The EstimatorSpec of seed ``seed`` (-1: batched) of a scheme-2 loop."""
    cfg, c = sim.cfg, sim.consts
    top = c.top.astype(float)
    return EstimatorSpec(
        model=cfg.model, dt=sim.dt, params=tuple(cfg.estimate), ndof=cfg.ndof, seed=seed, seeds=sim.n,
        sensor_noise=cfg.sensor_noise, measured=("q",) if sim.sensor.encoder else ("q", "qd", "qdd"),
        noise_std=tuple(sim.sensor.std), q_error_std=sim.sensor.q_error_std,
        bounds=np.stack([np.zeros_like(top), top], axis=1), start=sim.start.astype(float).copy(),
        known={p: float(sim.known[j]) for j, p in enumerate(PARAMS) if p not in cfg.estimate},
        unit=np.asarray(c.unit, float).copy(), config=cfg, body=c.body, est_idx=c.est_idx.copy(),
        known3=c.known.astype(float).copy())


# ---- stepping the test holds from Python ---------------------------------------------------------
FEED = ctypes.CFUNCTYPE(ctypes.c_int64)  # the user's updates, called back from compiled code: 0 = go on


@numba.njit(nogil=True, cache=True)
def external_hold(mj_step, model_ptr, data_ptr, feed, k0, k_reset, s, meas, u, count):
    """A hold, compiled: per sample j (step k0 + j) the completed sample into meas, u, count, then
    feed() (Python: the user's updates write mem.est), est_step with that estimate on the
    StepState s, mj_step. Returns the samples stepped (fewer if feed returned nonzero: an error
    to raise)."""
    for j in range(s.ep.xd.shape[1]):
        completed_samples(j, k0 + j, k_reset, s, meas, u, count)
        if feed() != 0:
            return j
        est_step(j, k0 + j, k_reset, s)
        mj_step(model_ptr, data_ptr)
    return s.ep.xd.shape[1]


class Timing(NamedTuple):
    samples: int               # updates given (seed-samples)
    loop_seconds: float        # the feedforward pass (compiled, calling the estimator back), its calls included
    estimator_seconds: float   # inside the estimator's reset and update calls

    @property
    def protocol_us_per_sample(self) -> float:
        """What the protocol costs beyond the estimator's own work, per seed-sample [us]."""
        return (self.loop_seconds - self.estimator_seconds) / max(self.samples, 1) * 1e6


class Holds(NamedTuple):
    """A test phase run: the loop, its recorder, each estimate at the probe times and the timing."""

    sim: Scheme2
    rec: Recorder2
    probe_estimates: np.ndarray  # (N, H, len(PROBES) + 1, P) the estimate used at each probe time and the hold's end
    timing: Timing | None
    wall_seconds: float


class _Driver:
    """Runs a user's estimators through the feedforward pass: per sample, every seed's update."""

    def __init__(self, sim: Scheme2, factory: Callable, label: str):
        self.sim, self.factory, self.label = sim, factory, label
        self.batched = bool(getattr(factory, "batched", False))
        n, nd, P = sim.n, sim.cfg.ndof, len(sim.cfg.estimate)
        self.meas, self.u = np.zeros((n, 3, nd)), np.zeros((n, nd))
        self.count = np.full(n, -1, dtype=np.int64)
        self.top = [float(t) for t in sim.consts.top]
        self.P = P
        self.ests: list = []
        self.samples, self.t_est, self.t_loop = 0, 0.0, 0.0

    def _call(self, fn, *args, what: str):
        t = time.perf_counter()
        try:
            r = fn(*args)
        except InputError:
            raise
        except Exception as exc:  # the user's code: any failure is bad input, in one line
            raise InputError(f"{self.label}.{what} raised {type(exc).__name__}: {exc}") from None
        self.t_est += time.perf_counter() - t
        return r

    def start(self) -> None:
        """reset(spec) of every instance (made now), before the warm-up hold."""
        n = self.sim.n
        if self.batched:
            self.ests = [self._call(self.factory, what="__init__")]
            self._call(self.ests[0].reset, spec_of(self.sim, -1), what="reset")
        else:
            self.ests = [self._call(self.factory, what="__init__") for _ in range(n)]
            for m, e in enumerate(self.ests):
                self._call(e.reset, spec_of(self.sim, m), what="reset")
        for e in self.ests:
            if not callable(getattr(e, "update", None)):
                raise InputError(f"{self.label}: has no method update(q, qd, qdd, u)")

    def _accept(self, m: int, r, est: np.ndarray) -> None:
        """Estimate r of seed m into est[m]: NaN keeps the previous value, the rest (+-inf too)
        clipped to [0, top] as the built-in rungs clip, min(max(x, 0), top)."""
        e = r if type(r) is np.ndarray and r.dtype == np.float64 else _as_array(r, self.label)
        if e.shape != (self.P,):
            raise InputError(f"{self.label}.update returned shape {e.shape}, expected ({self.P},): one estimate of "
                             f"each of {', '.join(self.sim.cfg.estimate)}")
        row = est[m]
        for p in range(self.P):
            x = float(e[p])
            if x == x:
                row[p] = 0.0 if x < 0.0 else (self.top[p] if x > self.top[p] else x)

    def feed(self, est: np.ndarray) -> None:
        """Every seed with a completed sample updates its estimator; its estimate into est (N, P)."""
        meas, u, count = self.meas, self.u, self.count
        if self.batched:
            if count.max() < 0:
                return
            r = self._call(self.ests[0].update, meas[:, 2].copy(), meas[:, 1].copy(), meas[:, 0].copy(), u.copy(),
                           what="update")
            e = _as_array(r, self.label)
            if e.shape != (self.sim.n, self.P):
                raise InputError(f"{self.label}.update (batched) returned shape {e.shape}, expected "
                                 f"({self.sim.n}, {self.P})")
            for m in range(self.sim.n):
                if count[m] >= 0:
                    self._accept(m, e[m], est)
            self.samples += int((count >= 0).sum())
            return
        for m, e in enumerate(self.ests):
            if count[m] < 0:
                continue
            t = time.perf_counter()
            try:
                r = e.update(meas[m, 2].copy(), meas[m, 1].copy(), meas[m, 0].copy(), u[m].copy())
            except InputError:
                raise
            except Exception as exc:
                raise InputError(f"{self.label}.update raised {type(exc).__name__}: {exc} (seed {m}, sample "
                                 f"{count[m]} after the reset)") from None
            self.t_est += time.perf_counter() - t
            self._accept(m, r, est)
            self.samples += 1

    def hold(self, payloads, xd, learn, use_ff, noise_rngs, cues=None) -> None:
        """One hold of the feedforward pass (Scheme2.run_epoch's contract): compiled, calling the
        user's updates back before each sample's command."""
        t0 = time.perf_counter()
        sim = self.sim
        ep = sim.prepare_epoch(payloads, xd, learn, use_ff, noise_rngs)
        plant = sim.plants[0]
        state = sim.step_args(ep, sim.groups[0], plant)
        check_state(state, sim.step_count, sim.k_reset)
        k0, k_reset, T = sim.step_count, sim.k_reset, xd.shape[1]
        mem = state.mem
        error = []

        def feed() -> int:
            try:
                self.feed(mem.est)
                return 0
            except BaseException as exc:  # raised below, once the compiled loop has returned
                error.append(exc)
                return 1

        if sim.compiled:
            mj_step, model_ptr, data_ptr = stepping.pointers(plant.model, plant.data)
            jit.call(external_hold, mj_step, model_ptr, data_ptr, FEED(feed), k0, k_reset, state, self.meas, self.u,
                     self.count)
        else:  # no MuJoCo library to call from compiled code: the same samples from Python
            for j in range(T):
                jit.call(completed_samples, j, k0 + j, k_reset, state, self.meas, self.u, self.count)
                if feed():
                    break
                jit.call(est_step, j, k0 + j, k_reset, state)
                mujoco.mj_step(plant.model, plant.data)
        if error:
            raise error[0]
        sim.advance(T)
        sim.epochs_done += 1
        self.t_loop += time.perf_counter() - t0


def _as_array(r, label: str) -> np.ndarray:
    try:
        return np.asarray(r, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InputError(f"{label}.update returned {type(r).__name__}, not an array of numbers ({exc})") from None


def run_holds(cfg: EstimationConfig, factory: Callable | None = None, label: str = "estimator") -> Holds:
    """The ladder's test phase of ``cfg`` (both passes, run_test_hold) with its estimate at every
    probe time. With estimator ``external``, ``factory()`` makes the user's estimator (module doc);
    any other estimator runs compiled, exactly as `manip train` tests it."""
    cfg = cfg.resolved()
    external = cfg.estimator == "external"
    if external and factory is None:
        raise InputError("estimator=external needs the user's estimator class")
    t0 = time.perf_counter()
    sim = Scheme2(cfg, folders.seed_sequences(cfg.seed, cfg.seeds)[0], threads=1 if external else None)
    rec = Recorder2(cfg, sim.n, sim.T, sim.T_hold, 0)
    H = len(rec.seq)
    probes = np.full((sim.n, H - 1, len(recognition.PROBES) + 1, len(cfg.estimate)), np.nan)
    idx = recognition.probe_indices(sim.T_hold, cfg.test_hold / sim.T_hold)
    driver = _Driver(sim, factory, label) if external else None
    for i in range(n_test_epochs(cfg)):
        ff = i < H
        if driver is not None and i == 0:
            driver.start()  # once, before the warm-up hold (run_test_hold starts the pass)
        run_test_hold(cfg, sim, rec, i, run=driver.hold if driver is not None and ff else None)
        if ff and i > 0:
            probes[:, i - 1] = sim.p_hat()[:, idx]
    timing = Timing(driver.samples, driver.t_loop, driver.t_est) if driver else None
    return Holds(sim, rec, probes, timing, time.perf_counter() - t0)


ESTIMATOR_FILE = "estimator.py"  # a run folder's copy of the user's file


def write_run(holds: Holds, out: Path, source_file: Path, class_name: str) -> Path:
    """A run folder of an external estimator's test phase, with the files and summary.json fields
    of a scheme-2 run (`manip report` renders it); config.json's command is "ladder". The user's
    file is copied in as estimator.py, and the estimator is recorded as ``estimator.py:CLASS``,
    relative to the folder, so that the folder can move."""
    sim, rec, cfg = holds.sim, holds.rec, holds.sim.cfg
    _, seeds = folders.seed_sequences(cfg.seed, cfg.seeds)
    source = f"{ESTIMATOR_FILE}:{class_name}"
    with folders.staged_dir(Path(out)) as tmp:
        shutil.copyfile(source_file, tmp / ESTIMATOR_FILE)
        folders.write_json(tmp / "config.json", {"command": "ladder", "estimator_source": source,
                                                 **config_to_json(cfg), **folders.metadata()})
        folders.write_json(tmp / "seeds.json", seeds)
        summary = summarise(cfg, sim, rec, holds.wall_seconds, "complete", 0.0)
        t = holds.timing
        summary["external"] = {"source": source, "samples": t.samples, "loop_seconds": t.loop_seconds,
                               "estimator_seconds": t.estimator_seconds,
                               "protocol_us_per_sample": t.protocol_us_per_sample}
        folders.write_json(tmp / "summary.json", summary)
        rec.save(tmp)
    return Path(out)


def external_config(cfg: EstimationConfig) -> EstimationConfig:
    """cfg with the rung ``external`` (the other fields, and so the test holds, unchanged)."""
    return dataclasses.replace(cfg, estimator="external")

