"""Sensor noise on the measured q, q', q'' (white, Gaussian, independent per joint and sample).

Noise reaches only what the controller and the estimators measure: the feedback command, the
somatic samples, the least-squares and adaptive estimators' regressors. The plant itself is
simulated exactly.

The preset ``realistic`` (README, "Sensor noise"), per model, standard deviations of
(q, q', q''):
  arm  (rad, rad/s, rad/s^2): 3e-5, 0.02, 0.5. q at the quantisation of a 16-bit encoder
       (2 pi / 2^16 / sqrt 12); q' a raw 2 ms difference of it (sqrt 2 sigma_q / dt); q'' a
       noisy estimate at about 40 % of the desired trajectory's acceleration std (1.2 rad/s^2).
  cart (m, m/s, m/s^2): 1e-4, 0.07, 2.0; the same construction for a 0.1 mm linear encoder,
       q'' at about 30 % of the desired acceleration std (6.4 m/s^2).
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError

PRESETS: dict[str, dict[str, tuple[float, float, float]]] = {
    "realistic": {"arm": (3e-5, 0.02, 0.5), "cart": (1e-4, 0.07, 2.0)},
}


def noise_std(value: str, model: str) -> tuple[float, float, float]:
    """The standard deviations (q, q', q'') meant by a ``sensor_noise`` setting: ``off``, a preset
    name, or three numbers ``sq,sv,sa`` in the model's units."""
    v = value.strip().lower()
    if v in ("off", "none", "0"):
        return (0.0, 0.0, 0.0)
    if v in PRESETS:
        return PRESETS[v][model]
    try:
        std = tuple(float(s) for s in v.split(","))
    except ValueError:
        std = ()
    if len(std) != 3 or not all(np.isfinite(s) and s >= 0 for s in std):
        raise InputError(f"sensor_noise={value!r}: expected off, {', '.join(PRESETS)}, or three standard "
                         "deviations >= 0 of q, q', q'' such as 3e-5,0.02,0.5")
    return std


def draw(rngs: list[np.random.Generator], n_steps: int, ndof: int, std) -> np.ndarray:
    """Noise (N, n_steps, ndof, 3) in the order of a desired sample, (q'', q', q)."""
    scale = np.asarray(std, float)[::-1]
    return np.stack([r.standard_normal((n_steps, ndof, 3)) * scale for r in rngs])
