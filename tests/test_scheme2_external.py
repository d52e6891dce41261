"""Bring your own estimator (manip.ladder.external): the built-in least-squares rung written as a
Python class gives the built-in rung's estimates through the protocol; what the protocol does with
NaN, out-of-bounds and batched estimates; bad estimators; the RLS example; its overhead."""
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from manip.errors import InputError
from manip.estimators import recognition
from manip.ladder import table as ladder
from manip.ladder.external import external_config, run_holds
from manip.physics.dynamics import bare_torque_np, payload_regressor_np
from manip.scheme2 import EXPERIMENTS
from manip.scheme2.summary import summarise


def _cfg(model="arm", **kw):
    base = {"arm": "estimation-arm", "cart": "estimation-cart"}[model]
    return dataclasses.replace(EXPERIMENTS[base], **{"estimator": "least-squares", "seeds": 2, "test_holds": 1, **kw}
                               ).resolved()


@pytest.mark.parametrize("sensor_noise", ["realistic", "encoder", "off"])
@pytest.mark.parametrize("model", ["arm", "cart"])
def test_least_squares_class_gives_the_built_in_rung(model, sensor_noise, example):
    """Target: under sensor_noise=realistic, the Python class's estimates equal the built-in
    rung's to 1e-9 relative at every probe time of every hold (here: bit for bit, and under
    encoder and off too)."""
    cfg = _cfg(model, sensor_noise=sensor_noise)
    built_in = run_holds(cfg)
    ours = run_holds(external_config(cfg), example("least_squares").LeastSquares, "LeastSquares")
    a, b = built_in.probe_estimates, ours.probe_estimates
    assert a.shape == (2, len(cfg.test_objects), len(recognition.PROBES) + 1,
                       len(cfg.estimate)) and np.isfinite(a).all()
    np.testing.assert_allclose(b, a, rtol=1e-9, atol=0)
    np.testing.assert_array_equal(b, a)
    # the same holds: the feedback-alone pass, which no estimate touches, is the same too
    np.testing.assert_array_equal(ours.rec.a["hold_sq_fb"], built_in.rec.a["hold_sq_fb"])
    assert ours.timing.samples == 2 * (len(ours.rec.seq) * ours.sim.T_hold - 1)


def test_spec_regressors_are_the_kernels():
    cfg = _cfg("arm")
    seen = {}

    class Probe:
        def reset(self, spec):
            seen["spec"] = spec

        def update(self, q, qd, qdd, u):
            return np.full(3, np.nan)

    run_holds(external_config(dataclasses.replace(cfg, seeds=1, test_holds=1, test_objects=cfg.test_objects[:2])),
              Probe, "Probe")
    spec = seen["spec"]
    assert (spec.params == ("M", "B", "K") and spec.ndof == 2 and spec.dt == 0.002
            and spec.measured == ("q", "qd", "qdd"))
    rng = np.random.default_rng(0)
    q, qd, qdd = rng.normal(0, 1, (3, 5, 2))
    psi, tau = spec.payload_regressor(q, qd, qdd), spec.known_torque(q, qd, qdd)
    assert psi.shape == (5, 3, 2) and tau.shape == (5, 2)
    for n in range(5):
        np.testing.assert_array_equal(psi[n], payload_regressor_np(spec.body, q[n], qd[n], qd[n], qdd[n]))
        np.testing.assert_array_equal(tau[n], bare_torque_np(spec.body, q[n], qd[n], qd[n], qdd[n]))
        np.testing.assert_array_equal(spec.payload_regressor(q[n], qd[n], qdd[n]), psi[n])
    with pytest.raises(InputError):
        spec.payload_regressor(q[0], qd[0], qdd[0, :1])


def test_nan_keeps_the_previous_estimate_and_bounds_clip():
    """NaN M keeps the start (the middle of the range), B far above the bound is clipped to it,
    K below 0 to 0, in the estimate the command used at every probe time."""
    cfg = _cfg("arm", seeds=1, test_objects=EXPERIMENTS["estimation-arm"].test_objects[:2])

    class Odd:
        def reset(self, spec):
            self.top = spec.bounds[:, 1]

        def update(self, q, qd, qdd, u):
            return [np.nan, 1e9, -3.0]

    h = run_holds(external_config(cfg), Odd, "Odd")
    top = 2 * cfg.ranges()[:, 1]
    assert np.all(h.probe_estimates[..., 0] == cfg.ranges()[0].mean())
    assert np.all(h.probe_estimates[..., 1] == top[1]) and np.all(h.probe_estimates[..., 2] == 0.0)


def test_infinite_estimates_are_clipped_as_the_built_in_rungs_clip():
    """+inf is clipped to the top of the bound, -inf to 0 (min(max(x, 0), top)); NaN keeps the
    previous estimate, here the start."""
    cfg = _cfg("arm", seeds=1, test_objects=EXPERIMENTS["estimation-arm"].test_objects[:2])

    class Inf:
        def reset(self, spec):
            pass

        def update(self, q, qd, qdd, u):
            return [np.inf, -np.inf, np.nan]

    h = run_holds(external_config(cfg), Inf, "Inf")
    top = 2 * cfg.ranges()[:, 1]
    assert np.all(h.probe_estimates[..., 0] == top[0]) and np.all(h.probe_estimates[..., 1] == 0.0)
    assert np.all(h.probe_estimates[..., 2] == cfg.ranges()[2].mean())


def test_batched_estimator_equals_one_per_seed(example):
    rls = example("rls")

    class Batched:
        batched = True

        def reset(self, spec):
            assert spec.seed == -1
            self.each = [rls.RLS() for _ in range(spec.seeds)]
            for e in self.each:
                e.reset(spec)

        def update(self, q, qd, qdd, u):
            return np.array([e.update(*(x[m] for x in (q, qd, qdd, u))) for m, e in enumerate(self.each)])

    cfg = external_config(_cfg("cart"))
    one = run_holds(cfg, rls.RLS, "RLS")
    both = run_holds(cfg, Batched, "Batched")
    np.testing.assert_array_equal(one.probe_estimates, both.probe_estimates)


def test_rls_example_recognises_without_noise(example):
    """The RLS example (20 ms memory): within 1e-4 of M, B, K 0.5 s after every switch, recognised
    in under 0.3 s, tracking at least 5x better than feedback alone (median over seeds and holds)."""
    cfg = external_config(_cfg("arm"))
    h = run_holds(cfg, example("rls").RLS, "RLS")
    row = ladder.row(summarise(h.sim.cfg, h.sim, h.rec, h.wall_seconds, "complete", 0.0))
    assert all(row["worst_at_0.5"][p] < 1e-4 for p in "MBK")
    assert row["recognition_time"]["median"] < 0.3 and row["gain"]["median"] > 5
    assert h.timing.protocol_us_per_sample < 200  # measured about 10-30 here (README); a gross regression fails


@pytest.mark.parametrize("update, needle", [
    (lambda self, q, qd, qdd, u: 1 / 0, "ZeroDivisionError"),
    (lambda self, q, qd, qdd, u: np.zeros(2), "shape (2,)"),
    (lambda self, q, qd, qdd, u: "three", "not an array of numbers"),
])
def test_bad_estimators_are_one_line(update, needle):
    cls = type("Bad", (), {"reset": lambda self, spec: None, "update": update})
    with pytest.raises(InputError) as err:
        run_holds(external_config(_cfg("cart", seeds=1)), cls, "Bad")
    assert needle in str(err.value) and "\n" not in str(err.value) and str(err.value).startswith("Bad.update")


def test_external_is_not_a_training_rung():
    from manip.scheme2 import train

    with pytest.raises(InputError, match="manip ladder"):
        train(external_config(_cfg("cart")), Path("/nonexistent/never-made"))
