"""The weak-form evidence of the measured q (manip.estimators.weakform) and what the sensors give."""
import dataclasses
import json

import numpy as np
import pytest

from manip.errors import InputError
from manip.estimators import weakform
from manip.kernels.state import Epoch, Memory
from manip.learned_psi.kinematic import Kinematics, kinematic_regressor
from manip.physics import twolink
from manip.physics.measure import MEAS_Q, MEAS_V, RING_FIELDS, Sensing, read_sensors, ring_slots
from manip.physics.stepping import PlantIO
from manip.runs import folders
from manip.scheme2 import EXPERIMENTS, train
from manip.scheme2.loop import Scheme2


def _sim(name="estimation-arm", n=2, **kw):
    cfg = dataclasses.replace(EXPERIMENTS[name], seeds=n, **kw).resolved()
    return cfg, Scheme2(cfg, folders.seed_sequences(0, n)[0], threads=1)


def _reference_terms(q, u, arm, dt):
    """Per-sample terms (y_a, y_b, Phi_a, Phi_b) of the arm from q alone, in numpy (module doc)."""
    v = np.zeros_like(q)
    v[1:] = (q[1:] - q[:-1]) / dt
    c2 = np.cos(q[:, 1])
    a = arm.I1 + arm.m1 * arm.r1**2 + arm.I2 + arm.m2 * (arm.l1**2 + arm.r2**2)
    b, d = arm.m2 * arm.l1 * arm.r2, arm.I2 + arm.m2 * arm.r2**2
    H = np.stack([np.stack([a + 2 * b * c2, d + b * c2], -1), np.stack([d + b * c2, d + 0 * c2], -1)], -2)
    J = twolink.jacobian(q, arm.l1, arm.l2)
    G = np.einsum("tki,tkj->tij", J, J)
    cv = twolink.arm_inverse_dynamics(q, v, np.zeros_like(q), arm)  # C(q, v) v
    jdv = twolink.tip_acceleration(q, v, np.zeros_like(q), arm.l1, arm.l2)  # J' v
    x = twolink.tip_position(q, arm.l1, arm.l2)[:, 0]
    vx = np.einsum("tj,tj->t", J[:, 0], v)
    dH, dG = H[1:] - H[:-1], G[1:] - G[:-1]
    t = slice(1, None)
    ya = u[t] - cv[t] + np.einsum("tij,tj->ti", dH, v[t]) / dt
    yb = np.einsum("tij,tj->ti", H[:-1], v[t])
    pa = np.stack([-np.einsum("tij,tj->ti", dG, v[t]) / dt + np.einsum("tki,tk->ti", J[t], jdv[t]),
                   J[t, 0] * vx[t, None], J[t, 0] * x[t, None]], 1)
    pb = np.stack([-np.einsum("tij,tj->ti", G[:-1], v[t]), 0 * v[t], 0 * v[t]], 1)
    return ya, yb, pa, pb


def test_sample_terms_equal_the_numpy_reference():
    cfg, sim = _sim()
    c = sim.consts
    rng = np.random.default_rng(0)
    T = 40
    q = np.cumsum(rng.normal(0, 0.01, (T, 2)), 0) + np.array([0.3, 1.2])
    u = rng.normal(0, 1, (T, 2))
    F = weakform.n_terms(2, 3)
    prev, f, extra = np.zeros(2 + 8), np.zeros(F), np.zeros(3)
    got = []
    scratch = [np.empty((2, 2)), np.empty((1, 2, 2)), np.empty(2), np.empty((3, 2)), np.empty(2), np.empty(2)]
    for k in range(T):
        weakform.sample_terms(False, c.body, q[k], u[k], prev, c.known, c.est_idx, c.dt, f, extra, *scratch, False)
        got.append(f.copy())
    got = np.array(got)[1:].reshape(T - 1, 2, 8)  # per joint: y_a, y_b, Phi_a (3), Phi_b (3)
    ya, yb, pa, pb = _reference_terms(q, u, sim.arm, c.dt)
    np.testing.assert_allclose(got[:, :, 0], ya, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(got[:, :, 1], yb, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(got[:, :, 2:5].transpose(0, 2, 1), pa, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(got[:, :, 5:8].transpose(0, 2, 1), pb, rtol=1e-10, atol=1e-12)


def _arms_tip(arm, n=2):
    """Kinematics whose tip network is the arm's own tip (sine units: cos q1, cos q12, sin q1, sin q12)."""
    center, std = np.array([0.3, 1.2]), np.array([0.4, 0.5])
    rows = np.array([[1.0, 0.0], [1.0, 1.0], [1.0, 0.0], [1.0, 1.0]])
    W1 = rows * std
    b1 = rows @ center + np.array([np.pi / 2, np.pi / 2, 0.0, 0.0])
    W2 = np.array([[arm.l1, arm.l2, 0.0, 0.0], [0.0, 0.0, arm.l1, arm.l2]])
    rep = lambda a: np.ascontiguousarray(np.broadcast_to(a, (n, *a.shape)))  # noqa: E731
    return Kinematics(rep(W1), rep(b1), rep(W2), np.zeros((n, 2)), np.ones((n, 3)), center, std, True)


def test_the_structured_experts_weak_form_is_the_analytic_one_where_their_tip_is_the_arms():
    """sample_terms given the experts' regressor (kinematic_regressor) of a tip network equal to the
    arm's tip gives the analytic terms: the weak form reads only the experts' model of the payload."""
    cfg, sim = _sim()
    c, kin = sim.consts, _arms_tip(sim.arm)
    rng = np.random.default_rng(3)
    T = 30
    q = np.cumsum(rng.normal(0, 0.01, (T, 2)), 0) + np.array([0.3, 1.2])
    u = rng.normal(0, 1, (T, 2))
    F = weakform.n_terms(2, 3)
    out = []
    for given in (False, True):
        prev, f, extra = np.zeros(2 + 8), np.zeros(F), np.zeros(3)
        H, G, col, Y, zero, e = np.empty((2, 2)), np.empty((1, 2, 2)), np.empty(2), np.empty((3, 2)), np.empty(2), \
            np.empty(2)
        rows = []
        for k in range(T):
            if given:
                weakform.backward_velocity(q[k], prev, c.dt, col)
                kinematic_regressor(1, kin, q[k], col, c.est_idx, G, Y, np.empty((3, 4)), zero, e)
            weakform.sample_terms(False, c.body, q[k], u[k], prev, c.known, c.est_idx, c.dt, f, extra, H, G, col, Y,
                                  zero, e, given)
            rows.append(np.concatenate([f, extra]))
        out.append(np.array(rows[1:]))
    np.testing.assert_allclose(out[1], out[0], rtol=1e-9, atol=1e-9)
    assert np.abs(out[0]).max() > 1.0  # the terms are not all near zero


def test_window_statistics_from_moments_equal_direct_weighted_sums():
    cfg, sim = _sim()
    wf, c = sim.consts.weak, sim.consts
    rng = np.random.default_rng(1)
    nd, P = 2, 3
    F = weakform.n_terms(nd, P)
    for n in (9, 57, 400):
        f = rng.normal(0, 1, (n, F))
        moments = np.zeros((weakform.degree(weakform.N_FUNCTIONS) + 1, F))
        for i in range(n):
            weakform.add_moments(moments, f[i], i + 1)
        out = np.zeros(P * P + P + 1)
        want = np.zeros_like(out)
        sigma = np.arange(n + 1) / n
        for fn in range(weakform.N_FUNCTIONS):
            weakform.window_stats(moments, n, wf, fn, nd, P, c.unit, out)
            w = np.polynomial.polynomial.polyval(sigma, wf.coef[fn])
            assert abs(w[0]) < 1e-12 and abs(w[-1]) < 1e-12  # zero at both ends of the window
            wi, dwi = w[1:], np.diff(w) / c.dt
            g = f.reshape(n, nd, 2 + 2 * P)
            y = wi @ g[:, :, 0] + dwi @ g[:, :, 1]
            phi = (np.einsum("i,idp->pd", wi, g[:, :, 2:2 + P]) + np.einsum("i,idp->pd", dwi, g[:, :, 2 + P:])) \
                * c.unit[:, None]
            want[:P * P] = (phi @ phi.T).ravel()
            want[P * P:P * P + P] = phi @ y
            want[-1] = y @ y
            np.testing.assert_allclose(out, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())


@pytest.mark.parametrize("n_functions", [2, 4, 8])
def test_weights_whitened_against_the_noise_span_the_same_functions_with_equal_uncorrelated_noise(n_functions):
    """weak_weights=noise: the weights' noise Gram matrix sum_i Delta^2 w_f Delta^2 w_g is the first
    weight's noise times the identity, each whitened weight is a combination of the plain ones (the
    same span: the generalised least squares over it), the first unchanged, and every weight still
    zero at both ends of the segment with a zero slope there; the detector's fit noise factor is
    theirs; equal weights are as before."""
    plain = weakform._weight_polynomials(n_functions)
    white = weakform._weight_polynomials(n_functions, whiten=True)
    d2 = np.array([weakform.second_differences(c) for c in white])
    gram = d2 @ d2.T
    np.testing.assert_allclose(gram, gram[0, 0] * np.eye(n_functions), rtol=1e-9, atol=1e-7 * gram[0, 0])
    mix = np.linalg.lstsq(plain.T, white.T, rcond=None)[0]
    np.testing.assert_allclose(plain.T @ mix, white.T, atol=1e-9 * np.abs(white).max())
    np.testing.assert_array_equal(white[0], plain[0])
    poly = np.polynomial.polynomial
    for c in white:
        for s in (0.0, 1.0):
            assert abs(poly.polyval(s, c)) < 1e-9 and abs(poly.polyval(s, poly.polyder(c))) < 1e-8
    wf = weakform.weak_form(3e-5, 8, 0.002, n_functions, whiten=True)
    np.testing.assert_allclose(wf.fit_c, gram[0, 0] / 0.002**4, rtol=1e-9)
    np.testing.assert_array_equal(weakform.weak_form(3e-5, 8, 0.002, n_functions).coef, plain)


def test_window_fit_of_exact_sensing_is_exact_after_each_switch(tmp_path):
    """Noise-free, the weak form of q is the equation of motion to rounding: from 0.25 s after
    a switch window-fit's estimates are the payload's (the detector restarts at every switch)."""
    cfg = dataclasses.replace(EXPERIMENTS["estimation-arm"], estimator="window-fit", seeds=2, test_holds=1)
    s = json.loads((train(cfg, tmp_path / "run", quiet=True) / "summary.json").read_text())
    for row in s["per_seed"]:
        for t in row["test"]:
            for lab in ("0.25", "0.5", "end"):
                assert max(t["error_vs_time"][lab].values()) < 1e-6, (t["object"], lab, t["error_vs_time"][lab])


def test_the_detector_holds_still_without_a_switch_and_restarts_at_one():
    """Realistic noise, one object for 3 s: the segment never restarts; then another object: it
    restarts within 0.1 s, at most two blocks before the switch."""
    cfg, sim = _sim(estimator="window-fit", sensor_noise="realistic")
    a, b = np.tile([5.0, 7.0, 4.0], (2, 1)), np.tile([8.0, 3.0, 1.0], (2, 1))
    for _ in range(3):
        sim.run_epoch(a, sim.traj.sample(sim.T), learn=False)
    first = sim.seg.first[:, 0].copy()
    assert (first == 1).all()
    switch = 3 * sim.T
    sim.run_epoch(b, sim.traj.sample(50), learn=False)
    after = sim.seg.first[:, 0]
    assert (after >= switch - 2 * sim.consts.tap).all() and (after <= switch + 50).all(), after - switch
    np.testing.assert_allclose(sim.seg.fit[:, 0], 8.0, rtol=0.3)


def test_the_sensors_read_the_state_of_delay_steps_ago():
    delay, nd, n = 5, 2, 1
    mem = Memory(*(np.zeros((n, 4, nd, 4)) if k == "soma" else np.zeros((n, ring_slots(delay), nd, RING_FIELDS))
                   if k == "ring" else np.zeros((n, 2)) for k in Memory._fields))
    sens = Sensing(False, 0.0, 1.0, 0.002, delay)
    ep = Epoch(*(np.zeros((n, 20, nd, 3)) if k == "noise" else np.zeros(1) for k in Epoch._fields))
    q, v = np.empty(nd), np.empty(nd)
    for k in range(12):
        pos = np.full((n, nd), float(k))
        io = PlantIO(pos, -pos, np.zeros((n, nd)), np.zeros((n, nd)))
        read_sensors(0, k, k, 0, ep.noise, io, mem.ring, sens, q, v)
        np.testing.assert_array_equal(q, max(k - delay, 0))
        np.testing.assert_array_equal(v, -max(k - delay, 0))
        np.testing.assert_array_equal(mem.ring[0, max(k - delay, 0) % ring_slots(delay), :, MEAS_Q], max(k - delay, 0))
        assert MEAS_V == MEAS_Q + 1


def test_model_error_scales_the_controllers_arm_only():
    _, exact = _sim()
    _, off = _sim(model_error=0.05)
    for name in ("m1", "m2", "I1", "I2"):
        assert getattr(off.arm, name) == pytest.approx(1.05 * getattr(exact.arm, name))
    assert (off.arm.l1, off.arm.l2) == (exact.arm.l1, exact.arm.l2)
    for name in ("a", "b", "d"):
        assert getattr(off.consts.body, name) == pytest.approx(1.05 * getattr(exact.consts.body, name))
    assert off.plants[0].model.body_mass.sum() == exact.plants[0].model.body_mass.sum()  # the plant is exact


def test_the_range_prior_is_not_learned_and_weakens_as_the_segment_grows():
    """history_prior=range: learning moves the carried evidence's weight but neither the segment's
    nor the prior's, whose precision is the training range's against the segment's noise, so that it
    falls as the segment since the switch grows (its equations' noise goes as n^-3); the learned prior
    moves with learning. Anything but learned or range, or the range prior off the weak form, is one
    clear error."""
    one, two = np.tile([5.0, 7.0, 4.0], (2, 1)), np.tile([8.0, 3.0, 1.0], (2, 1))
    lp, theta = {}, {}
    for prior in ("learned", "range"):
        _, sim = _sim("estimation-arm-history-structured", sensor_noise="realistic", history_prior=prior)
        sim.kinematics.exact_(sim.arm.l1, sim.arm.l2)  # the experts Psi: the detector sees no switch within an object
        theta0, lp[prior], first = sim.ev.theta.copy(), [], []
        for obj in (one, one, one, two, two):  # a switch after 3 s: the carried evidence is the old segment
            sim.run_epoch(obj, sim.traj.sample(sim.T), learn=True)
            lp[prior].append(sim.ev.log_prec.copy())
            first.append(sim.seg.first[:, 0].copy())
        theta[prior] = sim.ev.theta - theta0
    assert (first[2] == first[1]).all()  # one segment over the first object's last two epochs
    assert (theta["range"][:, weakform.SEGMENT] == 0).all() and (theta["range"][:, weakform.CARRIED] != 0).all()
    assert (theta["learned"][:, weakform.SEGMENT] != 0).all()
    assert (lp["range"][2] < lp["range"][1] - 0.5).all(), lp["range"]  # n from 2 s to 3 s: 3 log 1.5 = 1.2
    assert (lp["learned"][2] != lp["learned"][1]).all()
    cfg = EXPERIMENTS["estimation-arm-history-structured"]
    with pytest.raises(InputError, match="history_prior"):
        dataclasses.replace(cfg, history_prior="flat").resolved()
    with pytest.raises(InputError, match="history_prior=range"):
        dataclasses.replace(EXPERIMENTS["estimation-arm-history"], history_prior="range").resolved()
