"""What a scheme-2 experiment is: its configuration (`EstimationConfig`, every field with its
unit), the named experiments, and the desired trajectory's Psi and known torque that a
configuration implies (eqns 10-17). The closed loop that runs them is manip.scheme2.loop."""
from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..paper import N_SOMATIC
from ..physics import sensors, twolink
from ..physics.feedback import GAINS
from ..physics.payloads import SPREAD_RANGES, Payload, class_set, class_test_objects, object_set
from ..physics.plant import Plant
from ..physics.retina import CUES, UNKNOWN_CUE
from ..physics.trajectory import DEFAULT_SPECS, POS, VEL, OUSpec, OUTrajectory
from . import recognition
from ..estimators.rungs import ESTIMATORS, LEARNING

PARAMS = ("M", "B", "K")


@dataclass(frozen=True)
class EstimationConfig:
    """One scheme-2 experiment."""

    experiment: str = "estimation-cart"
    model: str = "cart"                         # cart | arm
    estimate: str = "M"                         # which parameters the network outputs: M or MBK
    psi: str = "analytic"                       # analytic | learned (arm: expert networks) | structured (arm: experts
                                                # on a learned tip kinematics, manip.scheme2.kinematic)
    estimator: str = "network"                  # network | supervised | true | least-squares | adaptive | composite | history
                                                # | window-fit | external (a user's, manip.ladder.external)
    M_range: tuple[float, ...] = (1.0, 9.0)     # training range [kg]; one value = known
    B_range: tuple[float, ...] = (0.0,)         # [N s/m]
    K_range: tuple[float, ...] = (0.0,)         # [N/m]
    objects: tuple[Payload, ...] = ()           # train on these instead of the range
    test_objects: tuple[Payload, ...] = ()      # tested after learning, frozen (at least two: holds follow switches)
    hidden: int = 30                            # estimation network hidden units
    psi_hidden: int = 32                        # hidden units of each learned Psi expert (structured: the tip's)
    psi_activation: str = "tanh"                # structured: the tip network's activation, tanh | sin
    eta_est: float = 1e-3                       # learning rate of the estimation network (network, supervised), per sample
    eta_psi: float = 1e-5                       # learning rate of the Psi experts, per sample (structured: Adam's)
    calibration: str = "middle"                 # structured: the calibration object, held after learning: middle (of
                                                # the ranges) | M,B,K [kg, N s/m, N/m] | none (the outputs up to a scale)
    calibration_seconds: float = 10.0           # how long it is held [s]; its torque over the hold sets the units
    eta_hist: float = 0.01                      # history network: step of its normalised update per block [log units]
    eta_final: float = 1.0                      # the rates decay exponentially to this fraction by the end of learning
    error_signal: str = "feedback"              # network, history: what they learn from: feedback (u_fb, FEL) | exact
                                                # (the exact command error u - u_ff, Section 6.2; simulation only)
    window: float = 0.0                         # least-squares window [s]; 0 = 3 somatic_stride dt, the span of the network's four samples
    adapt_rate: float = 10.0                    # adaptive, composite: gamma [1/s]; Gamma_j = gamma / E|Psi_j|^2 (estimators.adapt)
    composite_weight: float = 1.0               # weight of the payload-torque prediction error beside the feedback error (composite, history)
    history_blocks: int = 24                    # history network: complete blocks of past samples it sees
    history_tap: float = 0.016                  # history network: block length [s]
    history_horizon: int = 8                    # history network: blocks over which its prediction error is measured
    evidence: str = "auto"                      # history network: sample (each sample's Psi of the measured q, q', q'')
                                                # | weak (the weak form of the measured q, manip.estimators.weakform)
                                                # | auto: weak under sensor noise, sample without
                                                # | off (cue=on: learn as auto, test on the visual prior alone)
    cue: str = "off"                            # history: on = the visual prior of Section 7 (manip.integrated.look)
    classes: str = ""                           # object classes to learn on (manip.physics.payloads.CLASS_SETS); "" none
    class_box: float = 0.08                     # a class's objects lie within +-class_box of its mean, per parameter
    cue_shown: str = "own"                      # test holds show: own (each object's cue) | next (the next class's,
                                                # cyclically: a misleading look) | unknown (retina.UNKNOWN_CUE)
    modules: int = 4                            # cue=on: modules the visual gate weighs (at least the classes)
    eta_module: float = 0.05                    # cue=on: the modules' step toward the somatic estimate, per hold
    eta_gate: float = 0.5                       # cue=on: the gate's step, per hold
    sensor_noise: str = "off"                   # off | realistic[:S] | encoder[:S] | "sq,sv,sa": what is measured
                                                # (manip.physics.sensors)
    sensor_delay: float = 0.0                   # sensor latency [s], a whole number of 2 ms steps
    model_error: float = 0.0                    # the controller's bare-arm model: link masses, inertias x (1 + model_error)
    seeds: int = 8
    seed: int = 0
    sim_seconds: float = 2000.0                 # learning phase [s] (estimators that do not learn skip it)
    test_holds: int = 4                         # holds per test object, each entered by a switch
    test_hold: float = 1.5                      # length of one test hold [s]
    epoch: float = 1.0                          # an object is held this long in learning [s]
    traj_lam: float = DEFAULT_SPECS["cart"].lam            # OU pole [1/s]
    traj_std: tuple[float, ...] = DEFAULT_SPECS["cart"].std  # OU position std per dof [m or rad]
    traj_center: tuple[float, ...] = DEFAULT_SPECS["cart"].center  # OU mean position per dof
    kp: tuple[float, ...] = GAINS["cart"][0]    # feedback gains per dof (manip.physics.feedback)
    kd: tuple[float, ...] = GAINS["cart"][1]
    somatic_scale: tuple[float, ...] = ()       # divisors of (x'', x', x, u) per dof; () = auto
    normalize_samples: bool = False             # each somatic sample (x'', x', x, u) scaled to unit length
    somatic_stride: int = 1                     # the 4 somatic samples are this many 2 ms steps apart (1: the last four)
    hold: float = 0.0                           # network only: hold each estimate where |Psi_j| < hold * its RMS; 0 = off
    metric_every: float = 10.0                  # [s]
    trace_seconds: float = 10.0                 # full-rate signals kept at the end of learning [s]
    checkpoint_every: float = 1000.0            # [s] of simulated time
    threads: int = 0                            # parallel seed groups; 0 = one per core

    @property
    def ndof(self) -> int:
        return len(self.traj_std)

    @property
    def est_index(self) -> list[int]:
        return [PARAMS.index(c) for c in self.estimate]

    @property
    def learns(self) -> bool:
        return self.estimator in LEARNING or self.psi == "structured"  # structured: its experts learn

    def ranges(self) -> np.ndarray:
        """(3, 2) lower and upper bound of M, B, K."""
        return np.array([[r[0], r[-1]] for r in (self.M_range, self.B_range, self.K_range)], dtype=float)

    @property
    def weak_evidence(self) -> bool:
        """The estimator regresses on the weak form of the measured q (window-fit; history as ``evidence`` says)."""
        if self.estimator == "window-fit":
            return True
        if self.estimator != "history":
            return False
        noisy = not sensors.parse(self.sensor_noise, self.model).exact
        return self.evidence == "weak" or (self.evidence in ("auto", "off") and noisy)

    def calibration_object(self) -> Payload | None:
        """The calibration object of psi=structured (None: none, or another Psi)."""
        if self.psi != "structured" or self.calibration.strip().lower() == "none":
            return None
        if self.calibration.strip().lower() == "middle":
            return Payload("calibration", *(float(v) for v in self.ranges().mean(axis=1)))
        try:
            values = [float(v) for v in self.calibration.split(",")]
        except ValueError:
            values = []
        if len(values) != 3:
            raise InputError(f"calibration={self.calibration!r}: expected middle, none or M,B,K such as 5,4.5,5")
        obj = Payload("calibration", *values)
        if not all(lo <= v <= hi for v, (lo, hi) in zip(obj.params, self.ranges())):
            raise InputError(f"calibration={self.calibration!r}: expected an object inside the training ranges")
        return obj

    def _check_classes(self) -> None:
        """Section 7's settings: cue, classes, class_box, cue_shown, modules."""
        if self.cue not in ("on", "off"):
            raise InputError(f"cue {self.cue!r}: expected on or off")
        if self.cue_shown not in ("own", "next", "unknown"):
            raise InputError(f"cue_shown {self.cue_shown!r}: expected own, next or unknown")
        if self.classes:
            classes = class_set(self.classes)
            if not 0 < self.class_box < 0.5:
                raise InputError(f"class_box={self.class_box!r}: expected a fraction between 0 and 0.5")
            for name, mean, _ in classes:
                for v, (lo, hi), p in zip(mean, self.ranges(), PARAMS):
                    if not (lo <= v * (1 - self.class_box) and v * (1 + self.class_box) <= hi):
                        raise InputError(f"class {name}: its box of {p} +-{self.class_box:g} leaves the training "
                                         f"range {lo:g}-{hi:g}")
        if self.cue_shown != "own" and not self.classes:
            raise InputError(f"cue_shown={self.cue_shown}: needs object classes (classes=...)")
        if self.cue_shown != "own" and any(o.cue is None for o in self.test_objects):
            raise InputError(f"cue_shown={self.cue_shown}: every test object needs a cue")
        if self.cue == "on":
            if self.estimator != "history" or not self.weak_evidence:
                raise InputError("cue=on: the history network on weak-form evidence (estimator=history, "
                                 "sensor noise on or evidence=weak)")
            if not self.classes:
                raise InputError("cue=on: the visual prior learns on object classes (classes=arm or cart)")
            if self.modules < len(class_set(self.classes)):
                raise InputError(f"modules={self.modules}: expected at least one per class "
                                 f"({len(class_set(self.classes))})")
            if any(o.cue is None or o.cue >= len(CUES) for o in self.test_objects):
                raise InputError(f"cue=on: every test object needs a cue in 0..{len(CUES) - 1} (--object gives "
                                 f"object i cue i; {UNKNOWN_CUE} is the one no class uses)")
        elif self.evidence == "off":
            raise InputError("evidence=off is the visual prior alone: it needs cue=on")
        for name in ("eta_module", "eta_gate"):
            if not getattr(self, name) >= 0:
                raise InputError(f"{name}={getattr(self, name)!r}: expected >= 0")

    def window_samples(self, dt: float) -> int:
        """Samples in the least-squares window: those no older than ``window`` seconds."""
        w = self.window or 3 * self.somatic_stride * dt
        return int(np.floor(w / dt + 1e-9)) + 1

    def resolved(self) -> "EstimationConfig":
        if self.model not in ("cart", "arm"):
            raise InputError(f"model {self.model!r}: expected cart or arm")
        if self.estimate not in ("M", "MBK"):
            raise InputError(f"estimate {self.estimate!r}: expected M or MBK")
        if self.psi not in ("analytic", "learned", "structured"):
            raise InputError(f"psi {self.psi!r}: expected analytic, learned or structured")
        if self.psi == "structured" and (self.model != "arm" or self.estimate != "MBK"):
            raise InputError("psi=structured: the arm with M, B and K estimated (model=arm, estimate=MBK)")
        if self.psi_activation not in ("tanh", "sin"):
            raise InputError(f"psi_activation {self.psi_activation!r}: expected tanh or sin")
        if not 0 < self.calibration_seconds <= 10.0:
            raise InputError(f"calibration_seconds={self.calibration_seconds!r}: expected more than 0 and at most 10 s")
        self.calibration_object()  # validates
        if self.estimator not in ESTIMATORS:
            raise InputError(f"estimator {self.estimator!r}: expected one of {', '.join(ESTIMATORS)}")
        if self.evidence not in ("auto", "sample", "weak", "off"):
            raise InputError(f"evidence {self.evidence!r}: expected auto, sample, weak or off")
        self._check_classes()
        if self.error_signal not in ("feedback", "exact"):
            raise InputError(f"error_signal {self.error_signal!r}: expected feedback or exact")
        if self.error_signal == "exact" and self.estimator not in ("network", "history"):
            raise InputError(f"error_signal=exact is for the estimators that learn by FEL (network, history), "
                             f"not {self.estimator}")
        if self.psi == "structured" and self.estimator not in ("history", "least-squares"):
            raise InputError(f"psi=structured: estimator=history or least-squares, not {self.estimator}")
        if self.psi == "learned" and self.estimator not in ("network", "supervised", "history"):
            raise InputError(f"estimator {self.estimator} works with the analytic Psi: use psi=analytic")
        nd = 1 if self.model == "cart" else 2
        for name in ("traj_std", "traj_center", "kp", "kd"):
            if len(getattr(self, name)) != nd:
                raise InputError(f"{name}={getattr(self, name)}: expected {nd} value(s), one per joint")
        if min(self.kp) <= 0 or min(self.kd) <= 0:
            raise InputError(f"kp={self.kp}, kd={self.kd}: expected gains > 0")
        if any(len(getattr(self, f"{p}_range")) not in (1, 2) for p in PARAMS):
            raise InputError(f"M_range, B_range, K_range = {self.M_range}, {self.B_range}, {self.K_range}: expected one value or lo,hi each")
        r = self.ranges()
        for j, p in enumerate(PARAMS):
            rng = getattr(self, f"{p}_range")
            if len(rng) not in (1, 2) or not np.isfinite(rng).all() or r[j, 0] > r[j, 1] or r[j, 0] < 0 or \
                    (p == "M" and r[j, 0] <= 0):
                raise InputError(f"{p}_range={rng}: expected one value or lo,hi with "
                                 f"0 {'<' if p == 'M' else '<='} lo <= hi")
            if p in self.estimate and not r[j, 1] > 0:
                raise InputError(f"{p}_range={rng}: an estimated parameter needs a range with a top > 0")
            if p not in self.estimate and r[j, 0] != r[j, 1]:
                raise InputError(f"{p}_range={rng}: {p} is not estimated (estimate={self.estimate}), so it is known: "
                                 "give one value")
        for o in (*self.objects, *self.test_objects):
            for j, p in enumerate(PARAMS):
                if p not in self.estimate and getattr(o, p) != r[j, 0]:
                    raise InputError(f"object {o.name}: {p}={getattr(o, p)}, but {p} is known to be {r[j, 0]}")
        if len(self.test_objects) < 2:
            raise InputError("test_objects: expected at least two (every test hold is entered by a switch)")
        if len({o.name for o in self.test_objects}) < len(self.test_objects):
            raise InputError("test_objects: names must differ")
        for name in ("sim_seconds", "epoch", "traj_lam", "metric_every", "trace_seconds", "checkpoint_every",
                     "history_tap"):
            if not getattr(self, name) > 0:
                raise InputError(f"{name}={getattr(self, name)!r}: expected > 0")
        for name in ("eta_est", "eta_psi", "eta_hist", "eta_final", "window", "adapt_rate", "composite_weight", "hold"):
            if not getattr(self, name) >= 0:
                raise InputError(f"{name}={getattr(self, name)!r}: expected >= 0")
        if not self.test_hold > max(recognition.PROBES):
            raise InputError(f"test_hold={self.test_hold!r}: expected > {max(recognition.PROBES)} s, the last probe")
        if min(self.hidden, self.psi_hidden, self.seeds, self.somatic_stride, self.test_holds,
               self.history_blocks, self.history_horizon) < 1 or self.seed < 0:
            raise InputError("hidden, psi_hidden, seeds, somatic_stride, test_holds, history_blocks, history_horizon "
                             "must be >= 1, seed >= 0")
        sensors.parse(self.sensor_noise, self.model)  # validates
        steps = self.sensor_delay / 0.002
        if not (0 <= self.sensor_delay <= 1.0) or abs(steps - round(steps)) > 1e-6:
            raise InputError(f"sensor_delay={self.sensor_delay!r}: expected a whole number of 2 ms steps from 0 to 1 s")
        if not -0.5 < self.model_error < 0.5:
            raise InputError(f"model_error={self.model_error!r}: expected a fraction between -0.5 and 0.5")
        scale = self.somatic_scale or auto_somatic_scale(self)
        if len(scale) != 4 * nd or min(scale) <= 0:
            raise InputError(f"somatic_scale {scale}: expected {4 * nd} numbers > 0")
        return dataclasses.replace(self, somatic_scale=tuple(round(float(v), 4) for v in scale))


def auto_somatic_scale(cfg: EstimationConfig) -> tuple[float, ...]:
    """Per dof, the stationary std of the desired x'', x', x, and the RMS command that the
    middle of the training range needs on a 20 s sample of the desired trajectory."""
    tr = OUTrajectory(OUSpec(cfg.traj_lam, cfg.traj_std, cfg.traj_center), 0.002, [np.random.default_rng(12345)])
    xd = tr.sample(10000)
    u = known_and_psi(cfg.model, xd, cfg.ranges().mean(axis=1), [], _arm() if cfg.model == "arm" else None)[0][0]
    u_rms, std = np.sqrt((u**2).mean(axis=0)), tr.stationary_std()
    return tuple(v for d in range(cfg.ndof) for v in (*std[d], u_rms[d]))


@functools.lru_cache(maxsize=1)
def _arm():
    """ArmParams of the packaged two-link arm."""
    return twolink.arm_params(Plant("arm", 1).model)


def known_and_psi(model: str, xd: np.ndarray, known: np.ndarray, est: list[int], arm=None):
    """For desired trajectories xd (N, T, ndof, 3): (tau_known (N, T, ndof), Psi (N, T, P, ndof))
    with P = len(est). tau_known holds the bare arm's tau_idm (arm) and the known parameters'
    terms; ``known`` (3,) gives M, B, K where they are known (ignored where estimated)."""
    if model == "cart":
        psi = xd[:, :, 0, :, None]  # (N, T, 3, 1): Psi_M, Psi_B, Psi_K = x'', x', x
        base = np.zeros(xd.shape[:2] + (1,))
    else:
        psi = twolink.psi(xd[..., POS], xd[..., VEL], xd[..., 0], arm.l1, arm.l2)  # (N, T, 3, 2)
        base = twolink.arm_inverse_dynamics(xd[..., POS], xd[..., VEL], xd[..., 0], arm)
    others = [j for j in range(3) if j not in est]
    tau_known = base + np.einsum("j,ntji->nti", np.asarray(known, float)[others], psi[:, :, others])
    return tau_known, np.ascontiguousarray(psi[:, :, est])


def psi_rms(cfg: "EstimationConfig", spec: OUSpec, known, arm) -> np.ndarray:
    """RMS of each estimated parameter's Psi_j over 20 s of desired trajectory (P,)."""
    xd = OUTrajectory(spec, 0.002, [np.random.default_rng(54321)]).sample(10000)
    return np.sqrt((known_and_psi(cfg.model, xd, known, cfg.est_index, arm)[1] ** 2).sum(-1).mean(axis=(0, 1)))


def regression_condition(cfg: "EstimationConfig", n_samples: int = N_SOMATIC, stride: int | None = None,
                         n_steps: int = 20000) -> float:
    """How well ``n_samples`` samples ``stride`` steps apart (default: the network's four somatic
    samples) can determine the estimated parameters at all: the median condition number of the
    stacked equations tau_payload = sum_j p_j Psi_j at the sample times (rows: joints x
    samples; columns: parameters, each scaled to unit norm), over a desired trajectory. Large
    means the samples are nearly collinear in parameter space."""
    stride = cfg.somatic_stride if stride is None else stride
    spec = OUSpec(cfg.traj_lam, cfg.traj_std, cfg.traj_center)
    lag = (n_samples - 1) * stride
    xd = OUTrajectory(spec, 0.002, [np.random.default_rng(777)]).sample(n_steps + lag)
    arm = _arm() if cfg.model == "arm" else None
    psi = known_and_psi(cfg.model, xd, cfg.ranges().mean(axis=1), cfg.est_index, arm)[1][0]  # (T, P, nd)
    conds = []
    for t in range(lag, n_steps + lag, 97):
        A = psi[t - lag:t + 1:stride].transpose(0, 2, 1).reshape(-1, psi.shape[1])
        conds.append(np.linalg.cond(A / np.linalg.norm(A, axis=0)))
    return float(np.median(conds))


def psi_features(xd: np.ndarray, scale: np.ndarray, center: np.ndarray) -> np.ndarray:
    """Inputs of the learned Psi experts: scaled desired (x'', x', x - center) per dof, (N, T, 3 ndof)."""
    f = xd.copy()
    f[..., POS] -= center
    return np.ascontiguousarray((f / scale[:, :3]).reshape(xd.shape[0], xd.shape[1], -1))


def config_to_json(cfg: EstimationConfig) -> dict:
    d = dataclasses.asdict(cfg)
    d["objects"] = [dataclasses.asdict(o) for o in cfg.objects]
    d["test_objects"] = [dataclasses.asdict(o) for o in cfg.test_objects]
    return d


def config_from_json(d: dict) -> EstimationConfig:
    names = {f.name for f in dataclasses.fields(EstimationConfig)}
    if "sensor_delay" not in d:  # a run made before the weak-form evidence: its history network regressed on samples
        d = {**d, "evidence": "sample"}
    d = {k: v for k, v in d.items() if k in names}
    try:
        for k in ("objects", "test_objects"):
            d[k] = tuple(Payload(**o) for o in d[k])
        for k, v in d.items():
            if isinstance(v, list):
                d[k] = tuple(v)
        return EstimationConfig(**d)
    except (KeyError, TypeError) as exc:
        raise InputError(f"config: not a scheme-2 configuration ({exc})") from None


def _objs(*specs) -> tuple[Payload, ...]:
    return tuple(Payload(n, *p) for n, p in specs)


# The named experiments. Cart: the paper's Fig. 16 (mass only, B = K = 0). Arm: eqns 10-17.
EXPERIMENTS: dict[str, EstimationConfig] = {
    "estimation-cart": EstimationConfig(
        objects=_objs(*((f"m{m:g}", (m, 0.0, 0.0)) for m in (1, 3, 5, 7, 9))),
        test_objects=_objs(("m1", (1, 0, 0)), ("m5", (5, 0, 0)), ("m9", (9, 0, 0)), ("m2", (2, 0, 0)),
                           ("m4.5", (4.5, 0, 0)), ("m6.5", (6.5, 0, 0)), ("m8", (8, 0, 0)),
                           ("m0.5", (0.5, 0, 0)), ("m12", (12, 0, 0))),
        eta_est=3e-6, normalize_samples=True, hold=1.0, sim_seconds=10000.0),
    "estimation-arm": EstimationConfig(
        experiment="estimation-arm", model="arm", estimate="MBK", M_range=(1.0, 9.0), B_range=(1.0, 8.0),
        K_range=(1.0, 9.0), hidden=64, traj_std=DEFAULT_SPECS["arm"].std, traj_center=DEFAULT_SPECS["arm"].center,
        kp=GAINS["arm"][0], kd=GAINS["arm"][1], eta_est=1e-3, eta_final=0.1, hold=1.0, sim_seconds=6000.0,
        test_objects=_objs(("alpha", (1, 2, 8)), ("beta", (5, 7, 4)), ("gamma", (8, 3, 1)),
                           ("alpha'", (2, 3, 7)), ("beta'", (4, 6, 5)), ("gamma'", (9, 2, 2)),
                           ("light", (0.5, 0.5, 0.5)), ("heavy", (12, 10, 12)))),
}
EXPERIMENTS["estimation-arm-learned"] = dataclasses.replace(EXPERIMENTS["estimation-arm"],
                                                            experiment="estimation-arm-learned", psi="learned",
                                                            eta_psi=1e-6)
# the project's departure from the paper (README, "An estimation network that recognises")
for _name in ("estimation-cart", "estimation-arm", "estimation-arm-learned"):
    _new = _name.replace("-learned", "") + "-history" + ("-learned" if "learned" in _name else "")
    EXPERIMENTS[_new] = dataclasses.replace(EXPERIMENTS[_name], experiment=_new, estimator="history", sim_seconds=600.0)
# Issue "learned Psi made to hold": experts whose form rules out a mix of the Psi_j (manip.scheme2.kinematic)
EXPERIMENTS["estimation-arm-history-structured"] = dataclasses.replace(
    EXPERIMENTS["estimation-arm-history"], experiment="estimation-arm-history-structured", psi="structured",
    psi_hidden=8, psi_activation="sin", eta_psi=1e-2, sim_seconds=3000.0)
# Section 6.3: the cart with M, B and K all estimated, over the ranges of manip.physics.payloads.SPREAD_RANGES,
# tested on held-out objects inside them (manip.study.objects_experts)
EXPERIMENTS["estimation-cart-mbk-history"] = dataclasses.replace(
    EXPERIMENTS["estimation-cart-history"], experiment="estimation-cart-mbk-history", estimate="MBK",
    M_range=SPREAD_RANGES[0], B_range=SPREAD_RANGES[1], K_range=SPREAD_RANGES[2], objects=(),
    test_objects=object_set("spread-test"))
# Section 7: a visual prior that recognises before contact, refined by somatic evidence (manip.integrated.look),
# learned on object classes under realistic sensing; cue=off is the history network alone on the same objects
for _model, _base in (("arm", "estimation-arm-history"), ("cart", "estimation-cart-history")):
    EXPERIMENTS[f"integrated-{_model}"] = dataclasses.replace(
        EXPERIMENTS[_base], experiment=f"integrated-{_model}", cue="on", classes=_model, objects=(),
        test_objects=class_test_objects(_model), sensor_noise="realistic", sim_seconds=1200.0)
