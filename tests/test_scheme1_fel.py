"""Scheme 1: the compiled closed-form step against autograd of eqn 2, and its closed loop."""
import dataclasses

import mujoco
import numpy as np
import pytest
import torch

from manip.physics.plant import Plant
from manip.physics.stepping import PlantIO
from manip.runs import folders
from manip.scheme1 import fel
from manip.scheme1.config import GATE_INPUTS, READINGS, GatingConfig
from manip.scheme1.loop import Scheme1, exact_command
from manip.scheme1.networks import GatingNetwork, LinearExperts

SCALE = np.array([4.0, 1.3, 1.0, 20.0])


def _kernel_inputs(n, gate_input, rng):
    n_in = 32 if gate_input == "both" else 16
    gate = GatingNetwork(n, n_in, 7, 3).init_([np.random.default_rng(i) for i in range(n)])
    experts = LinearExperts(n, 3, bias=True).init_([np.random.default_rng(10 + i) for i in range(n)], 1.0)
    with torch.no_grad():
        experts.c[:] = torch.from_numpy(rng.normal(0, 1, (n, 3)))
    T = 5
    return dict(gate=gate, experts=experts, xd=rng.normal(0, 2, (n, T, 3)), qpos=rng.normal(0, 1, (n, 1)),
                qvel=rng.normal(0, 1, (n, 1)), qacc=rng.normal(0, 3, (n, 1)), ctrl=np.zeros((n, 1)),
                soma=rng.normal(0, 3, (n, 4, 4)), last=rng.normal(0, 2, (n, 3)),
                retina=(rng.random((n, 16)) < 0.5).astype(float), status=np.tile([1, 0, 0], (n, 1)),
                trace=np.zeros((n, T, 7)), u_exact=rng.normal(0, 5, (n, T)))


def _call(inp, settings, j=2):
    w = fel.weights_of(inp["gate"], inp["experts"])
    fel.fel_step(j, 1, fel.Epoch(inp["xd"], inp["u_exact"], inp["retina"]),
                 PlantIO(inp["qpos"], inp["qvel"], inp["qacc"], inp["ctrl"]), fel.Memory(inp["soma"], inp["last"]), w,
                 settings, inp["status"], inp["trace"])


@pytest.mark.parametrize("gate_input", ["somatic", "visual", "both"])
@pytest.mark.parametrize("reading", ["total", "feedforward", "exact"])
@pytest.mark.parametrize("bias", [False, True])
def test_closed_form_update_equals_autograd_of_eqn2(gate_input, reading, bias):
    rng = np.random.default_rng(0)
    inp = _kernel_inputs(3, gate_input, rng)
    inp["experts"].c.requires_grad_(bias)
    kp, kd, sigma, eta_g, eta_e = 100.0, 20.0, 0.8, 1e-2, 1e-3
    settings = fel.Settings(kp=kp, kd=kd, sigma=sigma, eta_gate=eta_g, eta_expert=eta_e, scale=SCALE,
                            u_scale=SCALE[3], learn=True, reading=READINGS[reading],
                            gate_input=GATE_INPUTS[gate_input], bias=bias)
    # reference inputs, built the way the kernel is documented to build them
    soma = inp["soma"].copy()
    soma[:, 1:] = inp["soma"][:, :-1]
    soma[:, 0] = np.column_stack([inp["qacc"][:, 0], inp["last"][:, 1], inp["last"][:, 0], inp["last"][:, 2]])
    x = {"somatic": (soma / SCALE).reshape(3, 16), "visual": inp["retina"],
         "both": np.hstack([(soma / SCALE).reshape(3, 16), inp["retina"]])}[gate_input]
    z = inp["xd"][:, 2]
    ref_gate, ref_exp = GatingNetwork(3, x.shape[1], 7, 3), LinearExperts(3, 3, bias=bias)
    ref_gate.load_state_dict(inp["gate"].state_dict())
    ref_exp.load_state_dict(inp["experts"].state_dict())
    xt, zt = torch.from_numpy(x), torch.from_numpy(z)
    with torch.no_grad():
        g = ref_gate(xt)
        u_ff = fel.mixture_output(g, ref_exp(zt))
        u_fb = torch.from_numpy(kp * (z[:, 2] - inp["qpos"][:, 0]) + kd * (z[:, 1] - inp["qvel"][:, 0]))
        target = fel.quasi_target(u_ff + u_fb, u_ff, u_fb, READINGS[reading]) if reading != "exact" else \
            torch.from_numpy(inp["u_exact"][:, 2])
    before = {**{k: v.clone() for k, v in ref_gate.state_dict().items()},
              **{k: v.clone() for k, v in ref_exp.state_dict().items()}}
    fel.reference_step(ref_gate, ref_exp, xt, zt, target, sigma, eta_g, eta_e)

    _call(inp, settings)
    np.testing.assert_allclose(inp["ctrl"][:, 0], (u_ff + u_fb).numpy(), rtol=1e-13)
    np.testing.assert_allclose(inp["trace"][:, 2, 4:].sum(1), 1.0, rtol=1e-14)  # gate outputs sum to 1
    np.testing.assert_array_equal(inp["soma"], soma)
    # the updates (not only the weights) agree: closed form of eqn 5 == autograd of eqn 2
    for name, mine, ref in [(k, v, ref_gate.state_dict()[k]) for k, v in inp["gate"].state_dict().items()] + \
                           [(k, v, ref_exp.state_dict()[k]) for k, v in inp["experts"].state_dict().items()]:
        d_mine, d_ref = (mine - before[name]).numpy(), (ref - before[name]).numpy()
        if name == "c" and not bias:
            assert not d_mine.any() and not d_ref.any()
            continue
        assert np.abs(d_ref).max() > 0, name
        np.testing.assert_allclose(d_mine, d_ref, rtol=1e-9, atol=1e-12 * np.abs(d_ref).max(), err_msg=name)


def test_exact_command_is_the_inverse_dynamics_of_the_held_object():

    rng = np.random.default_rng(3)
    params = np.array([[1.0, 2.0, 8.0], [5.0, 7.0, 4.0], [9.3, 0.4, 2.2]])
    xd = rng.normal(0, 2, (3, 6, 3))
    plant = Plant("cart", 3)
    plant.set_payloads(params)
    for t in range(6):
        u = plant.inverse_dynamics(xd[:, t, 2:3], xd[:, t, 1:2], xd[:, t, 0:1])[:, 0]
        np.testing.assert_allclose(exact_command(xd, params)[:, t], u, rtol=1e-12, atol=1e-12)


def test_posterior_and_likelihood_functions_are_consistent():
    g = torch.tensor([[0.2, 0.5, 0.3]], dtype=torch.float64)
    ui = torch.tensor([[1.0, 2.0, -1.0]], dtype=torch.float64)
    t = torch.tensor([1.5], dtype=torch.float64)
    lik = g * torch.exp(-(t[:, None] - ui) ** 2 / (2 * 0.7**2))
    np.testing.assert_allclose(fel.log_likelihood(g, ui, t, 0.7), torch.log(lik.sum(-1)))
    np.testing.assert_allclose(fel.posterior(g, ui, t, 0.7), lik / lik.sum(-1, keepdim=True))


def _small_cfg(**kw):
    return dataclasses.replace(GatingConfig(), sim_seconds=4, test_seconds=2, **kw).resolved()


def test_somatic_buffer_is_causal_and_u_is_uff_plus_ufb():
    """At sample t the gate sees only completed samples t-1..t-4, each (x'', x', x, u)."""
    cfg = _small_cfg(seeds=2)
    sim = Scheme1(cfg, folders.seed_sequences(0, 2)[0], threads=1)
    plant = sim.plants[0]
    plant.set_payloads([[5.0, 7.0, 4.0], [1.0, 2.0, 8.0]])
    xd = sim.traj.sample(sim.T)[:, :, 0, :]
    plant.reset(qpos=xd[:, 0, 2:3], qvel=xd[:, 0, 1:2])
    history = []
    for j in range(12):
        before = (plant.qpos[:, 0].copy(), plant.qvel[:, 0].copy())
        fel.fel_step(j, j, fel.Epoch(xd, np.zeros(xd.shape[:2]), sim.retina),
                     PlantIO(plant.qpos, plant.qvel, plant.qacc, plant.ctrl), sim.mem, sim.weights, sim.settings,
                     sim.status, sim.trace)
        expected = history[::-1][:4]
        for r, sample in enumerate(expected):
            np.testing.assert_array_equal(sim.mem.soma[:, r], sample)
        u = plant.ctrl[:, 0].copy()
        np.testing.assert_allclose(u, sim.trace[:, j, 0] + sim.trace[:, j, 1], rtol=1e-15)
        mujoco.mj_step(plant.model, plant.data)
        history.append(np.column_stack([plant.qacc[:, 0], before[1], before[0], u]))
        # every completed sample satisfies the cart's equation M x'' + B x' + K x = u
        M, B, K = plant.payloads().T
        np.testing.assert_allclose(M * plant.qacc[:, 0] + B * before[1] + K * before[0], u, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("gate_input", ["somatic", "both"])
def test_batched_equals_unbatched_seed_by_seed(gate_input):
    cfg = _small_cfg(seeds=3, gate_input=gate_input, hidden=9)
    seqs, _ = folders.seed_sequences(5, 3)
    batch = Scheme1(cfg, seqs)
    alone = [Scheme1(cfg, folders.seed_sequences(5, 3)[0][i : i + 1]) for i in range(3)]
    for e in range(3):
        ob, xb = batch.run_epoch(cfg.objects, learn=True)
        for i, s in enumerate(alone):
            oa, xa = s.run_epoch(cfg.objects, learn=True)
            assert oa[0] == ob[i]
            np.testing.assert_array_equal(xa[0], xb[i])
            np.testing.assert_array_equal(s.trace[0], batch.trace[i])
    for i, s in enumerate(alone):
        for k, v in s.gate.state_dict().items():
            np.testing.assert_array_equal(v[0].numpy(), batch.gate.state_dict()[k][i].numpy())
        np.testing.assert_array_equal(s.experts.W[0].detach().numpy(), batch.experts.W[i].detach().numpy())


def test_a_diverging_seed_is_marked_and_the_others_go_on_untouched():
    cfg = _small_cfg(seeds=2)
    both, single = Scheme1(cfg, folders.seed_sequences(1, 2)[0]), Scheme1(cfg, folders.seed_sequences(1, 1)[0])
    with torch.no_grad():
        both.experts.W[1] = 1e9  # seed 1's command explodes at once
    for _ in range(2):
        both.run_epoch(cfg.objects, learn=True)
        single.run_epoch(cfg.objects, learn=True)
    assert both.status[1, 0] == 0 and both.status[1, 2] == 2 and both.status[1, 1] == 0
    assert both.status[0, 0] == 1
    np.testing.assert_array_equal(both.trace[0], single.trace[0])
    np.testing.assert_array_equal(both.experts.W[0].detach().numpy(), single.experts.W[0].detach().numpy())
    assert all(p.warnings() == {} for p in both.plants)


def test_learning_frozen_in_test_phase():
    cfg = _small_cfg(seeds=1)
    sim = Scheme1(cfg, folders.seed_sequences(0, 1)[0])
    w = sim.experts.W.detach().numpy().copy()
    g = sim.gate.W1.detach().numpy().copy()
    sim.run_epoch(cfg.objects, learn=False)
    np.testing.assert_array_equal(sim.experts.W.detach().numpy(), w)
    np.testing.assert_array_equal(sim.gate.W1.detach().numpy(), g)
    sim.run_epoch(cfg.objects, learn=True)
    assert not np.array_equal(sim.experts.W.detach().numpy(), w)


def test_compiled_epoch_and_threads_equal_the_plain_loop_bit_for_bit():
    cfg = _small_cfg(seeds=3, gate_input="both", hidden=8)
    runs_ = [Scheme1(cfg, folders.seed_sequences(2, 3)[0], threads=t, compiled=c)
             for t, c in ((1, False), (1, True), (2, True))]
    assert len(runs_[2].plants) == 2 and runs_[1].step_fn is not None
    for e in range(3):
        for sim in runs_:
            sim.run_epoch(cfg.objects, learn=True)
        for sim in runs_[1:]:
            np.testing.assert_array_equal(sim.trace, runs_[0].trace)
    for sim in runs_[1:]:
        for a, b in zip(sim.weights, runs_[0].weights):
            np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(sim.mem.soma, runs_[0].mem.soma)
