"""What a payload environment episode is: its settings (`EnvSettings`, every field with its unit),
checked once, and the CARL-style context features (a payload drawn per episode)."""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..errors import InputError
from ..physics import sensors
from ..physics.feedback import GAINS
from ..physics.payloads import OBJECT_SETS, SPREAD_SETS, Payload, object_set, parse_object
from ..physics.plant import model_info
from ..physics.trajectory import DEFAULT_SPECS, OUSpec
from ..scheme2.config import EXPERIMENTS, PARAMS

SCHEDULES = ("random", "fixed", "none")
LADDER = {"arm": "estimation-arm", "cart": "estimation-cart"}  # whose test objects are the default object set
# The action space [N m or N]: about 15 times the RMS command the middle of the ladder's range needs on the
# default desired trajectory (arm 2.9 / 1.7 N m at shoulder / elbow, cart 35 N; scheme2 auto_somatic_scale).
ACTION_BOUND = {"arm": 50.0, "cart": 500.0}
# The settings fixed when an environment is made, and why (a reset option may not change them).
FIXED = {"model": "its spaces depend on it", "frame_skip": "its step and render_fps depend on it",
         "width": "its renderer is made at that size", "height": "its renderer is made at that size"}


class ContextFeature(NamedTuple):
    """One context feature in the style of CARL: its default and the bounds it is drawn in."""

    name: str
    default_value: float
    lower: float
    upper: float
    unit: str


# The payload as a context (CARL: physical parameters drawn per episode; here the payload held for the
# whole episode). Defaults: the middle of the ladder's training range (cart: its masses, B = K = 0);
# bounds: the hull of the ladder's test objects, from "light" (0.5, 0.5, 0.5) to "heavy" (12, 10, 12).
CONTEXT_FEATURES = {
    "arm": {"M": ContextFeature("M", 5.0, 0.5, 12.0, "kg"), "B": ContextFeature("B", 4.5, 0.0, 10.0, "N s/m"),
            "K": ContextFeature("K", 5.0, 0.0, 12.0, "N/m")},
    "cart": {"M": ContextFeature("M", 5.0, 0.5, 12.0, "kg"), "B": ContextFeature("B", 0.0, 0.0, 10.0, "N s/m"),
             "K": ContextFeature("K", 0.0, 0.0, 12.0, "N/m")},
}


@dataclass(frozen=True)
class EnvSettings:
    """One episode's settings: every field can be given to gymnasium.make, and every one but
    those in FIXED as a reset option for one episode (``env.reset(options={"hold": 1.0})``)."""

    model: str = "arm"                            # arm | cart (the spaces depend on it)
    objects: tuple[Payload, ...] | str = ()       # the object set: Payloads, NAME or NAME=M,B,K texts, or a named
                                                  # set (fig6, ..., spread9); () = the ladder's test objects
    ranges: tuple[tuple[float, float], ...] = ()  # instead of objects, each hold's M, B, K drawn uniformly from
                                                  # ((lo, hi) [kg], (lo, hi) [N s/m], (lo, hi) [N/m])
    hold: float = 1.5                             # one object is held this long [s] (the ladder's test hold)
    schedule: str = "random"                      # random: each hold a new object at random, never the one before;
                                                  # fixed: the objects in order, cycling; none: the first (or the
                                                  # context) for the whole episode
    sensor_noise: str = "off"                     # off | realistic[:S] | encoder[:S] | "sq,sv,sa"
                                                  # (manip.physics.sensors)
    feedback: bool = True                         # the action is added to the PD feedback on the measured state;
                                                  # False: the action is the whole command
    episode_seconds: float = 15.0                 # then the episode is truncated [s]
    context: tuple[tuple[str, float], ...] = ()   # a CARL-style context (payload M, B, K for the whole episode);
                                                  # missing features take their defaults
    trajectory: OUSpec | None = None              # desired trajectory; None: the model's default
    kp: tuple[float, ...] = ()                    # feedback gains per joint; empty: manip.physics.feedback.GAINS
    kd: tuple[float, ...] = ()
    frame_skip: int = 1                           # plant steps of 2 ms per environment step, the action held over
                                                  # them (render_fps = 500 / frame_skip)
    width: int = 640                              # render()'s frame [pixels], as Gymnasium's MuJoCo environments
    height: int = 480                             # name them

    @property
    def ndof(self) -> int:
        return len(model_info(self.model).joints)

    def resolved(self) -> "EnvSettings":
        """The settings checked, with defaults filled in; one line of InputError otherwise."""
        model_info(self.model)
        nd = self.ndof
        objs = _objects(self.objects, self.model)
        ranges = tuple(tuple(float(v) for v in r) for r in self.ranges)
        if ranges:
            if len(ranges) != 3 or any(len(r) != 2 for r in ranges):
                raise InputError(f"ranges={self.ranges!r}: expected ((lo, hi) of M, (lo, hi) of B, (lo, hi) of K)")
            for p, (lo, hi) in zip(PARAMS, ranges):
                if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi and (lo > 0 if p == "M" else lo >= 0)):
                    raise InputError(f"ranges: {p} ({lo}, {hi}): expected finite 0 {'<' if p == 'M' else '<='} "
                                     "lo <= hi")
        if self.schedule not in SCHEDULES:
            raise InputError(f"schedule={self.schedule!r}: expected one of {', '.join(SCHEDULES)}")
        if self.schedule == "random" and not ranges and len(objs) < 2 and not self.context:
            raise InputError("schedule=random: a switch needs at least two objects (or ranges)")
        for name in ("hold", "episode_seconds"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
                raise InputError(f"{name}={v!r}: expected a number of seconds > 0")
        if round(self.hold / 0.002) < 1:
            raise InputError(f"hold={self.hold!r}: expected at least one 2 ms step")
        sensors.parse(self.sensor_noise, self.model)  # validates
        if not isinstance(self.feedback, (bool, np.bool_)):
            raise InputError(f"feedback={self.feedback!r}: expected True (action added to the PD feedback) or False")
        kp0, kd0 = GAINS[self.model]
        kp, kd = tuple(float(v) for v in (self.kp or kp0)), tuple(float(v) for v in (self.kd or kd0))
        if len(kp) != nd or len(kd) != nd or not all(math.isfinite(v) and v > 0 for v in kp + kd):
            raise InputError(f"kp={self.kp}, kd={self.kd}: expected {nd} gains > 0 each")
        if not _is_int(self.frame_skip) or self.frame_skip < 1:
            raise InputError(f"frame_skip={self.frame_skip!r}: expected an integer >= 1 (2 ms plant steps per "
                             "environment step)")
        for name in ("width", "height"):
            if not _is_int(getattr(self, name)) or not 16 <= getattr(self, name) <= 4096:
                raise InputError(f"{name}={getattr(self, name)!r}: expected an integer number of pixels in 16..4096")
        traj = self.trajectory or DEFAULT_SPECS[self.model]
        if not isinstance(traj, OUSpec) or len(traj.std) != nd or len(traj.center) != nd:
            raise InputError(f"trajectory={traj!r}: expected an OUSpec with {nd} std and center")
        return dataclasses.replace(self, objects=objs, ranges=ranges, context=_context(self.context, self.model),
                                   trajectory=traj, kp=kp, kd=kd, feedback=bool(self.feedback),
                                   frame_skip=int(self.frame_skip), width=int(self.width), height=int(self.height))

    def with_options(self, options: dict | None) -> "EnvSettings":
        """These settings with a reset's options applied (and resolved)."""
        options = dict(options or {})
        options.pop("reset_mask", None)  # gymnasium's vector reset option, not a setting
        for name, why in FIXED.items():
            if name in options and options[name] != getattr(self, name):
                raise InputError(f"reset option {name}={options[name]!r}: fixed when the environment is made "
                                 f"({why}); it was made with {getattr(self, name)!r}")
        fields = {f.name for f in dataclasses.fields(self)}
        unknown = sorted(set(options) - fields)
        if unknown:
            raise InputError(f"reset options {', '.join(map(repr, unknown))}: unknown; expected some of "
                             f"{', '.join(sorted(fields - set(FIXED)))}")
        if "context" in options and isinstance(options["context"], dict):
            options["context"] = tuple(options["context"].items())
        return dataclasses.replace(self, **options).resolved()

    def payload_of_context(self) -> Payload | None:
        """The context's payload (its missing features at their defaults), or None without one."""
        if not self.context:
            return None
        feats = CONTEXT_FEATURES[self.model]
        given = dict(self.context)
        return Payload("context", *(given.get(p, feats[p].default_value) for p in PARAMS))


def settings_from_kwargs(model: str, kwargs: dict) -> EnvSettings:
    """EnvSettings from gymnasium.make's keyword arguments (a context as a dict is accepted)."""
    fields = {f.name for f in dataclasses.fields(EnvSettings)}
    unknown = sorted(set(kwargs) - fields)
    if unknown:
        raise InputError(f"{', '.join(map(repr, unknown))}: unknown environment option(s); expected some of "
                         f"{', '.join(sorted(fields))}")
    kw = dict(kwargs)
    if isinstance(kw.get("context"), dict):
        kw["context"] = tuple(kw["context"].items())
    return EnvSettings(model=model, **kw).resolved()


def _is_int(v) -> bool:
    """An integer (Python's or numpy's), not a bool."""
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def _objects(value, model: str) -> tuple[Payload, ...]:
    """The object set of an ``objects`` setting (EnvSettings)."""
    if isinstance(value, str):
        if value not in (*OBJECT_SETS, *SPREAD_SETS):
            raise InputError(f"objects={value!r}: expected a named set ({', '.join([*OBJECT_SETS, *SPREAD_SETS])}) "
                             "or a list of objects")
        objs = object_set(value)
    else:
        objs = tuple(o if isinstance(o, Payload) else parse_object(o) for o in value) if value else \
            EXPERIMENTS[LADDER[model]].test_objects
    if len({o.name for o in objs}) != len(objs):
        raise InputError(f"objects {[o.name for o in objs]}: names must be unique")
    if not objs and value:
        raise InputError(f"objects={value!r}: the set is empty")
    return tuple(objs)


def _context(value, model: str) -> tuple[tuple[str, float], ...]:
    """A context checked against CONTEXT_FEATURES: known names, numbers within the bounds."""
    feats = CONTEXT_FEATURES[model]
    out = []
    for name, v in (value.items() if isinstance(value, dict) else value):
        if name not in feats:
            raise InputError(f"context feature {name!r}: unknown; expected some of {', '.join(feats)}")
        f = feats[name]
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or \
                not f.lower <= float(v) <= f.upper:
            raise InputError(f"context {name}={v!r}: expected a number in [{f.lower:g}, {f.upper:g}] {f.unit}")
        out.append((name, float(v)))
    return tuple(out)


def sample_context(model: str, rng: np.random.Generator) -> dict[str, float]:
    """A context drawn uniformly within each feature's bounds."""
    return {name: float(f.lower + (f.upper - f.lower) * rng.random()) for name, f in CONTEXT_FEATURES[model].items()}
