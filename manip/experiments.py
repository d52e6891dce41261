"""The named experiments of both schemes, and an experiment's config with the settings that
`train` and `sweep` share (--set, --seeds, --seed, --sim-seconds)."""
from __future__ import annotations

import dataclasses

from .config import apply_overrides
from .errors import InputError


def named() -> dict:
    """Experiment name -> (config, the scheme's module)."""
    from . import scheme1, scheme2

    return {**{k: (v, scheme1) for k, v in scheme1.EXPERIMENTS.items()},
            **{k: (v, scheme2) for k, v in scheme2.EXPERIMENTS.items()}}


def configure(experiment: str, assignments=(), seeds: int | None = None, seed: int | None = None,
              sim_seconds: float | None = None):
    """(config, scheme module) of ``experiment`` with FIELD=VALUE ``assignments`` and the given
    seeds, root seed and learning time [s] (None keeps the experiment's)."""
    exps = named()
    if experiment not in exps:
        raise InputError(f"unknown experiment {experiment!r}: expected one of {', '.join(exps)}")
    cfg, scheme = exps[experiment]
    cfg = apply_overrides(cfg, list(assignments or ()))
    changes = {k: v for k, v in (("seeds", seeds), ("seed", seed), ("sim_seconds", sim_seconds)) if v is not None}
    return dataclasses.replace(cfg, **changes), scheme
