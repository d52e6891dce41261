"""What scheme 2's controller measures each 2 ms sample, compiled: the sensor reading and the
completed sample (manip.physics.sensors names the settings).

The sensors read the state of time t = k - delay (``sensor_delay``); a sample is complete once its
acceleration is read, the sample of time s = k - 1 - delay with the command u_s applied then, and
that is what the estimators learn from. Everything passes through ``ring`` (Memory), one slot per
step. The timing in full: docs/architecture.md, "The timing of a measurement".
"""
from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from .sensors import SensorSpec, derive, encoder_of, quantise

TRUE_Q, TRUE_V, TRUE_A, COMMAND, MEAS_Q, MEAS_V, MEAS_A = range(7)
RING_FIELDS = 7


class Sensing(NamedTuple):
    """What the kernel needs of the sensing setting."""

    encoder: bool   # only q is measured, quantised; q', q'' derived (manip.physics.sensors.Encoder)
    count: float    # encoder count [rad or m]
    alpha: float    # derivative filter gain
    dt: float       # [s]
    delay: int      # sensor latency [samples]


def sensing_of(spec: SensorSpec, dt: float, delay: int) -> Sensing:
    """The Sensing of a sensor setting, sampled every dt [s], ``delay`` samples late."""
    e = encoder_of(spec, dt)
    return Sensing(encoder=e.on, count=e.count, alpha=e.alpha, dt=e.dt, delay=delay)


def ring_slots(delay: int) -> int:
    """Slots of the ring: the completed sample k - 1 - delay back to the step k."""
    return delay + 2


@numba.njit(cache=True)
def read_sensors(m, j, k, k_reset, noise, io, ring, sens, q, v):
    """Step k of seed m: record the true state and the last step's acceleration in the ring
    (Memory.ring), then read the sensors: q, v (nd) = the measured q, q' of time
    t = max(k - delay, k_reset) (the feedback's); noise: Epoch.noise.

    The helpers of a sample take the arrays they touch, not the named tuples that hold them:
    every array passed to a compiled call is reference-counted on the way in and out (about
    12 ns each here), and a tuple of 20 arrays per seed per sample cost more than the sample's
    arithmetic (manip bench, breakdown)."""
    nd = q.shape[0]
    R = ring.shape[1]
    sk = k % R
    for d in range(nd):
        ring[m, sk, d, TRUE_Q] = io.qpos[m, d]
        ring[m, sk, d, TRUE_V] = io.qvel[m, d]
        if k > k_reset:
            ring[m, (k - 1) % R, d, TRUE_A] = io.qacc[m, d]
    t = max(k - sens.delay, k_reset)
    st, sp = t % R, (t - 1) % R
    out = np.empty(2)
    for d in range(nd):
        r = ring[m, st, d]
        if sens.encoder:
            q[d] = quantise(r[TRUE_Q], sens.count)
            p = ring[m, sp, d]
            derive(sens, q[d], p[MEAS_Q], p[MEAS_V], p[MEAS_A], t > k_reset, out)
            v[d] = out[0]
            r[MEAS_A] = out[1]
        else:
            q[d] = r[TRUE_Q] + noise[m, j, d, 2]
            v[d] = r[TRUE_V] + noise[m, j, d, 1]
            r[MEAS_A] = noise[m, j, d, 0]
        r[MEAS_Q] = q[d]
        r[MEAS_V] = v[d]


@numba.njit(cache=True)
def record_command(m, k, ring, u):
    """The command u (nd) applied at step k, into the ring."""
    sk = k % ring.shape[1]
    for d in range(u.shape[0]):
        ring[m, sk, d, COMMAND] = u[d]


@numba.njit(cache=True)
def completed_sample(m, k, k_reset, ring, sens, meas, u):
    """The sample completed at step k, of time s = k - 1 - delay: its measured (q'', q', q) into
    meas (3, nd) and its command into u (nd); returns s - k_reset, its count since the reset
    (negative: none yet)."""
    s = k - 1 - sens.delay
    if s < k_reset:
        return -1
    R = ring.shape[1]
    r0, r1 = ring[m, s % R], ring[m, (s + 1) % R]
    for d in range(u.shape[0]):
        meas[0, d] = r1[d, MEAS_A] if sens.encoder else r0[d, TRUE_A] + r0[d, MEAS_A]
        meas[1, d] = r0[d, MEAS_V]
        meas[2, d] = r0[d, MEAS_Q]
        u[d] = r0[d, COMMAND]
    return s - k_reset
