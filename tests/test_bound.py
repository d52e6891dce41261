"""The Cramer-Rao bound (manip.estimators.bound) against what can be computed without it: the cart's
sensitivities from its own linear recursion, and the bound's behaviour that could fail."""
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from manip.errors import InputError
from manip.estimators import bound
from manip.physics.payloads import physical_of

DT = 0.002


@pytest.fixture(scope="module")
def bound_sysid():
    """scripts/bound_sysid.py as a module: the comparison with mujoco.sysid. Skipped without the
    mujoco[sysid] extra."""
    pytest.importorskip("scipy")
    pytest.importorskip("absl")
    spec = importlib.util.spec_from_file_location(
        "bound_sysid", Path(__file__).resolve().parents[1] / "scripts" / "bound_sysid.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def cart_recursion(M, B, K, x0, v0, u):
    """The cart's MuJoCo step written out (Euler without implicit damping: a = (u - B v - K x) / M,
    v += dt a, x += dt v) with the sensitivities of x to (ln M, ln B, ln K, x0, v0) propagated by
    the same linear recursion, differentiated by hand. Returns x (T + 1,), S (T + 1, 5)."""
    T = len(u)
    x, v = np.empty(T + 1), np.empty(T + 1)
    sx, sv = np.zeros((T + 1, 5)), np.zeros((T + 1, 5))
    x[0], v[0] = x0, v0
    sx[0, 3], sv[0, 4] = 1.0, 1.0
    for k in range(T):
        a = (u[k] - B * v[k] - K * x[k]) / M
        # d a / d theta: explicit parts (ln M, ln B, ln K) and through the state
        da = (-B * sv[k] - K * sx[k]) / M
        da[0] += -a
        da[1] += -B * v[k] / M
        da[2] += -K * x[k] / M
        v[k + 1] = v[k] + DT * a
        x[k + 1] = x[k] + DT * v[k + 1]
        sv[k + 1] = sv[k] + DT * da
        sx[k + 1] = sx[k] + DT * sv[k + 1]
    return x, sx


@pytest.fixture(scope="module")
def cart_hold():
    rng = np.random.default_rng(3)
    T = 300
    u = np.cumsum(rng.standard_normal(T)) * 2.0  # a rough command [N]
    return (3.0, 2.0, 8.0), 0.4, -0.7, u


def test_cart_replay_is_the_recursion(cart_hold):
    """The replays are MuJoCo's cart: the same positions as the written-out step to 1e-12."""
    (M, B, K), x0, v0, u = cart_hold
    x, _ = cart_recursion(M, B, K, x0, v0, u)
    plant = bound.replay_plant("cart", 1)
    q = bound.replay(plant, np.array([[M, B, K]]), np.array([[x0]]), np.array([[v0]]), u[None, :, None],
                     np.zeros(1, dtype=np.int64))
    assert np.max(np.abs(q[0, :, 0] - x)) < 1e-12


def test_cart_sensitivities_and_bound_exact(cart_hold):
    """Central differences of replays give the exact sensitivities (the linear recursion) to 1e-7,
    and the bound of M, B, K agrees with the one from the exact sensitivities to 1e-6."""
    (M, B, K), x0, v0, u = cart_hold
    _, S_exact = cart_recursion(M, B, K, x0, v0, u)
    S = bound.sensitivities("cart", np.array([[M, B, K]]), np.array([[x0]]), np.array([[v0]]), u[None, :, None],
                            (0, 1, 2))[0, :, 0]  # (T + 1, 5)
    rel = np.linalg.norm(S - S_exact, axis=0) / np.linalg.norm(S_exact, axis=0)
    assert rel.max() < 1e-7, rel
    sigma = 1e-4
    n = bound.probe_samples([0.1, 0.3, 0.6], DT, len(u))
    ours = bound.hold_bounds(model="cart", payloads=np.array([M, B, K]), q0=[x0], qd0=[v0], u=u[:, None],
                             sigma=sigma, estimate="MBK", probes=[0.1, 0.3, 0.6])
    exact = bound.marginal_std(bound.information(S_exact[None, :, None, :], sigma, n), 3)[0]
    assert np.allclose(ours, exact, rtol=1e-6, atol=0), (ours, exact)
    F = S_exact[: n[-1] + 1].T @ S_exact[: n[-1] + 1] / sigma**2
    assert np.allclose(exact[-1], np.sqrt(np.diag(np.linalg.inv(F)))[:3], rtol=1e-8)


def test_bound_shape_and_limits():
    """Probe 0 (the switch's own sample informs q0 alone): not finite; then finite, shrinking, and
    scaling with sigma; a zero-valued parameter has no relative bound (NaN)."""
    q0, qd0, u = bound.proxy_hold("arm", (5, 7, 4), 0.5)
    probes = (0.0, 0.05, 0.1, 0.25, 0.5)
    b1 = bound.hold_bounds(model="arm", payloads=(5, 7, 4), q0=q0, qd0=qd0, u=u, sigma=3e-5, probes=probes)
    b2 = bound.hold_bounds(model="arm", payloads=(5, 7, 4), q0=q0, qd0=qd0, u=u, sigma=6e-5, probes=probes)
    assert b1.shape == (5, 3) and np.isinf(b1[0]).all()
    assert np.isfinite(b1[1:]).all() and (np.diff(b1[1:], axis=0) < 0).all()
    assert np.allclose(b2[1:], 2 * b1[1:], rtol=1e-9)
    q0, qd0, u = bound.proxy_hold("arm", (5, 0, 4), 0.2)
    b0 = bound.hold_bounds(model="arm", payloads=(5, 0, 4), q0=q0, qd0=qd0, u=u, sigma=3e-5, probes=(0.2,))
    assert np.isnan(b0[0, 1]) and np.isfinite(b0[0, [0, 2]]).all()


def test_batched_holds_equal_one_at_a_time():
    """Several holds in one model give each hold's own bound."""
    holds = [((1, 2, 8), 0), ((8, 3, 1), 1)]
    rows = [bound.proxy_hold("arm", p, 0.3, seed=s) for p, s in holds]
    alone = [bound.hold_bounds(model="arm", payloads=p, q0=r[0], qd0=r[1], u=r[2], sigma=3e-5, probes=(0.1, 0.3))
             for (p, _), r in zip(holds, rows)]
    both = bound.hold_bounds(model="arm", payloads=np.array([p for p, _ in holds], float),
                             q0=np.array([r[0] for r in rows]), qd0=np.array([r[1] for r in rows]),
                             u=np.array([r[2] for r in rows]), sigma=3e-5, probes=(0.1, 0.3))
    assert np.allclose(both, np.array(alone), rtol=1e-12)


def test_proxy_bound_output():
    """What `manip bound --json` prints: the probes up to T, None where not finite; the cart M alone."""
    out = bound.proxy_bound(model="cart", payload=(5, 0, 0), sigma=1e-4, seconds=0.3)
    assert out["seconds"] == [0.0, 0.05, 0.1, 0.25] and set(out) == {"seconds", "M"}
    assert out["M"][0] is None and all(isinstance(v, float) and v > 0 for v in out["M"][1:])
    arm = bound.proxy_bound(model="arm", payload=(1, 2, 8), sigma=3e-5, seconds=0.5)
    assert set(arm) == {"seconds", "M", "B", "K"} and len(arm["B"]) == 5


@pytest.mark.parametrize("kwargs, match", [
    (dict(sigma=0.0), "sigma"),
    (dict(sigma=float("nan")), "sigma"),
    (dict(payloads=(0.0, 1.0, 1.0)), "M"),
    (dict(q0=[0.1]), "q0"),
    (dict(u=np.zeros((10, 3))), "u"),
    (dict(probes=(0.5,)), "probes"),
    (dict(estimate="X"), "estimate"),
    (dict(u=np.full((10, 2), np.nan)), "non-finite"),
])
def test_bad_input(kwargs, match):
    args = dict(model="arm", payloads=(1.0, 2.0, 8.0), q0=[0.3, 1.2], qd0=[0.0, 0.0], u=np.zeros((10, 2)),
                sigma=3e-5, probes=(0.0, 0.02))
    args.update(kwargs)
    with pytest.raises(InputError, match=match):
        bound.hold_bounds(**args)


def test_bound_matches_mujoco_sysid(bound_sysid):
    """mujoco.sysid's intervals (output-error least squares, the same unknowns and data, its
    half-width as a std with the noise std given) agree with the bound within 25 % (measured: 0.1 %),
    its estimate lies within four bound stds of the truth and the output-error rung's within two
    bound stds of sysid's; one 0.3 s hold per model
    (scripts/bound_sysid.py runs three each and prints the wall times). Skipped without the
    mujoco[sysid] extra."""
    bs = bound_sysid
    rng = np.random.default_rng(0)
    for model, p in (("arm", (8, 3, 1)), ("cart", (5, 0, 0))):
        sigma = bs.SIGMA[model]
        q0, qd0, u = bound.proxy_hold(model, p, 0.3)
        y = bs.measured(model, p, q0, qd0, u, sigma, rng)
        S = bound.sensitivities(model, np.array([p], float), q0[None], qd0[None], u[None], bound.ESTIMATED[model])
        ours = bound.marginal_std(bound.information(S[:, 1:], sigma, [len(u) - 1]), len(bound.ESTIMATED[model]))[0, 0]
        est, theirs = bs.sysid_std(model, p, q0, qd0, u, y, sigma)
        assert np.all(np.abs(ours / theirs - 1) < 0.25), (model, ours, theirs)
        truth = np.array(p, float)[list(bound.ESTIMATED[model])]
        assert np.all(np.abs(est - truth) / truth < 4 * ours), (model, est, ours)
        mine = bs.output_error_estimate(model, q0, qd0, u, y, sigma)  # the online rung at the hold's end
        assert np.all(np.abs(mine - est) / truth < 2 * ours), (model, mine, est, ours)


def test_information_in_model_units():
    """hold_information's F / (unit unit^T) is the information in model units: its inverse gives
    the bound std in kg, N s/m, N/m, the relative one times the value."""
    p = (4.0, 6.0, 5.0)
    q0, qd0, u = bound.proxy_hold("arm", p, 0.25)
    args = dict(model="arm", payloads=p, q0=q0, qd0=qd0, u=u, sigma=3e-5, probes=(0.25,))
    F, unit = bound.hold_information(**args)
    absolute = np.sqrt(np.diag(np.linalg.inv(F[0] / np.outer(unit, unit))))[:3]
    assert np.allclose(absolute, bound.hold_bounds(**args)[0] * np.array(p), rtol=1e-6)


# ---- a payload with shape (issue 31) ---------------------------------------------------------------------
SHAPED = (5.0, 7.0, 4.0, 0.05, -0.03, 5.0 * 0.07**2)  # (M, B, K, cx, cy, I_com)


@pytest.fixture(scope="module")
def shaped_hold():
    q0, qd0, u = bound.proxy_hold("arm", SHAPED, 0.5)
    return dict(model="arm", payloads=SHAPED, q0=q0, qd0=qd0, u=u, sigma=3e-5, probes=(0.25, 0.5))


def test_shape_known_is_the_rigid_information_mapped(shaped_hold):
    """Two independent sets of replays agree: the bound of M, B, K with the shape known (the point-mass
    machinery's perturbations of M, B, K on a plant carrying the shape) equals the one from the six linear
    parameters' information mapped by d(M, M cx, M cy, I, B, K) / d(M, B, K) = (1, cx, cy, cx^2 + cy^2, ...)
    at fixed cx, cy, I_com (the chain rule), to 1e-6."""
    Fp, up = bound.hold_information(**shaped_hold, estimate="MBK")
    Fl, ul = bound.hold_information(**shaped_hold, estimate="rigid")
    M, B, K, cx, cy, _ = SHAPED
    J = np.zeros((10, 7))
    J[:6, 0] = 1.0, cx, cy, cx * cx + cy * cy, 0.0, 0.0
    J[4, 1] = J[5, 2] = 1.0
    J[6:, 3:] = np.eye(4)
    Gl = J.T @ (Fl / np.outer(ul, ul)) @ J  # model units
    mapped = np.sqrt(np.einsum("pii->pi", np.linalg.inv(Gl)))[:, :3] / np.array([M, B, K])
    known = bound.hold_bounds(**shaped_hold, estimate="MBK")
    assert np.allclose(known, mapped, rtol=1e-6, atol=0), (known, mapped)
    assert np.allclose(known, bound.marginal_std(Fp, 3), rtol=1e-12)
    assert (bound.hold_bounds_rigid(**{k: v for k, v in shaped_hold.items() if k != "model"})[:, [0, 4, 5]]
            > 3 * known).all()  # the shape unknown costs information


def test_rigid_at_a_point_mass_is_the_point_machinery():
    """A point mass with the six linear parameters: the rows and columns of M, B, K and the switch state
    are bit for bit the point-mass machinery's (the same replays: M cx = M cy = I = 0 held)."""
    q0, qd0, u = bound.proxy_hold("arm", (5, 7, 4), 0.3)
    args = dict(model="arm", payloads=(5.0, 7.0, 4.0), q0=q0, qd0=qd0, u=u, sigma=3e-5, probes=(0.1, 0.3))
    F3, _ = bound.hold_information(**args)
    F6, unit = bound.hold_information(**args, estimate="rigid")
    idx = [0, 4, 5, 6, 7, 8, 9]
    assert np.array_equal(F6[:, idx][:, :, idx], F3)
    assert np.allclose(unit[:6], [5.0, 0.4, 0.4, 5 * 0.08**2, 7.0, 4.0])  # M cx, M cy: M 0.08 m; I at 0: M 0.08^2
    # a step of M cx below MuJoCo's sameframe tolerance (cx 8e-8 m, a centre of mass it would ignore) still acts
    kw = {k: v for k, v in args.items() if k != "model"}
    small = bound.hold_bounds_rigid(**kw, rel_step=1e-6)
    assert np.allclose(small[:, 1:3], bound.hold_bounds_rigid(**kw)[:, 1:3], rtol=1e-3)


def test_rigid_report_is_the_delta_method(shaped_hold):
    """hold_bounds_rigid's columns from the joint covariance: M, I, B, K relative as hold_bounds gives
    them, cx, cy [m] those of the information re-parametrised to (M, cx, cy, I_com, B, K) (the chain rule,
    exact for the bound); a point mass off the grip (I_com = 0, the edge of the physical set) is finite."""
    kw = {k: v for k, v in shaped_hold.items() if k != "model"}
    rep = bound.hold_bounds_rigid(**kw)
    rel = bound.hold_bounds(**shaped_hold, estimate="rigid")  # (M, Mcx, Mcy, I, B, K) relative
    assert np.allclose(rep[:, [0, 3, 4, 5]], rel[:, [0, 3, 4, 5]], rtol=1e-9)
    F, unit = bound.hold_information(**shaped_hold, estimate="rigid")
    M, B, K, cx, cy, ic = SHAPED
    J = np.eye(10)  # d (M, M cx, M cy, I, ...) / d (M, cx, cy, I_com, ...)
    J[1, 0], J[2, 0], J[1, 1], J[2, 2] = cx, cy, M, M
    J[3, :4] = cx * cx + cy * cy, 2 * M * cx, 2 * M * cy, 1.0
    phys = np.sqrt(np.einsum("pii->pi", np.linalg.inv(J.T @ (F / np.outer(unit, unit)) @ J)))
    assert np.allclose(rep[:, 1:3], phys[:, 1:3], rtol=1e-6), (rep[:, 1:3], phys[:, 1:3])
    edge = bound.hold_bounds_rigid(**{**kw, "payloads": (5.0, 7.0, 4.0, 0.05, -0.03, 0.0)})
    assert np.isfinite(edge).all() and (edge > 0).all()


def test_rigid_proxy_bound_and_bad_input(shaped_hold):
    """`manip bound`'s function with estimate="rigid": the report's keys; a shape on the cart, a negative
    inertia and unknown names are refused."""
    out = bound.proxy_bound(model="arm", payload=SHAPED, sigma=3e-5, seconds=0.25, estimate="rigid")
    assert set(out) == {"seconds", *bound.RIGID_REPORT} and out["cx"][0] is None and 0 < out["cx"][-1] < 1
    assert bound.theta_names("arm", "rigid")[:6] == ("M", "Mcx", "Mcy", "I", "B", "K")
    cart = dict(model="cart", payloads=(5.0, 0.0, 0.0), q0=[0.1], qd0=[0.0], u=np.zeros((10, 1)), sigma=1e-4,
                probes=(0.02,))
    for kwargs, match in ((dict(cart, estimate="rigid"), "arm alone"),
                          (dict(cart, payloads=(5.0, 0.0, 0.0, 0.01, 0.0, 0.0)), "arm alone"),
                          (dict(shaped_hold, payloads=(5.0, 7.0, 4.0, 0.0, 0.0, -1e-3)), "I_com"),
                          (dict(shaped_hold, estimate=("M", "I", "X")), "estimate")):
        with pytest.raises(InputError, match=match):
            bound.hold_bounds(**kwargs)


def test_rigid_bound_matches_mujoco_sysid(bound_sysid):
    """A shaped 0.5 s hold: mujoco.sysid's fit of the physical parameters (M, B, K, the centre of mass,
    I_com and the switch state) and its covariance with the delta method agree with hold_bounds_rigid's
    report within 25 % (measured: 2 %), its estimate lies within four bound stds of the truth and the
    output-error rung's within two of sysid's (scripts/bound_sysid.py). Skipped without mujoco[sysid]."""
    bs = bound_sysid
    q0, qd0, u = bound.proxy_hold("arm", SHAPED, 0.5)
    y = bs.measured("arm", SHAPED, q0, qd0, u, 3e-5, np.random.default_rng(0))
    ours = bs.rigid_bound(SHAPED, q0, qd0, u, 3e-5)
    est, theirs = bs.sysid_rigid(SHAPED, q0, qd0, u, y, 3e-5)
    assert np.all(np.abs(ours / theirs - 1) < 0.25), (ours, theirs)
    truth = bs.report_of(SHAPED)
    one = np.where(np.isin(np.arange(6), [1, 2]), 1.0, truth) * ours  # one bound std [model units, m]
    assert np.all(np.abs(bs.report_of(est) - truth) < 4 * one), (est, truth, one)
    mine = bs.report_of(physical_of(bs.output_error_estimate("arm", q0, qd0, u, y, 3e-5, rigid=True)))
    assert np.all(np.abs(mine - bs.report_of(est)) < 2 * one), (mine, est, one)
