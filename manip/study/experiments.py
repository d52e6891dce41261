"""The named experiments of both schemes; an experiment's config with the settings that `train`
and `sweep` share (--set FIELD=VALUE on any field of a frozen config, --seeds, --seed,
--sim-seconds); and a run folder's config.json checked as a configuration of its scheme."""
from __future__ import annotations

import dataclasses
import math
import typing
from pathlib import Path

from .. import scheme1, scheme2
from ..errors import InputError
from ..runs import folders


def named() -> dict:
    """Experiment name -> (config, the scheme's package)."""
    return {**{k: (v, scheme1) for k, v in scheme1.EXPERIMENTS.items()},
            **{k: (v, scheme2) for k, v in scheme2.EXPERIMENTS.items()}}


def configure(experiment: str, assignments=(), seeds: int | None = None, seed: int | None = None,
              sim_seconds: float | None = None):
    """(config, scheme package) of ``experiment`` with FIELD=VALUE ``assignments`` and the given
    seeds, root seed and learning time [s] (None keeps the experiment's)."""
    exps = named()
    if experiment not in exps:
        raise InputError(f"unknown experiment {experiment!r}: expected one of {', '.join(exps)}")
    cfg, scheme = exps[experiment]
    cfg = apply_overrides(cfg, list(assignments or ()))
    changes = {k: v for k, v in (("seeds", seeds), ("seed", seed), ("sim_seconds", sim_seconds)) if v is not None}
    return dataclasses.replace(cfg, **changes), scheme


def scheme_of_config(cfg: dict):
    """The scheme package (manip.scheme1 or manip.scheme2) whose run wrote config.json ``cfg``."""
    return scheme1 if "gate_input" in cfg else scheme2


def read_config(run: Path) -> dict:
    """config.json of a run folder (manip.runs.folders.read_config), a train or eval config
    also checked to be a valid configuration of its scheme."""
    cfg = folders.read_config(run)
    if cfg["command"] == "simulate":
        return cfg
    try:
        scheme_of_config(cfg).config_from_json(cfg).resolved()
    except (ValueError, KeyError, TypeError, AttributeError) as exc:
        raise InputError(f"{Path(run) / 'config.json'}: not a valid configuration ({type(exc).__name__}: "
                         f"{str(exc)[:200]})") from None
    return cfg


# ---- --set FIELD=VALUE ----------------------------------------------------------------------
def _parse(value: str, typ, name: str):
    """``value`` as a ``typ`` (bool, int, finite float, str, an optional or a tuple of these)."""
    shown = value if len(value) <= 60 else value[:60] + "..."
    origin = typing.get_origin(typ)
    if origin is typing.Union or str(origin) == "<class 'types.UnionType'>":
        args = [a for a in typing.get_args(typ) if a is not type(None)]
        if value.lower() == "none" and len(args) < len(typing.get_args(typ)):
            return None
        typ = args[0]
        origin = typing.get_origin(typ)
    if origin is tuple:
        inner = typing.get_args(typ)[0]
        return tuple(_parse(v, inner, name) for v in value.split(",") if v.strip())
    if typ is bool:
        if value.lower() in ("1", "true", "yes", "on"):
            return True
        if value.lower() in ("0", "false", "no", "off"):
            return False
        raise InputError(f"--set {name}={shown}: expected true or false")
    if typ in (int, float):
        try:
            v = typ(value)
        except ValueError:
            raise InputError(f"--set {name}={shown}: expected {typ.__name__}") from None
        if typ is float and not math.isfinite(v):
            raise InputError(f"--set {name}={shown}: expected a finite number")
        return v
    if typ is str:
        return value
    raise InputError(f"--set {name}: this field cannot be set from the command line")


def settable(cfg) -> dict:
    """Every field of a config that --set and --grid can assign, by name, with its type (a
    scheme-2 config's groups by their fields' flat names)."""
    return cfg.flat_types()


def apply_overrides(cfg, assignments: list[str]):
    """A copy of the frozen dataclass ``cfg`` with FIELD=VALUE assignments applied."""
    hints = settable(cfg)
    fields = set(hints)
    changes = {}
    for a in assignments or ():
        name, sep, value = a.partition("=")
        name = name.strip().replace("-", "_")
        if not sep:
            raise InputError(f"--set {a[:60]!r}: expected FIELD=VALUE")
        if name not in fields:
            raise InputError(f"--set {name[:60]!r}: unknown field; expected one of {', '.join(sorted(fields))}")
        changes[name] = _parse(value.strip(), hints[name], name)
    return dataclasses.replace(cfg, **changes)
