"""Section 6.4's single network: its compiled FEL update against autograd, its size, its folders."""
import numpy as np
import pytest
import torch

from manip.physics.stepping import PlantIO
from manip.scheme1 import fel, monolithic
from manip.scheme1.config import EXPERIMENTS, READINGS
from manip.scheme1.networks import GatingNetwork

SCALE = np.array([4.0, 1.3, 1.0, 20.0])


@pytest.mark.parametrize("reading", ["total", "feedforward", "exact"])
def test_update_equals_autograd_of_the_normalised_square_error(reading):
    rng = np.random.default_rng(1)
    n, T, H, j = 3, 4, 6, 1
    net = GatingNetwork(n, 16 + 3, H, 1).init_([np.random.default_rng(i) for i in range(n)])
    xd, u_exact = rng.normal(0, 2, (n, T, 3)), rng.normal(0, 5, (n, T))
    qpos, qvel, qacc = rng.normal(0, 1, (n, 1)), rng.normal(0, 1, (n, 1)), rng.normal(0, 3, (n, 1))
    soma, last = rng.normal(0, 3, (n, 4, 4)), rng.normal(0, 2, (n, 3))
    kp, kd, eta = 100.0, 20.0, 0.05
    settings = fel.Settings(kp=kp, kd=kd, sigma=0.8, eta_gate=eta, eta_expert=0.0, scale=SCALE, u_scale=SCALE[3],
                            learn=True, reading=READINGS[reading], gate_input=fel.GATE_SOMATIC, bias=False)
    # reference: the same forward in torch, the update by autograd
    pushed = np.concatenate([np.column_stack([qacc[:, 0], last[:, 1], last[:, 0], last[:, 2]])[:, None],
                             soma[:, :-1]], 1)
    x = torch.from_numpy(np.hstack([(pushed / SCALE).reshape(n, 16), xd[:, j] / SCALE[:3]]))
    ref = GatingNetwork(n, 19, H, 1)
    ref.load_state_dict(net.state_dict())
    u_ff = SCALE[3] * ref.scores(x)[:, 0]
    u_fb = torch.from_numpy(kp * (xd[:, j, 2] - qpos[:, 0]) + kd * (xd[:, j, 1] - qvel[:, 0]))
    target = {"total": u_ff + 2 * u_fb, "feedforward": u_ff + u_fb, "exact": torch.from_numpy(u_exact[:, j])}[reading]
    (0.5 * ((target.detach() - u_ff) / SCALE[3]) ** 2).sum().backward()
    ctrl, trace, status = np.zeros((n, 1)), np.zeros((n, T, 5)), np.tile([1, 0, 0], (n, 1))
    before = {k: v.clone() for k, v in net.state_dict().items()}
    w = fel.weights_of(net)
    monolithic.mono_step(j, 1, fel.Epoch(xd, u_exact, np.zeros((n, 16))), PlantIO(qpos, qvel, qacc, ctrl),
                         fel.Memory(soma, last), w, settings, status, trace)
    np.testing.assert_allclose(ctrl[:, 0], (u_ff + u_fb).detach().numpy(), rtol=1e-13)
    np.testing.assert_array_equal(soma, pushed)
    for name, p in ref.named_parameters():
        d_mine = (net.state_dict()[name] - before[name]).numpy()
        d_ref = -eta * p.grad.numpy()
        assert np.abs(d_ref).max() > 0, name
        np.testing.assert_allclose(d_mine, d_ref, rtol=1e-9, atol=1e-12 * np.abs(d_ref).max(), err_msg=name)


def test_the_single_network_has_the_modular_networks_weight_count():
    for mono, n_in, hidden in (("monolithic-somatic", 16, 30), ("monolithic-both", 32, 50)):
        modular = n_in * hidden + hidden + 3 * hidden + 3 + 9  # gate, then three experts of three weights
        cfg = EXPERIMENTS[mono]
        assert abs(monolithic.weight_count(cfg.n_inputs, cfg.hidden) - modular) <= cfg.n_inputs / 2 + 1
