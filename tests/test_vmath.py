"""manip.vmath against numpy: exp, tanh and the logistic function over a layer, to 1e-15 relative
over the range each computes, and its limits (0 below EXP_LOW, infinity above EXP_HIGH, NaN kept)."""
import numba
import numpy as np
import pytest

from manip import vmath


@numba.njit(cache=True)
def _layer(kind, x):
    v, t = x.copy(), np.empty(x.size)
    if kind == 0:
        vmath.exp_layer(v, t, x.size)
    elif kind == 1:
        vmath.tanh_layer(v, t, x.size)
    else:
        vmath.sigmoid_layer(v, t, x.size)
    return v


def _rel(a, b):
    nz = b != 0
    return np.max(np.abs(a[nz] - b[nz]) / np.abs(b[nz]))


def test_exp_to_the_last_bits_over_its_range():
    rng = np.random.default_rng(1)
    x = np.concatenate([rng.uniform(vmath.EXP_LOW, vmath.EXP_HIGH, 100_000), rng.uniform(-2, 2, 100_000),
                        np.geomspace(1e-300, 1, 500), -np.geomspace(1e-300, 1, 500),
                        [0.0, vmath.EXP_LOW, vmath.EXP_HIGH, np.log(2.0), -np.log(2.0)]])
    assert _rel(_layer(0, x), np.exp(x)) < 1e-15
    assert _layer(0, np.array([0.0]))[0] == 1.0


def test_tanh_and_logistic_to_the_last_bits_near_zero_and_far():
    rng = np.random.default_rng(2)
    x = np.concatenate([rng.uniform(-30, 30, 100_000), rng.uniform(-1e-3, 1e-3, 10_000),
                        np.geomspace(1e-300, 5, 2000), -np.geomspace(1e-300, 5, 2000)])
    assert _rel(_layer(1, x), np.tanh(x)) < 1e-15
    assert _rel(_layer(2, x), 1.0 / (1.0 + np.exp(-x))) < 1e-15


@pytest.mark.parametrize("kind, x, want", [
    (0, [np.nan, np.inf, -np.inf, 710.0, -708.5, -1e6], [np.nan, np.inf, 0.0, np.inf, 0.0, 0.0]),
    (1, [np.nan, np.inf, -np.inf, 25.0, -25.0], [np.nan, 1.0, -1.0, 1.0, -1.0]),
    (2, [np.nan, np.inf, -np.inf, 800.0, -800.0], [np.nan, 1.0, 0.0, 1.0, 0.0])])
def test_limits_and_nan(kind, x, want):
    np.testing.assert_array_equal(_layer(kind, np.array(x)), np.array(want))


def test_a_layer_is_each_element_alone():
    """The same value in a layer of any length and at any position (no lane mixes with another)."""
    x = np.random.default_rng(3).normal(0, 5, 37)
    whole = _layer(2, x)
    assert all(_layer(2, x[i:i + 1])[0] == whole[i] for i in range(x.size))

