"""What a scheme-2 experiment is: its configuration (`EstimationConfig`, every field with its
unit), the named experiments, and the desired trajectory's Psi and known torque that a
configuration implies (eqns 10-17). The closed loop that runs them is manip.scheme2.loop."""
from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..estimators.rungs import ESTIMATORS, LEARNING
from ..paper import N_SOMATIC
from ..physics import sensors
from ..physics.feedback import GAINS
from ..physics.feedforward import known_and_psi, packaged_arm
from ..physics.payloads import (
    COM_RANGE,
    GYRATION_RANGE,
    RIGID_PARAMS,
    SPREAD_RANGES,
    Payload,
    class_set,
    class_test_objects,
    object_set,
    rigid_params_of,
)
from ..physics.retina import CUES, UNKNOWN_CUE
from ..physics.trajectory import DEFAULT_SPECS, OUSpec, OUTrajectory
from .settings import (
    GROUPS,
    AdaptiveSettings,
    HistorySettings,
    LearnedPsiSettings,
    LookSettings,
    NetworkSettings,
    RunSettings,
    SensingSettings,
    TrajectorySettings,
)

PARAMS = ("M", "B", "K")
REPORTED_RIGID = ("M", "B", "K", "I", "cx", "cy")  # a rigid run reports M, B, K, I relative, cx, cy in metres
RIGID_RUNGS = ("true", "least-squares", "window-fit", "output-error", "history")  # those that regress on a regressor
FIELD_GROUP = {f.name: g for g, cls in GROUPS.items() for f in dataclasses.fields(cls)}  # flat name -> group


@dataclass(frozen=True, init=False)
class EstimationConfig:
    """One scheme-2 experiment: what it is (model, estimated parameters, Psi, the rung, ranges and
    objects) and its settings in groups (manip.scheme2.settings), each of which checks itself.

    Every setting keeps its flat name: ``EstimationConfig(sensor_noise="realistic")``,
    ``dataclasses.replace(cfg, history_tap=0.02)`` and ``cfg.sensor_noise`` reach into the group
    that holds it (settings.GROUPS; FIELD_GROUP maps each name to its group)."""

    experiment: str = "estimation-cart"
    model: str = "cart"                         # cart | arm
    estimate: str = "M"                         # which parameters are estimated: M, MBK, or rigid (the arm: a payload
                                                # with shape, the six linear parameters M, M cx, M cy, I, B, K)
    psi: str = "analytic"                       # analytic | learned (arm: expert networks) | structured (arm: experts
                                                # on a learned tip kinematics, manip.learned_psi.kinematic)
    estimator: str = "network"                  # a rung of manip.estimators.rungs.RUNGS
    M_range: tuple[float, ...] = (1.0, 9.0)     # training range [kg]; one value = known
    B_range: tuple[float, ...] = (0.0,)         # [N s/m]
    K_range: tuple[float, ...] = (0.0,)         # [N/m]
    objects: tuple[Payload, ...] = ()           # train on these instead of the range
    test_objects: tuple[Payload, ...] = ()      # tested after learning, frozen (at least two: holds follow switches)
    trajectory: TrajectorySettings = TrajectorySettings()
    sensing: SensingSettings = SensingSettings()
    network: NetworkSettings = NetworkSettings()
    history: HistorySettings = HistorySettings()
    adaptive: AdaptiveSettings = AdaptiveSettings()
    learned_psi: LearnedPsiSettings = LearnedPsiSettings()
    look: LookSettings = LookSettings()
    run: RunSettings = RunSettings()

    def __init__(self, **fields):
        """Keyword arguments only: the top-level fields, whole groups, and any group's field by its
        flat name (applied on top of the group given or its default)."""
        own = {f.name: f for f in dataclasses.fields(EstimationConfig)}
        unknown = sorted(set(fields) - set(own) - set(FIELD_GROUP))
        if unknown:
            raise TypeError(f"EstimationConfig: unexpected field(s) {', '.join(unknown)}")
        for name, f in own.items():
            value = fields.get(name, f.default)
            if name in GROUPS:
                value = dataclasses.replace(value, **{k: v for k, v in fields.items() if FIELD_GROUP.get(k) == name})
            object.__setattr__(self, name, value)

    def __getattr__(self, name: str):
        """A group's field by its flat name (cfg.sensor_noise is cfg.sensing.sensor_noise)."""
        group = FIELD_GROUP.get(name)
        if group is None:
            raise AttributeError(f"'EstimationConfig' has no attribute {name!r}")
        return getattr(object.__getattribute__(self, group), name)

    @classmethod
    def flat_types(cls) -> dict:
        """Every field ``--set`` can assign, by its flat name, with its type."""
        hints = typing.get_type_hints(cls)
        out = {name: typ for name, typ in hints.items() if name not in GROUPS}
        for group in GROUPS.values():
            out.update(typing.get_type_hints(group))
        return out

    def flat(self) -> dict:
        """Every field by its flat name (config.json's form)."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in GROUPS}
        for name in GROUPS:
            out.update(dataclasses.asdict(getattr(self, name)))
        return out

    @property
    def ndof(self) -> int:
        return len(self.traj_std)

    @property
    def rigid(self) -> bool:
        """The payload has shape: the six linear parameters are estimated (manip.physics.payloads.RIGID_PARAMS)."""
        return self.estimate == "rigid"

    @property
    def est_index(self) -> list[int]:
        """The estimated parameters' rows of the payload's regressor (M, B, K; rigid: RIGID_PARAMS)."""
        return list(range(len(RIGID_PARAMS))) if self.rigid else [PARAMS.index(c) for c in self.estimate]

    @property
    def params(self) -> tuple[str, ...]:
        """The estimated linear parameters, in the order of an estimate."""
        return RIGID_PARAMS if self.rigid else tuple(self.estimate)

    @property
    def reported(self) -> tuple[str, ...]:
        """What errors are reported of (error_vs_time): the estimated parameters, or a rigid payload's
        M, B, K, I (relative) and cx, cy (in metres)."""
        return REPORTED_RIGID if self.rigid else tuple(self.estimate)

    @property
    def mbk(self) -> str:
        """Which of M, B, K are estimated (the rest are known)."""
        return "MBK" if self.rigid else self.estimate

    def linear_ranges(self) -> np.ndarray:
        """(P, 2) the training range of each estimated linear parameter: M, B, K's own, and for a
        rigid payload M cx, M cy within +-M_hi COM_RANGE and I within [0, M_hi (g_hi^2 + 2 c^2)],
        the largest M times the largest gyration and offsets of the shape's ranges."""
        r = self.ranges()
        if not self.rigid:
            return r[self.est_index]
        m_hi, c = r[0, 1], max(abs(v) for v in COM_RANGE)
        inertia = m_hi * (GYRATION_RANGE[1] ** 2 + 2 * c * c)
        return np.array([r[0], [-m_hi * c, m_hi * c], [-m_hi * c, m_hi * c], [0.0, inertia], r[1], r[2]])

    def payload_row(self, obj: Payload) -> tuple[float, ...]:
        """What the plant is given for an object: (M, B, K), with shape (M, B, K, cx, cy, I_com)."""
        return (*obj.params, *obj.shape) if self.rigid else obj.params

    def true_params(self, payloads: np.ndarray) -> np.ndarray:
        """(N, P) the estimated linear parameters of payloads (N, 3) or, rigid, (N, 6) rows of payload_row."""
        return rigid_params_of(payloads) if self.rigid else np.ascontiguousarray(payloads[:, self.est_index])

    @property
    def learns(self) -> bool:
        return self.estimator in LEARNING or self.psi == "structured"  # structured: its experts learn

    def ranges(self) -> np.ndarray:
        """(3, 2) lower and upper bound of M, B, K."""
        return np.array([[r[0], r[-1]] for r in (self.M_range, self.B_range, self.K_range)], dtype=float)

    @property
    def weak_evidence(self) -> bool:
        """The estimator regresses on the weak form of the measured q (window-fit; history as ``evidence`` says)."""
        if self.estimator in ("window-fit", "output-error"):  # output-error: the weak form's switch detector
            return True
        if self.estimator != "history":
            return False
        noisy = not sensors.parse(self.sensor_noise, self.model).exact
        structured = self.psi == "structured"  # its experts' regressor in the weak form, noise-free too
        return self.evidence in ("weak", "output-error") or (self.evidence in ("auto", "off") and (noisy or structured))

    @property
    def history_evidence(self) -> str:
        """The history network's evidence: sample, weak or output-error. ``auto`` is sample without
        sensor noise, and under noise the output-error evidence, the nearest the bound
        (docs/information-limit.md), except where the weak form is what is read: the look (cue=on,
        evidence=off) and learned Psi (no model of the payload to replay; psi=structured reads the
        weak form of its experts, with its switch detector, with or without noise)."""
        if self.evidence in ("sample", "weak", "output-error"):
            return self.evidence
        if not self.weak_evidence:
            return "sample"
        return "weak" if self.evidence == "off" or self.cue == "on" or self.psi != "analytic" else "output-error"

    @property
    def white_q_noise(self) -> bool:
        """The sensors add white noise to q (sensor_noise realistic or three stds): not the encoder's
        rounding, nor exact sensing."""
        spec = sensors.parse(self.sensor_noise, self.model)
        return not spec.encoder and spec.std[0] > 0

    @property
    def _segment_fit_applies(self) -> bool:
        """The structured experts' history network on the weak form, M, B and K estimated."""
        return self.psi == "structured" and self.estimate == "MBK" and self.history_evidence == "weak"

    @property
    def fits_segment(self) -> bool:
        """The test holds fit the segment since the detected switch by output error on the structured
        experts (``segment_fit``; auto: under the white q noise its least squares assumes, where it applies)."""
        return self.segment_fit == "output-error" or (self.segment_fit == "auto" and self.white_q_noise
                                                       and self._segment_fit_applies)

    @property
    def output_error(self) -> bool:
        """The run keeps the output-error estimator: the rung itself, or the history network on its evidence."""
        return self.estimator == "output-error" or (self.estimator == "history"
                                                    and self.history_evidence == "output-error")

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

    def _check_look(self) -> None:
        """Section 7's settings against the rest: classes inside the ranges, cues on the test objects."""
        if self.classes:
            for name, mean, _ in class_set(self.classes):
                for v, (lo, hi), p in zip(mean, self.ranges(), PARAMS):
                    if not (lo <= v * (1 - self.class_box) and v * (1 + self.class_box) <= hi):
                        raise InputError(f"class {name}: its box of {p} +-{self.class_box:g} leaves the training "
                                         f"range {lo:g}-{hi:g}")
        if self.cue_shown != "own" and any(o.cue is None for o in self.test_objects):
            raise InputError(f"cue_shown={self.cue_shown}: every test object needs a cue")
        if self.cue == "on":
            if self.estimator != "history" or not self.weak_evidence or self.evidence == "output-error":
                raise InputError("cue=on: the history network on weak-form evidence (estimator=history, "
                                 "sensor noise on or evidence=weak)")
            if any(o.cue is None or o.cue >= len(CUES) for o in self.test_objects):
                raise InputError(f"cue=on: every test object needs a cue in 0..{len(CUES) - 1} (--object gives "
                                 f"object i cue i; {UNKNOWN_CUE} is the one no class uses)")
        elif self.evidence == "off":
            raise InputError("evidence=off is the visual prior alone: it needs cue=on")
        if self.switch == "known" and not self.weak_evidence:
            raise InputError("switch=known announces each test hold's switch to the weak-form segment: it needs a rung "
                             "on it (window-fit, output-error, or history under noise or with evidence=weak)")

    def _check_rung(self) -> None:
        """What the model, the estimated parameters, Psi and the rung allow together."""
        if self.model not in ("cart", "arm"):
            raise InputError(f"model {self.model!r}: expected cart or arm")
        if self.estimate not in ("M", "MBK", "rigid"):
            raise InputError(f"estimate {self.estimate!r}: expected M, MBK or rigid")
        if self.rigid and (self.model != "arm" or self.psi != "analytic" or self.estimator not in RIGID_RUNGS):
            raise InputError(f"estimate=rigid: the arm, the analytic Psi and a rung that regresses "
                             f"({', '.join(RIGID_RUNGS)}), not model={self.model}, psi={self.psi}, "
                             f"estimator={self.estimator}")
        if not self.rigid and any(o.has_shape for o in (*self.objects, *self.test_objects)):
            raise InputError("an object with shape (cx, cy, I_com) needs estimate=rigid")
        if self.psi not in ("analytic", "learned", "structured"):
            raise InputError(f"psi {self.psi!r}: expected analytic, learned or structured")
        if self.psi == "structured" and (self.model != "arm" or self.estimate != "MBK"):
            raise InputError("psi=structured: the arm with M, B and K estimated (model=arm, estimate=MBK)")
        self.calibration_object()  # validates
        if self.estimator not in ESTIMATORS:
            raise InputError(f"estimator {self.estimator!r}: expected one of {', '.join(ESTIMATORS)}")
        if self.psi == "structured" and self.estimator not in ("history", "least-squares"):
            raise InputError(f"psi=structured: estimator=history or least-squares, not {self.estimator}")
        if self.evidence == "output-error" and self.estimator != "history":
            raise InputError("evidence=output-error is the history network's (estimator=history); the rung itself is "
                             "estimator=output-error")
        if self.psi == "learned" and self.weak_evidence:
            raise InputError("psi=learned gives the weak form no regressor of the payload (it would read the analytic "
                             "Psi): use psi=structured or evidence=sample")
        if self.output_error and self.psi != "analytic":
            raise InputError("estimator=output-error replays the plant with the true payload model: use psi=analytic")
        if self.psi == "learned" and self.estimator not in ("network", "supervised", "history"):
            raise InputError(f"estimator {self.estimator} works with the analytic Psi: use psi=analytic")

    def _check_objects(self) -> None:
        """The ranges, and the objects against them."""
        if any(len(getattr(self, f"{p}_range")) not in (1, 2) for p in PARAMS):
            raise InputError(f"M_range, B_range, K_range = {self.M_range}, {self.B_range}, {self.K_range}: "
                             "expected one value or lo,hi each")
        r = self.ranges()
        for j, p in enumerate(PARAMS):
            rng = getattr(self, f"{p}_range")
            if len(rng) not in (1, 2) or not np.isfinite(rng).all() or r[j, 0] > r[j, 1] or r[j, 0] < 0 or \
                    (p == "M" and r[j, 0] <= 0):
                raise InputError(f"{p}_range={rng}: expected one value or lo,hi with "
                                 f"0 {'<' if p == 'M' else '<='} lo <= hi")
            if p in self.mbk and not r[j, 1] > 0:
                raise InputError(f"{p}_range={rng}: an estimated parameter needs a range with a top > 0")
            if p not in self.mbk and r[j, 0] != r[j, 1]:
                raise InputError(f"{p}_range={rng}: {p} is not estimated (estimate={self.estimate}), so it is known: "
                                 "give one value")
        for o in (*self.objects, *self.test_objects):
            for j, p in enumerate(PARAMS):
                if p not in self.mbk and getattr(o, p) != r[j, 0]:
                    raise InputError(f"object {o.name}: {p}={getattr(o, p)}, but {p} is known to be {r[j, 0]}")
        if len(self.test_objects) < 2:
            raise InputError("test_objects: expected at least two (every test hold is entered by a switch)")
        if len({o.name for o in self.test_objects}) < len(self.test_objects):
            raise InputError("test_objects: names must differ")

    def window_samples(self, dt: float) -> int:
        """Samples in the least-squares window: those no older than ``window`` seconds."""
        w = self.window or 3 * self.somatic_stride * dt
        return int(np.floor(w / dt + 1e-9)) + 1

    def resolved(self) -> "EstimationConfig":
        """The configuration checked (each group, then what the groups allow together), with the
        network's somatic scale made explicit; one line of InputError where it is not valid."""
        self._check_rung()
        nd = 1 if self.model == "cart" else 2
        self.trajectory.check(nd)
        self.sensing.check(self.model)
        self.network.check(self.estimator)
        self.history.check()
        self.adaptive.check()
        self.learned_psi.check()
        self.look.check()
        self.run.check()
        self._check_look()
        if self.history_prior == "range" and not (self.estimator == "history" and self.history_evidence == "weak"):
            raise InputError("history_prior=range: the history network on the weak form (estimator=history; "
                             "psi=structured, the look, or evidence=weak)")
        if self.segment_fit == "output-error" and not self._segment_fit_applies:
            raise InputError("segment_fit=output-error: the structured experts' history network on the weak form, "
                             "M, B and K estimated (psi=structured, estimator=history, estimate=MBK)")
        self._check_objects()
        scale = self.somatic_scale or auto_somatic_scale(self)
        if len(scale) != 4 * nd or min(scale) <= 0:
            raise InputError(f"somatic_scale {scale}: expected {4 * nd} numbers > 0")
        return dataclasses.replace(self, somatic_scale=tuple(round(float(v), 4) for v in scale))


def auto_somatic_scale(cfg: EstimationConfig) -> tuple[float, ...]:
    """Per dof, the stationary std of the desired x'', x', x, and the RMS command that the
    middle of the training range needs on a 20 s sample of the desired trajectory."""
    tr = OUTrajectory(OUSpec(cfg.traj_lam, cfg.traj_std, cfg.traj_center), 0.002, [np.random.default_rng(12345)])
    xd = tr.sample(10000)
    u = known_and_psi(cfg.model, xd, cfg.ranges().mean(axis=1), [],
                      packaged_arm() if cfg.model == "arm" else None)[0][0]
    u_rms, std = np.sqrt((u**2).mean(axis=0)), tr.stationary_std()
    return tuple(v for d in range(cfg.ndof) for v in (*std[d], u_rms[d]))


def psi_rms(cfg: "EstimationConfig", spec: OUSpec, known, arm) -> np.ndarray:
    """RMS of each estimated parameter's Psi_j over 20 s of desired trajectory (P,)."""
    xd = OUTrajectory(spec, 0.002, [np.random.default_rng(54321)]).sample(10000)
    psi = known_and_psi(cfg.model, xd, known, cfg.est_index, arm, cfg.rigid)[1]
    return np.sqrt((psi**2).sum(-1).mean(axis=(0, 1)))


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
    arm = packaged_arm() if cfg.model == "arm" else None
    known = np.zeros(6) if cfg.rigid else cfg.ranges().mean(axis=1)
    psi = known_and_psi(cfg.model, xd, known, cfg.est_index, arm, cfg.rigid)[1][0]  # (T, P, nd)
    conds = []
    for t in range(lag, n_steps + lag, 97):
        A = psi[t - lag:t + 1:stride].transpose(0, 2, 1).reshape(-1, psi.shape[1])
        conds.append(np.linalg.cond(A / np.linalg.norm(A, axis=0)))
    return float(np.median(conds))


def config_to_json(cfg: EstimationConfig) -> dict:
    """config.json's form: every field by its flat name, objects as dicts."""
    d = cfg.flat()
    d["objects"] = [o.record() for o in cfg.objects]
    d["test_objects"] = [o.record() for o in cfg.test_objects]
    return d


def config_from_json(d: dict) -> EstimationConfig:
    """The configuration of a config.json, as written by any version (unknown keys ignored)."""
    names = set(EstimationConfig.flat_types())
    if "sensor_delay" not in d:  # a run made before the weak-form evidence: its history network regressed on samples
        d = {**d, "evidence": "sample"}
    elif "switch" not in d and d.get("evidence") == "auto" and not sensors.parse(d.get("sensor_noise", "off"),
                                                                                   d.get("model", "cart")).exact:
        d = {**d, "evidence": "weak"}  # made before the output-error evidence: auto under noise was the weak form
    if d.get("psi") == "structured" and "psi_model_error" not in d and d.get("evidence") == "auto" and \
            sensors.parse(d.get("sensor_noise", "off"), "arm").exact:
        d = {**d, "evidence": "sample"}  # made before its weak-form evidence: noise-free it regressed on samples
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
# Issue "learned Psi made to hold": experts whose form rules out a mix of the Psi_j (manip.learned_psi.kinematic)
EXPERIMENTS["estimation-arm-history-structured"] = dataclasses.replace(
    EXPERIMENTS["estimation-arm-history"], experiment="estimation-arm-history-structured", psi="structured",
    psi_hidden=4, psi_activation="sin", eta_psi=1e-2, sim_seconds=3000.0,  # 4: just the arm's tip (exact_)
    weak_weights="auto",  # whitened under white q noise, with 6 functions; else 4 equal (docs/learned-psi.md)
    history_prior="range",  # a learned prior pulls the range's edges to its middle (docs/learned-psi.md)
    segment_fit="auto")  # under white q noise, the segment's output-error fit at 0.5 s (docs/learned-psi.md)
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
        test_objects=class_test_objects(_model), sensor_noise="realistic", sim_seconds=1200.0,
        evidence="weak")  # the look refines the weak form's evidence; cue=off is the same history network without it

# Issue 31, objects with shape: the arm holding the first five of estimation-arm's objects, each with two
# shapes (centre of mass in the hand's frame [m], radius of gyration [m]: I_com = M k^2), all six linear
# parameters estimated; estimation-arm-rigid picks its rung by --set estimator (least squares by default)
RIGID_SHAPES = {"a": (0.05, -0.03, 0.06), "b": (-0.04, 0.06, 0.09)}
_RIGID_OBJECTS = tuple(Payload(f"{o.name}-{k}", *o.params, cx=cx, cy=cy, I_com=o.M * g * g)
                       for o in EXPERIMENTS["estimation-arm"].test_objects[:5]
                       for k, (cx, cy, g) in RIGID_SHAPES.items())
EXPERIMENTS["estimation-arm-rigid"] = dataclasses.replace(
    EXPERIMENTS["estimation-arm"], experiment="estimation-arm-rigid", estimate="rigid", estimator="least-squares",
    window=0.05, test_objects=_RIGID_OBJECTS)
EXPERIMENTS["estimation-arm-rigid-history"] = dataclasses.replace(
    EXPERIMENTS["estimation-arm-history"], experiment="estimation-arm-rigid-history", estimate="rigid",
    test_objects=_RIGID_OBJECTS)
