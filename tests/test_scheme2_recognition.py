"""The recognition measurement (error vs time since a switch, recognition time) on hand-made
traces, the hold sequence, and the ladder's statistics on a hand-made summary."""
import math

import numpy as np
import pytest

from manip.estimators import recognition
from manip.ladder import table as ladder

DT = 0.002


def _ramp(T=750, true=(2.0, 4.0, 0.0)):
    """An estimate that starts at twice the truth and reaches it linearly at 0.21 s."""
    t = np.arange(T) * DT
    frac = np.clip(1 - t / 0.21, 0, None)  # relative error of M and B
    p_hat = np.outer(1 + frac, np.array(true))
    p_hat[:, 2] = 7.0  # K: true value 0, so its error is undefined
    return t, frac, p_hat, np.array(true)


def test_error_vs_time_and_recognition_time_of_a_hand_made_trace():
    t, frac, p_hat, true = _ramp()
    rel = recognition.relative_error(p_hat, true)
    assert np.isnan(rel[:, 2]).all()  # K = 0: no relative error
    idx = recognition.probe_indices(len(t), DT)
    want = [max(1 - tp / 0.21, 0.0) for tp in recognition.PROBES] + [0.0]
    np.testing.assert_allclose(rel[idx, 0], want, atol=1e-12)
    np.testing.assert_allclose(rel[idx, 1], want, atol=1e-12)
    # within 10 % from 1 - t / 0.21 <= 0.1, i.e. t >= 0.189 s: sample 95
    assert recognition.recognition_time(rel, DT) == pytest.approx(95 * DT)
    curve = recognition.error_curve(rel, DT)
    assert curve.shape == (len(t[::5]), 3) and curve[1, 0] == pytest.approx(1 - 0.01 / 0.21)


def test_recognition_time_restarts_after_a_late_excursion_and_is_inf_if_the_end_is_off():
    t, _, p_hat, true = _ramp()
    p_hat[500, 1] = 1.5 * true[1]  # B off by 50 % at t = 1.0 s, once
    rel = recognition.relative_error(p_hat, true)
    assert recognition.recognition_time(rel, DT) == pytest.approx(501 * DT)
    p_hat[-1, 0] = 0.0  # the last sample off: never recognised
    assert recognition.recognition_time(recognition.relative_error(p_hat, true), DT) == math.inf
    assert recognition.median_time([0.1, math.inf, math.inf]) is None
    assert recognition.median_time([0.1, 0.3, math.inf]) == pytest.approx(0.3)


@pytest.mark.parametrize("n, holds", [(2, 4), (3, 4), (8, 4)])
def test_every_hold_is_entered_by_a_switch_and_each_object_is_held_equally_often(n, holds):
    seq = recognition.hold_sequence(n, holds, seed=3)
    assert len(seq) == 1 + n * holds
    assert (seq[1:] != seq[:-1]).all()
    assert (np.bincount(seq[1:], minlength=n) == holds).all()
    with pytest.raises(ValueError):
        recognition.hold_sequence(1, holds, 0)


def _test(obj, err, rec, fb=1.0, learned=0.1, in_range=True):
    probes = {lab: {"M": err} for lab in ladder.LABELS}
    return {"object": obj, "in_range": in_range, "error_vs_time": probes, "recognition_time": rec,
            "rmse_feedback_only": fb, "rmse_learned": learned}


def test_ladder_row_medians_over_seeds_and_in_range_objects():
    seeds = [{"status": "ok", "test": [_test("a", 0.01, 0.2), _test("b", 0.03, None),
                                       _test("far", 9.0, None, in_range=False)]},
             {"status": "ok", "test": [_test("a", 0.02, 0.1, learned=0.5), _test("b", 0.04, 0.3),
                                       _test("far", 9.0, None, in_range=False)]},
             {"status": "diverged", "test": [_test("a", 0.0, None), _test("b", 0.0, None)]}]
    s = {"estimate": "M", "per_seed": seeds, "estimator": "history", "model": "cart", "psi": "analytic",
         "sensor_noise": "off", "experiment": "x", "sim_seconds": 1.0}
    r = ladder.row(s)
    assert r["objects"] == ["a", "b"]  # the out-of-range object is left out
    # errors over the six (seed, object) pairs, the diverged seed's two counted as +inf:
    # 0.01 0.02 0.03 0.04 inf inf -> lower median 0.03
    assert r["error"]["0.5"]["M"]["median"] == pytest.approx(0.03)
    assert (r["error"]["0.5"]["M"]["q25"], r["error"]["0.5"]["M"]["q75"]) == pytest.approx((0.02, 0.04))
    assert r["worst_at_0.5"]["M"] == pytest.approx(0.04)  # object b: 0.03 0.04 inf -> 0.04
    # recognition: 0.2 inf 0.1 0.3 inf inf -> 0.3
    assert r["recognition_time"]["median"] == pytest.approx(0.3)
    # gains 10, 10, 2, 10 and 0 for the diverged seed's two
    assert r["gain"]["median"] == pytest.approx(2.0)
