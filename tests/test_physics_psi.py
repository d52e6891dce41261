"""Psi (eqns 11-17): verified form against MuJoCo and against an independent Lagrangian derivation."""
import numpy as np
import pytest
import torch

from manip.physics import twolink as P
from manip.physics.plant import Plant

L1, L2 = 0.30, 0.35


def _states(n, seed):
    rng = np.random.default_rng(seed)
    return rng.uniform(-np.pi, np.pi, (n, 2)), rng.uniform(-4, 4, (n, 2)), rng.uniform(-15, 15, (n, 2))


def _lagrangian_payload_torque(q, qd, qdd, M, B, K):
    """tau = d/dt dL/dqd - dL/dq + dR/dqd for a point mass M at the tip, a spring K and a damper B
    along Cartesian x anchored at x = 0: L = M |x'|^2 / 2 - K x_x^2 / 2, R = B x_x'^2 / 2.
    Derived with torch autograd from the tip position alone, independent of manip.psi."""
    def tip(th):
        return torch.stack([L1 * torch.cos(th[0]) + L2 * torch.cos(th[0] + th[1]),
                            L1 * torch.sin(th[0]) + L2 * torch.sin(th[0] + th[1])])

    def lagrangian(th, w):
        v = torch.autograd.functional.jvp(tip, th, w, create_graph=True)[1]
        return 0.5 * M * (v @ v) - 0.5 * K * tip(th)[0] ** 2

    def rayleigh(th, w):
        v = torch.autograd.functional.jvp(tip, th, w, create_graph=True)[1]
        return 0.5 * B * v[0] ** 2

    th, w, acc = (torch.tensor(a, dtype=torch.float64) for a in (q, qd, qdd))
    H = torch.autograd.functional.hessian(lagrangian, (th, w))
    dL_dq = torch.autograd.functional.jacobian(lagrangian, (th, w))[0]
    dR_dw = torch.autograd.functional.jacobian(rayleigh, (th, w))[1]
    # d/dt dL/dw = d2L/dw2 acc + d2L/dw dq w
    return (H[1][1] @ acc + H[1][0] @ w - dL_dq + dR_dw).numpy()


def test_psi_matches_independent_lagrangian_derivation():
    q, qd, qdd = _states(25, 3)
    ps = P.psi(q, qd, qdd, L1, L2)
    assert ps.shape == (25, 3, 2)
    for k in range(25):
        for j, (M, B, K) in enumerate([(1, 0, 0), (0, 1, 0), (0, 0, 1)]):
            ref = _lagrangian_payload_torque(q[k], qd[k], qdd[k], M, B, K)
            np.testing.assert_allclose(ps[k, j], ref, rtol=1e-10, atol=1e-12)


def test_psi_equals_eqn10_cartesian_form_and_mj_inverse():
    n = 50
    q, qd, qdd = _states(n, 4)
    rng = np.random.default_rng(5)
    p = np.column_stack([rng.uniform(0.1, 10, n), rng.uniform(0, 10, n), rng.uniform(0, 10, n)])
    arm = Plant("arm", n)
    geo = P.arm_params(arm.model)
    assert (geo.l1, geo.l2) == (L1, L2)
    arm.set_payloads(p)
    loaded = arm.inverse_dynamics(q, qd, qdd)
    arm.remove_payloads()
    bare = arm.inverse_dynamics(q, qd, qdd)
    tau_psi = P.payload_torque(P.psi(q, qd, qdd, L1, L2), *p.T)
    np.testing.assert_allclose(tau_psi, loaded - bare, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(P.payload_torque_cartesian(q, qd, qdd, *p.T, L1, L2), tau_psi, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(P.arm_inverse_dynamics(q, qd, qdd, geo), bare, rtol=1e-10, atol=1e-12)


def test_psi_broadcasts_over_leading_axes():
    q, qd, qdd = (a.reshape(2, 3, 2) for a in _states(6, 6))
    np.testing.assert_array_equal(P.psi(q, qd, qdd, L1, L2).reshape(6, 3, 2),
                                  P.psi(q.reshape(6, 2), qd.reshape(6, 2), qdd.reshape(6, 2), L1, L2))


@pytest.mark.parametrize("j,i,wrong", [(0, 0, False), (1, 0, False), (2, 0, True),
                                       (0, 1, True), (1, 1, True), (2, 1, True)])
def test_printed_equations_differ_exactly_where_errata_say(j, i, wrong):
    q, qd, qdd = _states(200, 7)
    diff = np.abs(P.psi_printed(q, qd, qdd, L1, L2) - P.psi(q, qd, qdd, L1, L2))[:, j, i].max()
    assert (diff > 1e-3) == wrong, f"psi{j + 1}{i + 1}: max diff {diff}"
