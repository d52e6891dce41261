"""The recognition measurement of scheme 2: how fast and how well an estimate finds the
object's parameters after a switch.

The test phase is a sequence of holds. Each test object is held ``holds`` times; every hold
is entered by a switch from another object while the plant keeps running (no reset), so
buffers and any recurrent state still describe the previous object. A warm-up hold comes
first (the plant starts there), so that every measured hold follows a switch.

For one hold, with p_hat(t) the estimate used in the command t seconds after the switch:
  relative error   |p_hat - p| / p per estimated parameter (NaN where p = 0),
  error_vs_time    that error at PROBES seconds and at the hold's last sample,
  recognition time the time from which every parameter stays within TOLERANCE until the end
                   of the hold (inf if the last sample is not within it).
Sample i of a hold is the command of the i-th step after the switch, at t = i dt.
"""
from __future__ import annotations

import numpy as np

PROBES = (0.0, 0.05, 0.1, 0.25, 0.5)  # [s] after the switch (0: the estimate used at its first sample)
TOLERANCE = 0.10
LATE_PROBE = 1.0  # [s] a further probe, where the test holds are longer (objects with shape need it)
CURVE_DT = 0.01  # [s] spacing of the stored error-vs-time curve


def hold_sequence(n_objects: int, holds: int, seed: int, groups=None) -> np.ndarray:
    """Object index per hold: a warm-up hold, then ``holds`` rounds over every object in a
    random order; no object follows itself, so every hold is entered by a switch. With
    ``groups`` (a class per object, at least two classes and none with more than half the
    objects) no class follows itself either (Section 7: the class changes at every switch)."""
    if n_objects < 2:
        raise ValueError(f"a switch needs two objects, got {n_objects}")
    rng = np.random.default_rng(seed)
    if groups is not None:
        return _class_sequence(np.asarray(groups), holds, rng)
    seq: list[int] = []
    for _ in range(holds):
        r = list(rng.permutation(n_objects))
        if seq and r[0] == seq[-1]:
            r[0], r[-1] = r[-1], r[0]
        seq += r
    return np.array([(seq[0] + 1) % n_objects] + seq)


def _class_sequence(groups: np.ndarray, holds: int, rng: np.random.Generator) -> np.ndarray:
    """hold_sequence with a class per object: rounds in random orders drawn again until no two
    consecutive holds (across rounds too) share a class; the warm-up is of another class than
    the first hold."""
    n = len(groups)
    counts = np.unique(groups, return_counts=True)[1]
    if len(counts) < 2 or counts.max() > n - n // 2:
        raise ValueError(f"classes {groups.tolist()}: a sequence changing class at every switch needs at least "
                         "two classes, none with more than half the objects")
    seq: list[int] = []
    for _ in range(holds):
        while True:
            r = [int(i) for i in rng.permutation(n)]
            run = [*seq[-1:], *r]
            if all(groups[a] != groups[b] for a, b in zip(run, run[1:])):
                break
        seq += r
    warm = next(i for i in range(n) if groups[i] != groups[seq[0]])
    return np.array([warm] + seq)


def relative_error(p_hat: np.ndarray, true: np.ndarray) -> np.ndarray:
    """|p_hat - p| / p for p_hat (..., T, P) and true (..., P); NaN where p = 0."""
    true = np.asarray(true, float)[..., None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(true != 0, np.abs(p_hat - true) / np.where(true != 0, true, 1.0), np.nan)


RIGID_TOLERANCE = np.array([TOLERANCE] * 4 + [0.005] * 2)  # M, B, K, I relative; cx, cy [m]


def rigid_reported(theta: np.ndarray) -> np.ndarray:
    """(..., 6) linear (M, M cx, M cy, I, B, K) -> (..., 6) what a rigid payload is reported by:
    (M [kg], B [N s/m], K [N/m], I [kg m^2] about the hand's axis, cx, cy [m]), cx = (M cx) / M."""
    M, Mcx, Mcy, inertia, B, K = np.moveaxis(np.asarray(theta, float), -1, 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.stack([M, B, K, inertia, Mcx / M, Mcy / M], -1)


def rigid_error(theta_hat: np.ndarray, true: np.ndarray) -> np.ndarray:
    """The errors of a rigid payload's estimates theta_hat (..., T, 6), linear parameters, against
    the true reported values true (..., 6) (rigid_reported): M, B, K, I relative, cx, cy absolute
    [m], (..., T, 6); NaN where a relative error's true value is 0."""
    est, true = rigid_reported(theta_hat), np.asarray(true, float)[..., None, :]
    rel = relative_error(est[..., :4], true[..., 0, :4])
    return np.concatenate([rel, np.abs(est[..., 4:] - true[..., 4:])], -1)


def probe_indices(n_steps: int, dt: float) -> np.ndarray:
    """Sample index of each probe time and of the hold's end."""
    idx = [int(round(t / dt)) for t in PROBES] + [n_steps - 1]
    return np.minimum(idx, n_steps - 1)


def recognition_time(rel: np.ndarray, dt: float, tol: float = TOLERANCE) -> np.ndarray:
    """rel (..., T, P) -> (...): the time [s] from which every parameter with a defined error
    stays within ``tol`` until the last sample; inf if the last sample is not within it."""
    ok = np.all((rel <= tol) | np.isnan(rel), axis=-1)  # (..., T)
    T = ok.shape[-1]
    # index just past the last sample that is not within tolerance
    last_bad = np.where(~ok, np.arange(T), -1).max(axis=-1)
    t = (last_bad + 1) * dt
    return np.where(last_bad == T - 1, np.inf, t)


def error_curve(rel: np.ndarray, dt: float) -> np.ndarray:
    """rel (..., T, P) sampled every CURVE_DT seconds from the switch: (..., G, P)."""
    step = max(1, int(round(CURVE_DT / dt)))
    return rel[..., ::step, :]


def median_time(times) -> float | None:
    """Median of recognition times with inf counted as +inf; None if the median is inf."""
    t = np.median(np.asarray(times, float))
    return None if not np.isfinite(t) else float(t)
