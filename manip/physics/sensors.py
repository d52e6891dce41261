"""What the controller measures of the plant: the ``sensor_noise`` settings.

The plant itself is simulated exactly; these settings decide what the feedback and every
estimator see.

- ``off``: the exact q, q', q''.
- ``realistic``: white Gaussian noise, independent per joint and sample, on the measured q, q',
  q'' (README, "Sensor noise"). Standard deviations per model:
    arm  (rad, rad/s, rad/s^2): 3e-5, 0.02, 0.5. q at the quantisation of a 16-bit encoder
         (2 pi / 2^16 / sqrt 12); q' a raw 2 ms difference of it (sqrt 2 sigma_q / dt); q'' a
         noisy estimate at about 40 % of the desired trajectory's acceleration std (1.2 rad/s^2).
    cart (m, m/s, m/s^2): 1e-4, 0.07, 2.0; the same construction for a 0.1 mm linear encoder,
         q'' at about 30 % of the desired acceleration std (6.4 m/s^2).
- ``encoder``: only q is measured, rounded to the count of an encoder (arm 2 pi / 2^16 rad, a
  16-bit encoder; cart 0.1 mm); the controller derives q' and q'' itself, each the backward
  difference of the one before, low-passed by a first-order filter of time constant
  DERIVATIVE_TAU (`derive`).
- ``NAME:S`` scales either: the noise standard deviations, or the encoder's count, by S >= 0.
- three numbers ``sq,sv,sa``: white noise of those standard deviations on q, q', q''.

Every estimator that regresses under noise uses the measured q alone (manip.estimators.weakform);
``q_error_std`` is what it assumes of that q's error.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from ..errors import InputError

PRESETS: dict[str, dict[str, tuple[float, float, float]]] = {
    "realistic": {"arm": (3e-5, 0.02, 0.5), "cart": (1e-4, 0.07, 2.0)},
}
ENCODER_COUNT = {"arm": 2 * math.pi / 2**16, "cart": 1e-4}  # [rad] (16 bits a turn), [m] (0.1 mm)
DERIVATIVE_TAU = 0.005  # [s] time constant of the encoder setting's derivative filters
NAMES = ("off", "realistic", "encoder")


@dataclass(frozen=True)
class SensorSpec:
    """A ``sensor_noise`` setting resolved for one model."""

    setting: str                         # as given
    encoder: bool                        # only q is measured, quantised; q', q'' derived
    std: tuple[float, float, float]      # white noise std of the measured (q, q', q'') [model units]
    count: float                         # encoder count [rad or m] (0 unless encoder)

    @property
    def exact(self) -> bool:
        return not self.encoder and not any(self.std)

    @property
    def q_error_std(self) -> float:
        """Standard deviation of the measured q's error [rad or m]: the noise, or a count's
        uniform rounding error count / sqrt 12."""
        return self.count / math.sqrt(12.0) if self.encoder else self.std[0]


def parse(value: str, model: str) -> SensorSpec:
    """The SensorSpec of a ``sensor_noise`` setting (module doc) for ``model`` (cart or arm)."""
    v = str(value).strip().lower()
    name, sep, scale_text = v.partition(":")
    scale = 1.0
    if sep:
        try:
            scale = float(scale_text)
        except ValueError:
            scale = math.nan
        if name not in ("realistic", "encoder") or not (math.isfinite(scale) and scale >= 0):
            raise InputError(f"sensor_noise={value!r}: expected realistic:S or encoder:S with a scale S >= 0, "
                             "such as realistic:4")
    if name in ("off", "none", "0"):
        return SensorSpec(value, False, (0.0, 0.0, 0.0), 0.0)
    if name == "realistic":
        return SensorSpec(value, False, tuple(scale * s for s in PRESETS["realistic"][model]), 0.0)
    if name == "encoder":
        if scale == 0:
            return SensorSpec(value, False, (0.0, 0.0, 0.0), 0.0)  # an infinitely fine encoder: exact
        return SensorSpec(value, True, (0.0, 0.0, 0.0), scale * ENCODER_COUNT[model])
    try:
        std = tuple(float(s) for s in v.split(","))
    except ValueError:
        std = ()
    if len(std) != 3 or not all(math.isfinite(s) and s >= 0 for s in std):
        raise InputError(f"sensor_noise={value!r}: expected off, realistic, encoder (optionally :SCALE, such as "
                         "realistic:4), or three standard deviations >= 0 of q, q', q'' such as 3e-5,0.02,0.5")
    return SensorSpec(value, False, std, 0.0)


def noise_std(value: str, model: str) -> tuple[float, float, float]:
    """The white-noise standard deviations (q, q', q'') of a ``sensor_noise`` setting (0 for an encoder)."""
    return parse(value, model).std


def draw(rngs: list[np.random.Generator], n_steps: int, ndof: int, std) -> np.ndarray:
    """White noise (N, n_steps, ndof, 3) in the order of a desired sample, (q'', q', q)."""
    scale = np.asarray(std, float)[::-1]
    return np.stack([r.standard_normal((n_steps, ndof, 3)) * scale for r in rngs])


# ---- the encoder setting, compiled (one sample) -------------------------------------------
class Encoder(NamedTuple):
    """What a compiled step needs of the encoder setting."""

    on: bool        # the encoder setting is in use
    count: float    # [rad or m]
    alpha: float    # derivative filter gain dt / (DERIVATIVE_TAU + dt)
    dt: float       # [s]


def encoder_of(spec: SensorSpec, dt: float) -> Encoder:
    return Encoder(spec.encoder, spec.count, dt / (DERIVATIVE_TAU + dt), dt)


@numba.njit(cache=True)
def quantise(x, count):
    """x rounded to the nearest encoder count (halves to even, as numpy rounds)."""
    return count * np.rint(x / count)


@numba.njit(cache=True)
def derive(enc, q, q_prev, v_prev, a_prev, started, out):
    """The encoder setting's derived (q', q'') from the quantised q and the previous sample's
    (q, q', q''): each the backward difference of the one before, low-passed,
    x_k = x_{k-1} + alpha (d_k - x_{k-1}). out (2,) = (q', q''). Before the first difference
    (``started`` False) both are 0."""
    if not started:
        out[0], out[1] = 0.0, 0.0
        return
    d = (q - q_prev) / enc.dt
    v = v_prev + enc.alpha * (d - v_prev)
    out[0] = v
    out[1] = a_prev + enc.alpha * ((v - v_prev) / enc.dt - a_prev)
