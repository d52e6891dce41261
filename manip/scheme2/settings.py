"""The groups of a scheme-2 configuration (manip.scheme2.config.EstimationConfig), each a frozen
dataclass that checks itself: the desired trajectory and feedback, the sensing, the estimation
network, the history network, the regressing and adaptive rungs, the learned Psi, Section 7's
look, and the run. Every field keeps the flat name that ``--set FIELD=VALUE`` and config.json
use (``EstimationConfig.sensor_noise`` reads ``EstimationConfig.sensing.sensor_noise``)."""
from __future__ import annotations

from dataclasses import dataclass

from ..errors import InputError
from ..estimators import recognition
from ..physics import sensors
from ..physics.feedback import GAINS
from ..physics.payloads import class_set
from ..physics.trajectory import DEFAULT_SPECS


def _at_least(group, names, bound: float, strict: bool) -> None:
    """Each field of ``names`` is > bound (strict) or >= bound, else one line of InputError."""
    for name in names:
        v = getattr(group, name)
        if not (v > bound if strict else v >= bound):
            raise InputError(f"{name}={v!r}: expected {'>' if strict else '>='} {bound:g}")


@dataclass(frozen=True)
class TrajectorySettings:
    """The desired trajectory (an Ornstein-Uhlenbeck process) and the fixed feedback."""

    traj_lam: float = DEFAULT_SPECS["cart"].lam            # OU pole [1/s]
    traj_std: tuple[float, ...] = DEFAULT_SPECS["cart"].std  # OU position std per dof [m or rad]
    traj_center: tuple[float, ...] = DEFAULT_SPECS["cart"].center  # OU mean position per dof
    kp: tuple[float, ...] = GAINS["cart"][0]    # feedback gains per dof (manip.physics.feedback)
    kd: tuple[float, ...] = GAINS["cart"][1]

    def check(self, nd: int) -> None:
        for name in ("traj_std", "traj_center", "kp", "kd"):
            if len(getattr(self, name)) != nd:
                raise InputError(f"{name}={getattr(self, name)}: expected {nd} value(s), one per joint")
        if min(self.kp) <= 0 or min(self.kd) <= 0:
            raise InputError(f"kp={self.kp}, kd={self.kd}: expected gains > 0")
        _at_least(self, ("traj_lam",), 0.0, True)


@dataclass(frozen=True)
class SensingSettings:
    """What is measured and how well the controller knows the bare plant."""

    sensor_noise: str = "off"     # off | realistic[:S] | encoder[:S] | "sq,sv,sa": what is measured
                                  # (manip.physics.sensors)
    sensor_delay: float = 0.0     # sensor latency [s], a whole number of 2 ms steps
    model_error: float = 0.0      # the controller's bare-arm model: link masses, inertias x (1 + model_error)

    def check(self, model: str) -> None:
        sensors.parse(self.sensor_noise, model)  # validates
        steps = self.sensor_delay / 0.002
        if not (0 <= self.sensor_delay <= 1.0) or abs(steps - round(steps)) > 1e-6:
            raise InputError(f"sensor_delay={self.sensor_delay!r}: expected a whole number of 2 ms steps from 0 to 1 s")
        if not -0.5 < self.model_error < 0.5:
            raise InputError(f"model_error={self.model_error!r}: expected a fraction between -0.5 and 0.5")


@dataclass(frozen=True)
class NetworkSettings:
    """The paper's estimation network (rungs network, supervised) and what it learns from."""

    hidden: int = 30                  # estimation network hidden units
    eta_est: float = 1e-3             # its learning rate, per sample
    error_signal: str = "feedback"    # network, history: what they learn from: feedback (u_fb, FEL) | exact
                                      # (the exact command error u - u_ff, Section 6.2; simulation only)
    somatic_scale: tuple[float, ...] = ()  # divisors of (x'', x', x, u) per dof; () = auto
    normalize_samples: bool = False   # each somatic sample (x'', x', x, u) scaled to unit length
    somatic_stride: int = 1           # the 4 somatic samples are this many 2 ms steps apart (1: the last four)
    hold: float = 0.0                 # network only: hold each estimate where |Psi_j| < hold * its RMS; 0 = off

    def check(self, estimator: str) -> None:
        if self.error_signal not in ("feedback", "exact"):
            raise InputError(f"error_signal {self.error_signal!r}: expected feedback or exact")
        if self.error_signal == "exact" and estimator not in ("network", "history"):
            raise InputError(f"error_signal=exact is for the estimators that learn by FEL (network, history), "
                             f"not {estimator}")
        _at_least(self, ("eta_est", "hold"), 0.0, False)
        _at_least(self, ("hidden", "somatic_stride"), 1, False)


@dataclass(frozen=True)
class HistorySettings:
    """The history network: an estimation network with memory (manip.estimators.evidence)."""

    eta_hist: float = 0.01        # step of its normalised update per block [log units]
    history_blocks: int = 24      # complete blocks of past samples it sees
    history_tap: float = 0.016    # block length [s]
    history_horizon: int = 8      # blocks over which its prediction error is measured
    weak_functions: int = 0       # weights over a weak-form segment (0: 2 for a point payload, 4 with shape or
                                  # structured experts, 6 for those whitened: manip.scheme2.loop.weak_functions)
    weak_weights: str = "equal"   # equal | noise: the weights orthonormal under the noise each adds (the
                                  # segment's least squares generalised, manip.estimators.weakform.whitened)
                                  # | auto: noise under white q noise (realistic, three stds), else equal
    history_prior: str = "learned"  # learned (its precision learned with the weights) | range (on the weak form: the
                                  # Bayesian prior of a uniform draw over the training range, against the segment's
                                  # noise, manip.estimators.weakform.segment_noise; not learned)
    segment_fit: str = "off"      # off | output-error (psi=structured on the weak form: 0.5 s after a switch, the
                                  # segment since the detected switch fitted by output error on the experts,
                                  # manip.learned_psi.segment_fit, reported beside the network's estimate; the
                                  # command keeps the network's) | auto: output-error under white q noise
                                  # (realistic, three stds; not encoder)
    evidence: str = "auto"        # sample (each sample's Psi of the measured q, q', q'') | weak (the weak form of
                                  # the measured q, manip.estimators.weakform) | auto: sample without sensor noise,
                                  # under noise output-error (weak with the look); psi=structured: weak
                                  # | off (cue=on: learn as auto, test on the visual prior alone)
                                  # | output-error (the output-error estimator's evidence over the segment, its
                                  # switches the weak form's detector's: manip.kernels.output_error_rung)

    def check(self) -> None:
        if self.evidence not in ("auto", "sample", "weak", "off", "output-error"):
            raise InputError(f"evidence {self.evidence!r}: expected auto, sample, weak, off or output-error")
        _at_least(self, ("history_tap",), 0.0, True)
        _at_least(self, ("eta_hist",), 0.0, False)
        _at_least(self, ("history_blocks", "history_horizon"), 1, False)
        if not 0 <= self.weak_functions <= 10:
            raise InputError(f"weak_functions={self.weak_functions!r}: expected 0 (the default) to 10")
        if self.weak_weights not in ("equal", "noise", "auto"):
            raise InputError(f"weak_weights {self.weak_weights!r}: expected equal, noise or auto")
        if self.segment_fit not in ("off", "output-error", "auto"):
            raise InputError(f"segment_fit {self.segment_fit!r}: expected off, output-error or auto")
        if self.history_prior not in ("learned", "range"):
            raise InputError(f"history_prior {self.history_prior!r}: expected learned or range")


@dataclass(frozen=True)
class AdaptiveSettings:
    """The rungs that regress or adapt without a learning phase: least squares' window, the
    adaptive laws' gain, and the weight of the payload-torque prediction error."""

    window: float = 0.0             # least-squares window [s]; 0 = 3 somatic_stride dt, the span of the
                                    # network's four samples
    adapt_rate: float = 10.0        # adaptive, composite: gamma [1/s]; Gamma_j = gamma / E|Psi_j|^2
                                    # (manip.estimators.adaptive)
    composite_weight: float = 1.0   # weight of the payload-torque prediction error beside the feedback error
                                    # (composite, history)

    def check(self) -> None:
        _at_least(self, ("window", "adapt_rate", "composite_weight"), 0.0, False)


@dataclass(frozen=True)
class LearnedPsiSettings:
    """The Psi experts learned beside the estimate (psi=learned, structured)."""

    psi_hidden: int = 32            # hidden units of each learned Psi expert (structured: the tip's)
    psi_activation: str = "tanh"    # structured: the tip network's activation, tanh | sin
    eta_psi: float = 1e-5           # learning rate of the Psi experts, per sample (structured: Adam's)
    calibration: str = "middle"     # structured: the calibration object, held after learning: middle (of
                                    # the ranges) | M,B,K [kg, N s/m, N/m] | none (the outputs up to a scale)
    calibration_seconds: float = 10.0  # how long it is held [s]; its torque over the hold sets the units
    psi_model_error: float = 0.02   # structured: the experts' error, as a fraction of the payload's torque, that
                                    # the weak form's switch detector allows beside the sensor's noise

    def check(self) -> None:
        if self.psi_activation not in ("tanh", "sin"):
            raise InputError(f"psi_activation {self.psi_activation!r}: expected tanh or sin")
        if not 0 < self.calibration_seconds <= 10.0:
            raise InputError(f"calibration_seconds={self.calibration_seconds!r}: expected more than 0 and at most 10 s")
        _at_least(self, ("eta_psi",), 0.0, False)
        _at_least(self, ("psi_hidden",), 1, False)
        _at_least(self, ("psi_model_error",), 0.0, False)


@dataclass(frozen=True)
class LookSettings:
    """Section 7: object classes and the visual prior (cue=on, manip.integrated.look)."""

    cue: str = "off"        # history: on = the visual prior of Section 7 (manip.integrated.look)
    classes: str = ""       # object classes to learn on (manip.physics.payloads.CLASS_SETS); "" none
    class_box: float = 0.08  # a class's objects lie within +-class_box of its mean, per parameter
    cue_shown: str = "own"  # test holds show: own (each object's cue) | next (the next class's, cyclically: a
                            # misleading look) | unknown (retina.UNKNOWN_CUE)
    modules: int = 4        # cue=on: modules the visual gate weighs (at least the classes)
    eta_module: float = 0.05  # cue=on: the modules' step toward the somatic estimate, per hold
    eta_gate: float = 0.5   # cue=on: the gate's step, per hold

    def check(self) -> None:
        if self.cue not in ("on", "off"):
            raise InputError(f"cue {self.cue!r}: expected on or off")
        if self.cue_shown not in ("own", "next", "unknown"):
            raise InputError(f"cue_shown {self.cue_shown!r}: expected own, next or unknown")
        if self.classes:
            class_set(self.classes)  # validates the name
            if not 0 < self.class_box < 0.5:
                raise InputError(f"class_box={self.class_box!r}: expected a fraction between 0 and 0.5")
        if self.cue_shown != "own" and not self.classes:
            raise InputError(f"cue_shown={self.cue_shown}: needs object classes (classes=...)")
        if self.cue == "on" and not self.classes:
            raise InputError("cue=on: the visual prior learns on object classes (classes=arm or cart)")
        if self.cue == "on" and self.modules < len(class_set(self.classes)):
            raise InputError(f"modules={self.modules}: expected at least one per class "
                             f"({len(class_set(self.classes))})")
        _at_least(self, ("eta_module", "eta_gate"), 0.0, False)


@dataclass(frozen=True)
class RunSettings:
    """Seeds, phases and what is recorded."""

    seeds: int = 8
    seed: int = 0
    sim_seconds: float = 2000.0    # learning phase [s] (estimators that do not learn skip it)
    test_holds: int = 4            # holds per test object, each entered by a switch
    test_hold: float = 1.5         # length of one test hold [s]
    epoch: float = 1.0             # an object is held this long in learning [s]
    eta_final: float = 1.0         # the rates decay exponentially to this fraction by the end of learning
    metric_every: float = 10.0     # [s]
    trace_seconds: float = 10.0    # full-rate signals kept at the end of learning [s]
    checkpoint_every: float = 1000.0  # [s] of simulated time
    threads: int = 0               # parallel seed groups; 0 = one per core
    switch: str = "detected"       # detected | known: each test hold announces its switch to the weak-form
                                   # segment (an oracle: what a rung reaches with the switch known)

    def check(self) -> None:
        if self.switch not in ("detected", "known"):
            raise InputError(f"switch {self.switch!r}: expected detected or known")
        _at_least(self, ("sim_seconds", "epoch", "metric_every", "trace_seconds", "checkpoint_every"), 0.0, True)
        _at_least(self, ("eta_final",), 0.0, False)
        if not self.test_hold > max(recognition.PROBES):
            raise InputError(f"test_hold={self.test_hold!r}: expected > {max(recognition.PROBES)} s, the last probe")
        if min(self.seeds, self.test_holds) < 1 or self.seed < 0:
            raise InputError("seeds, test_holds must be >= 1, seed >= 0")


GROUPS = {"trajectory": TrajectorySettings, "sensing": SensingSettings, "network": NetworkSettings,
          "history": HistorySettings, "adaptive": AdaptiveSettings, "learned_psi": LearnedPsiSettings,
          "look": LookSettings, "run": RunSettings}
