"""The Cramer-Rao bound (manip.estimators.bound) against what can be computed without it: the cart's
sensitivities from its own linear recursion, and the bound's behaviour that could fail."""
import numpy as np
import pytest

from manip.errors import InputError
from manip.estimators import bound

DT = 0.002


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


def test_bound_matches_mujoco_sysid():
    """mujoco.sysid's intervals (output-error least squares, the same unknowns and data, its
    half-width as a std with the noise std given) agree with the bound within 25 % (measured: 0.1 %),
    its estimate lies within four bound stds of the truth and the output-error rung's within two
    bound stds of sysid's; one 0.3 s hold per model
    (scripts/bound_sysid.py runs three each and prints the wall times). Skipped without the
    mujoco[sysid] extra."""
    pytest.importorskip("scipy")
    pytest.importorskip("absl")
    import importlib.util
    from pathlib import Path
    path = Path(__file__).resolve().parents[1] / "scripts" / "bound_sysid.py"
    spec = importlib.util.spec_from_file_location("bound_sysid", path)
    bs = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bs)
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
