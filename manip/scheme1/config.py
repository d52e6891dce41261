"""What a scheme-1 experiment is: its configuration (`GatingConfig`, every field with its unit),
the paper's named experiments (Sections 4.1-4.3, 6.4), and the config's JSON form."""
from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..physics.feedback import GAINS
from ..physics.payloads import Payload, object_set
from ..physics.retina import UNKNOWN_CUE
from ..physics.trajectory import DEFAULT_SPECS
from . import fel, monolithic

GATE_INPUTS = {"somatic": fel.GATE_SOMATIC, "visual": fel.GATE_VISUAL, "both": fel.GATE_BOTH}
READINGS = {"total": fel.TARGET_TOTAL, "feedforward": fel.TARGET_FEEDFORWARD, "exact": fel.TARGET_EXACT}


@dataclass(frozen=True)
class GatingConfig:
    """One scheme-1 experiment. Defaults are the paper's values where it gives them."""

    experiment: str = "gating-somatic"
    objects: tuple[Payload, ...] = object_set("fig6")  # trained objects, with visual cues
    gate_input: str = "somatic"         # somatic (eqn 7) | visual (eqn 8) | both (eqn 9)
    network: str = "modular"            # modular (gate over experts) | monolithic (one network, Section 6.4:
                                        # the gate's input and the desired, `hidden` units, eta_gate its rate)
    hidden: int = 30                    # gate hidden units (paper: 30; 50 with both inputs)
    n_experts: int = 3
    sigma: float = 0.8                  # variance scaling of eqn 2 [N] (paper 0.8 / 0.7 / 1.0)
    eta_gate: float = 1e-3              # learning rate of eqn 5, per sample (paper 1e-3)
    eta_expert: float = 1e-5            # per sample (paper 1e-5)
    eta_per_sample: bool = True         # False: the rates are per second (eta * dt per sample)
    quasi_target: str = "total"         # eqn 1 reading: total (u = u_ff + u_fb) | feedforward (u = u_ff)
                                        # | exact: the exact command of the held object (Section 6.2; simulation only)
    expert_bias: bool = False           # the paper's experts have none
    expert_init_std: float = 0.1        # initial expert weights ~ N(0, std^2) [kg, N s/m, N/m]
    seeds: int = 16                     # independent seeds, batched in one process
    seed: int = 0                       # root seed
    sim_seconds: float = 6000.0         # learning phase [s]
    test_seconds: float = 100.0         # test phase, learning frozen [s]
    epoch: float = 1.0                  # an object is held this long [s]
    traj_lam: float = DEFAULT_SPECS["cart"].lam     # OU desired trajectory pole [1/s]
    traj_std: float = DEFAULT_SPECS["cart"].std[0]  # OU desired position std [m] (sets the command scale: README)
    kp: float = GAINS["cart"][0][0]     # feedback gains [N/m], [N s/m] (manip.physics.feedback)
    kd: float = GAINS["cart"][1][0]
    somatic_scale: tuple[float, ...] = ()  # divisors of (x'', x', x, u) in the gate input; () = auto
    metric_every: float = 10.0          # metrics window [s]
    trace_seconds: float = 10.0         # full-rate signals kept at the start of learning and of test [s]
    checkpoint_every: float = 1000.0    # [s] of simulated time (about 8 s of wall time at 16 seeds)
    threads: int = 0                    # parallel groups of seeds; 0 = one per core (never changes results)

    def resolved(self) -> "GatingConfig":
        """Validate, and fill the automatic somatic scale (recorded in config.json)."""
        if self.gate_input not in GATE_INPUTS:
            raise InputError(f"gate_input {self.gate_input!r}: expected one of {', '.join(GATE_INPUTS)}")
        if self.network not in ("modular", "monolithic"):
            raise InputError(f"network {self.network!r}: expected modular or monolithic")
        if self.network == "monolithic" and self.n_experts != 1:
            raise InputError(f"network=monolithic has no experts: set n_experts=1 (got {self.n_experts})")
        if self.quasi_target not in READINGS:
            raise InputError(f"quasi_target {self.quasi_target!r}: expected one of {', '.join(READINGS)}")
        for name in ("sigma", "epoch", "traj_lam", "traj_std", "sim_seconds", "test_seconds", "metric_every",
                     "trace_seconds", "checkpoint_every"):
            if not getattr(self, name) > 0:
                raise InputError(f"{name}={getattr(self, name)!r}: expected > 0")
        for name in ("eta_gate", "eta_expert", "expert_init_std", "kp", "kd"):
            if not getattr(self, name) >= 0:
                raise InputError(f"{name}={getattr(self, name)!r}: expected >= 0")
        if self.hidden < 1 or self.n_experts < 1 or self.seeds < 1 or self.seed < 0:
            raise InputError("hidden, n_experts and seeds must be >= 1, seed >= 0")
        if not self.objects:
            raise InputError("objects: expected at least one object")
        if self.gate_input != "somatic" and any(o.cue is None or o.cue >= UNKNOWN_CUE for o in self.objects):
            raise InputError(f"a visual gate needs each object's cue in 0..{UNKNOWN_CUE - 1}: there are {UNKNOWN_CUE} "
                             "cues (the retina's last pattern belongs to no object)")
        scale = self.somatic_scale
        if not scale:
            sa, sv, sx = self.traj_std * np.array([self.traj_lam**2 / 5**0.5, self.traj_lam / 5**0.5, 1.0])
            su = np.sqrt(np.mean([(o.M * sa) ** 2 + (o.B * sv) ** 2 + (o.K * sx) ** 2 for o in self.objects]))
            scale = tuple(round(float(v), 4) for v in (sa, sv, sx, su))
        if len(scale) != 4 or min(scale) <= 0:
            raise InputError(f"somatic_scale {scale}: expected four numbers > 0")
        return dataclasses.replace(self, somatic_scale=scale)

    @property
    def n_inputs(self) -> int:
        return {"somatic": 16, "visual": 16, "both": 32}[self.gate_input] + 3 * (self.network == "monolithic")

    def steps_per_epoch(self, dt: float) -> int:
        return int(round(self.epoch / dt))

    @classmethod
    def flat_types(cls) -> dict:
        """Every field ``--set`` can assign, with its type."""
        return typing.get_type_hints(cls)

    def flat(self) -> dict:
        """Every field by name (config.json's form, objects aside)."""
        return dataclasses.asdict(self)


def config_to_json(cfg: GatingConfig) -> dict:
    d = dataclasses.asdict(cfg)
    d["objects"] = [o.record() for o in cfg.objects]
    return d


def config_from_json(d: dict) -> GatingConfig:
    d = dict(d)
    names = {f.name for f in dataclasses.fields(GatingConfig)}
    d["objects"] = tuple(Payload(**o) for o in d["objects"])
    d["somatic_scale"] = tuple(d["somatic_scale"])
    return GatingConfig(**{k: v for k, v in d.items() if k in names})


# The paper's named experiments (Sections 4.1-4.3).
EXPERIMENTS: dict[str, GatingConfig] = {
    "gating-somatic": GatingConfig(),
    "gating-visual": GatingConfig(experiment="gating-visual", objects=object_set("fig8"), gate_input="visual",
                                  sigma=0.7),
    "gating-both": GatingConfig(experiment="gating-both", objects=object_set("fig10"), gate_input="both",
                                hidden=50, sigma=1.0, sim_seconds=12000.0),
    # Section 6.4: one network with as many weights as the modular one (610 against 612, 1814
    # against 1812); its rate eta_gate [per sample] the best test-phase u_fb shrinkage among 1e-6,
    # 3e-6, 1e-5, 3e-5, 1e-4, 1e-3 on root seed 100, 2 seeds (scripts/monolithic_rate.sh);
    # monolithic-both takes the same rate
    "monolithic-somatic": GatingConfig(experiment="monolithic-somatic", network="monolithic", n_experts=1,
                                       hidden=monolithic.hidden_for(16, 30, 3), eta_gate=3e-6),
    "monolithic-both": GatingConfig(experiment="monolithic-both", objects=object_set("fig10"), gate_input="both",
                                    network="monolithic", n_experts=1, hidden=monolithic.hidden_for(32, 50, 3),
                                    eta_gate=3e-6, sim_seconds=12000.0),
}
