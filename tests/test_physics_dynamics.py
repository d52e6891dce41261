"""The compiled per-sample dynamics against the numpy reference (twolink, itself checked
against mj_inverse), and the Slotine-Li properties of the regressor."""
import numpy as np
import pytest

from manip.physics import twolink
from manip.physics.dynamics import bare_torque_np, body_of, payload_regressor_np
from manip.physics.feedforward import packaged_arm as _arm


@pytest.fixture(scope="module")
def arm():
    return _arm()


def _states(n, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-3, 3, (n, 2)), rng.normal(0, 2, (n, 2)), rng.normal(0, 5, (n, 2)), rng.normal(0, 2, (n, 2))


def test_regressor_at_the_measured_state_is_psi_and_bare_torque_is_tau_idm(arm):
    body = body_of("arm", arm)
    for q, v, a, _ in zip(*_states(50)):
        np.testing.assert_allclose(payload_regressor_np(body, q, v, v, a), twolink.psi(q, v, a, arm.l1, arm.l2),
                                   rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(bare_torque_np(body, q, v, v, a), twolink.arm_inverse_dynamics(q, v, a, arm),
                                   rtol=1e-12, atol=1e-12)


def test_slotine_li_regressor_terms(arm):
    """Y_M = J^T (J ar + J'(q, v) vr) with J' by finite differences along v; Y_B, Y_K as eqn 10
    at vr; and Y at (vr, ar) is not Psi at (vr, ar): J' uses the measured velocity."""
    body = body_of("arm", arm)
    eps = 1e-6
    for q, v, a, vr in zip(*_states(20, 1)):
        J = twolink.jacobian(q, arm.l1, arm.l2)
        dJ = (twolink.jacobian(q + eps * v, arm.l1, arm.l2) - twolink.jacobian(q - eps * v, arm.l1, arm.l2)) / (2 * eps)
        Y = payload_regressor_np(body, q, v, vr, a)
        np.testing.assert_allclose(Y[0], J.T @ (J @ a + dJ @ vr), rtol=1e-7, atol=1e-7)
        np.testing.assert_allclose(Y[1], J[0] * (J[0] @ vr), rtol=1e-12)
        np.testing.assert_allclose(Y[2], J[0] * twolink.tip_position(q, arm.l1, arm.l2)[0], rtol=1e-12)
        assert np.abs(Y[0] - twolink.psi(q, vr, a, arm.l1, arm.l2)[0]).max() > 1e-3


def test_inertia_and_coriolis_of_arm_and_payload_make_dH_minus_2C_skew_symmetric(arm):
    """With H x = torque(q, v, 0, x) and C x = torque(q, v, x, 0) for the bare arm plus a point
    mass M at the tip, x^T (dH/dt - 2 C) x = 0 (the property Slotine and Li's proof needs)."""
    body = body_of("arm", arm)
    M = 3.7

    def total(q, v, vr, ar):
        return bare_torque_np(body, q, v, vr, ar) + M * payload_regressor_np(body, q, v, vr, ar)[0]

    eye = np.eye(2)
    rng = np.random.default_rng(2)
    for q, v, _, x in zip(*_states(20, 3)):
        H = lambda qq: np.stack([total(qq, v, np.zeros(2), e) for e in eye], 1)  # noqa: E731
        C = np.stack([total(q, v, e, np.zeros(2)) for e in eye], 1)
        dH = (H(q + 1e-6 * v) - H(q - 1e-6 * v)) / 2e-6
        N = dH - 2 * C
        np.testing.assert_allclose(N, -N.T, atol=1e-7)
        x = rng.normal(size=2)
        assert abs(x @ N @ x) < 1e-7
        np.testing.assert_allclose(H(q), H(q).T, atol=1e-12)
        assert np.all(np.linalg.eigvalsh(H(q)) > 0)


def test_cart_regressor():
    body = body_of("cart")
    np.testing.assert_array_equal(payload_regressor_np(body, [0.3], [1.0], [2.0], [5.0]), [[5.0], [2.0], [0.3]])
    np.testing.assert_array_equal(bare_torque_np(body, [0.3], [1.0], [2.0], [5.0]), [0.0])
