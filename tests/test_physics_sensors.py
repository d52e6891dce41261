"""The sensing settings: parsing, the encoder's quantiser and its derived derivatives."""
import math

import numpy as np
import pytest

from manip.errors import InputError
from manip.physics import sensors
from manip.physics.measure import Sensing


def test_settings_scale_the_preset_and_the_encoder_count():
    base = sensors.parse("realistic", "arm")
    assert base.std == sensors.PRESETS["realistic"]["arm"] and not base.encoder
    four = sensors.parse("realistic:4", "arm")
    np.testing.assert_allclose(four.std, 4 * np.array(base.std))
    enc = sensors.parse("encoder", "arm")
    assert enc.encoder and enc.count == 2 * math.pi / 2**16 and enc.std == (0.0, 0.0, 0.0)
    assert sensors.parse("encoder:2", "cart").count == 2 * 1e-4
    assert enc.q_error_std == pytest.approx(enc.count / math.sqrt(12))
    assert sensors.parse("off", "arm").exact and sensors.parse("realistic:0", "arm").exact
    assert sensors.parse("encoder:0", "cart").exact
    assert sensors.parse("1e-4,0,0", "cart").std == (1e-4, 0.0, 0.0)


@pytest.mark.parametrize("bad", ["realistic:-1", "realistic:nan", "encoder:x", "encoder:inf", "bogus", "off:2",
                                 "1,2", "1,2,-3", "realistic:"])
def test_bad_settings_are_one_line_errors(bad):
    with pytest.raises(InputError) as e:
        sensors.parse(bad, "arm")
    assert "\n" not in str(e.value) and "sensor_noise" in str(e.value)


def test_quantise_rounds_to_the_nearest_count():
    rng = np.random.default_rng(0)
    count = 2 * math.pi / 2**16
    for x in rng.uniform(-4, 4, 2000):
        y = sensors.quantise(x, count)
        assert abs(y - x) <= count / 2 * (1 + 1e-12)
        assert abs(y / count - round(y / count)) < 1e-9


def _derived(q, sens):
    """The encoder's (q', q'') along a sampled q, by the filter's definition (numpy reference)."""
    v, a, out = np.zeros(len(q)), np.zeros(len(q)), np.empty(2)
    for k in range(1, len(q)):
        sensors.derive(sens, q[k], q[k - 1], v[k - 1], a[k - 1], True, out)
        v[k], a[k] = out
    return v, a


def test_derived_derivatives_are_the_low_passed_differences():
    dt = 0.002
    spec = sensors.parse("encoder", "arm")
    sens = Sensing(*sensors.encoder_of(spec, dt)[:4], 0)
    alpha = dt / (sensors.DERIVATIVE_TAU + dt)
    assert sens.alpha == pytest.approx(alpha)
    t = np.arange(3000) * dt
    acc = 1.5
    q = 0.5 * acc * t**2  # a constant acceleration: after the transients, q'' is exact and q' lags
    v, a = _derived(q, sens)
    ref_v = np.zeros_like(q)
    for k in range(1, len(q)):  # x_k = x_{k-1} + alpha (d_k - x_{k-1}) on the backward difference
        ref_v[k] = ref_v[k - 1] + alpha * ((q[k] - q[k - 1]) / dt - ref_v[k - 1])
    np.testing.assert_allclose(v, ref_v, rtol=1e-12, atol=1e-12)
    assert a[-1] == pytest.approx(acc, rel=1e-9)
    lag = t[-1] - v[-1] / acc  # the velocity's lag [s]: the filter's tau and half a step
    assert lag == pytest.approx(sensors.DERIVATIVE_TAU + dt / 2, rel=0.05)
    # on the quantised q of a slow sine, the derived q' stays within the count's differencing noise
    s = np.sin(t)
    vq, _ = _derived(np.array([sensors.quantise(x, spec.count) for x in s]), sens)
    err = vq[500:] - np.cos(t[500:] - sensors.DERIVATIVE_TAU - dt / 2)
    assert np.abs(err).max() < 5 * spec.count / dt * math.sqrt(alpha)
