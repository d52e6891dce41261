"""Scheme 2: each compiled estimator against its reference (autograd, a direct least-squares
solve, the adaptive law's formula), sensor noise only in the measurements, batched against
unbatched, resume, and tiny run folders through the CLI."""
import dataclasses
import json

import mujoco
import numpy as np
import pytest
import torch

from manip import jit
from manip.estimators import evidence
from manip.kernels.state import Epoch
from manip.kernels.step import est_step
from manip.physics import twolink
from manip.physics.dynamics import payload_regressor_np
from manip.physics.feedforward import known_and_psi, psi_features
from manip.physics.measure import COMMAND, MEAS_Q, MEAS_V
from manip.physics.plant import Plant
from manip.runs import folders
from manip.scheme2.config import EXPERIMENTS, psi_rms
from manip.scheme2.loop import Scheme2, reference_update
from manip.scheme2.networks import HistoryNetwork

ARM_TRUTH = np.array([[3.0, 2.0, 5.0], [6.0, 1.0, 2.0]])


def _cfg(name, **kw):
    return dataclasses.replace(EXPERIMENTS[name], **kw).resolved()


def _sim(cfg, n=2, **kw):
    return Scheme2(cfg, folders.seed_sequences(0, n)[0], threads=1, **kw)


def _epoch(sim, xd, payloads, noise=None):
    cfg = sim.cfg
    tau_known, psi = known_and_psi(cfg.model, xd, sim.known, cfg.est_index, sim.arm)
    feat = psi_features(xd, sim.consts.scale,
                        sim.consts.center) if cfg.psi == "learned" else np.zeros(xd.shape[:2] + (1,))
    return Epoch(xd, psi, tau_known, feat, np.zeros(xd.shape) if noise is None else noise,
                 np.ascontiguousarray(payloads[:, cfg.est_index]), np.zeros(xd.shape[:3] + (4,)),
                 np.zeros(xd.shape[:2], dtype=np.int64))


def _step(sim, ep, j, k, k_reset=0):
    jit.call(est_step, j, k, k_reset, sim.step_args(ep, slice(0, sim.n), sim.plants[0]))


def _perturbed(name, estimator="network", **kw):
    """A sim at a random state, buffers and weights, about to take sample j = 1 (k = 1)."""
    cfg = _cfg(name, seeds=2, hidden=6, psi_hidden=5, eta_est=1e-2, eta_psi=1e-2, estimator=estimator, **kw)
    sim = _sim(cfg, compiled=False)
    rng = np.random.default_rng(1)
    xd = sim.traj.sample(3)
    nd = cfg.ndof
    payloads = ARM_TRUTH if cfg.estimate == "MBK" else np.array([[3.0, 0, 0], [6.0, 0, 0]])
    plant = sim.plants[0]
    plant.set_payloads(payloads)
    plant.reset(xd[:, 0, :, 2] + rng.normal(0, 0.05, (2, nd)), xd[:, 0, :, 1])
    sim.mem.soma[:] = rng.normal(0, 2, sim.mem.soma.shape)
    sim.mem.est[:] = rng.uniform(1, 5, sim.mem.est.shape)
    for f in (MEAS_Q, MEAS_V, COMMAND):  # step 0's reading and command, the sample that completes at k = 1
        sim.mem.ring[:, 0, :, f] = rng.normal(0, 1, (2, nd))
    with torch.no_grad():  # move away from the initial weights so every term matters
        for p in (p for module in (sim.est, sim.experts) if module is not None for p in module.parameters()):
            p += torch.from_numpy(rng.normal(0, 0.3, p.shape))
    return cfg, sim, xd, payloads, rng


def _network_input(sim, cfg):
    """The network's input at sample k = 1, built independently of the kernel: step 0's sample
    goes to slot 0 of the ring, then the slots of steps 0, -stride, -2 stride, -3 stride are read."""
    plant = sim.plants[0]
    r = sim.mem.ring[:, 0]
    new = np.stack([plant.qacc, r[..., MEAS_V], r[..., MEAS_Q], r[..., COMMAND]], -1)
    ring = sim.mem.soma.copy()
    ring[:, 0] = new
    L = ring.shape[1]
    x = ring[:, [(-r * cfg.somatic_stride) % L for r in range(4)]]
    x[:, :, :, 2] -= sim.consts.center
    x = x / sim.consts.scale
    if cfg.normalize_samples:  # each sample (x'', x', x, u of every dof) to unit length
        x = x / np.linalg.norm(x, axis=(2, 3), keepdims=True)
    return torch.from_numpy(x.reshape(2, -1))


def _weights(sim):
    experts = sim.experts.state_dict() if sim.experts else {}  # built only for learned Psi
    return {**{k: v.clone() for k, v in sim.est.state_dict().items() if k != "top"},
            **{"x" + k: v.clone() for k, v in experts.items()}}


@pytest.mark.parametrize("name", ["estimation-cart", "estimation-arm", "estimation-arm-learned"])
@pytest.mark.parametrize("hold,normalize,stride", [(0.0, False, 1), (0.5, True, 3)])
@pytest.mark.parametrize("error_signal", ["feedback", "exact"])
def test_network_update_equals_autograd(name, hold, normalize, stride, error_signal):
    """FEL from u_fb, or (Section 6.2) from the exact command error: MuJoCo's inverse dynamics of
    the desired state for the held payload, minus u_ff."""
    cfg, sim, xd, payloads, rng = _perturbed(name, hold=hold, normalize_samples=normalize, somatic_stride=stride,
                                             error_signal=error_signal)
    ep = _epoch(sim, xd, payloads)
    j, plant = 1, sim.plants[0]
    x = _network_input(sim, cfg)
    err = torch.from_numpy(sim.consts.kp * (xd[:, j, :, 2] - plant.qpos)
                           + sim.consts.kd * (xd[:, j, :, 1] - plant.qvel))
    held = (torch.from_numpy(sim.mem.est.copy()), torch.from_numpy(sim.consts.hold2)) if hold else ()
    learned = cfg.psi == "learned"
    ref_est = type(sim.est)(2, x.shape[1], cfg.hidden, sim.consts.top.tolist())
    ref_est.load_state_dict(sim.est.state_dict())
    ref_exp = None
    if learned:
        ref_exp = type(sim.experts)(2, len(cfg.estimate), sim.experts.A1.shape[3], sim.experts.A1.shape[2], cfg.ndof)
        ref_exp.load_state_dict(sim.experts.state_dict())
    before = _weights(sim)
    _step(sim, ep, j, 1)
    if error_signal == "exact":
        u_exact = plant.inverse_dynamics(xd[:, j, :, 2], xd[:, j, :, 1], xd[:, j, :, 0])
        err = torch.from_numpy(u_exact - sim.trace[:, j, :cfg.ndof])
    reference_update(ref_est, ref_exp, x,
                     torch.from_numpy(ep.feat[:, j]) if learned else torch.from_numpy(ep.psi[:, j]),
                     torch.from_numpy(ep.tau_known[:, j]), err, cfg.eta_est, cfg.eta_psi, *held)
    mine = _weights(sim)
    ref = {**ref_est.state_dict(), **({"x" + k: v for k, v in ref_exp.state_dict().items()} if ref_exp else {})}
    for k in before:
        d_mine, d_ref = (mine[k] - before[k]).numpy(), (ref[k] - before[k]).numpy()
        assert np.abs(d_ref).max() > 0, k
        np.testing.assert_allclose(d_mine, d_ref, rtol=1e-9, atol=1e-12 * np.abs(d_ref).max(), err_msg=k)


def test_supervised_update_is_descent_on_the_scaled_parameter_error():
    cfg, sim, xd, payloads, rng = _perturbed("estimation-arm", "supervised")
    ep = _epoch(sim, xd, payloads)
    x = _network_input(sim, cfg)
    ref = type(sim.est)(2, x.shape[1], cfg.hidden, sim.consts.top.tolist())
    ref.load_state_dict(sim.est.state_dict())
    loss = 0.5 * (((ref(x) - torch.from_numpy(payloads)) / torch.from_numpy(sim.consts.pscale)) ** 2).sum()
    grads = torch.autograd.grad(loss, [ref.V1, ref.c1, ref.V2, ref.c2])
    before = _weights(sim)
    _step(sim, ep, 1, 1)
    after = _weights(sim)
    for k, g in zip(("V1", "c1", "V2", "c2"), grads):
        np.testing.assert_allclose((after[k] - before[k]).numpy(), -cfg.eta_est * g.numpy(), rtol=1e-9,
                                   atol=1e-12 * g.abs().max().item())


def _history_state(sim, cfg, rng):
    """Random history weights and block statistics (P = 3) whose least-squares answer lies
    inside the bounds, so that no estimate is clipped."""
    n, P = sim.mem.blocks.shape[1], 3
    sim.ev.theta[:] = rng.normal(0, 1, sim.ev.theta.shape)
    sim.ev.log_prec[:] = rng.normal(0, 1, sim.ev.log_prec.shape)
    phi = rng.normal(0, 1, (2, n, 6, P, 2))  # six samples of nd = 2 per block
    y = np.einsum("nbspd,p->nbsd", phi, sim.consts.prior) + rng.normal(0, 0.1, (2, n, 6, 2))
    sim.mem.blocks[:, :, :P * P] = np.einsum("nbspd,nbsqd->nbpq", phi, phi).reshape(2, n, P * P)
    sim.mem.blocks[:, :, P * P:P * P + P] = np.einsum("nbspd,nbsd->nbp", phi, y)
    sim.mem.blocks[:, :, -1] = (y**2).sum((2, 3))


def _history_ref(sim, cfg, slots):
    """torch's HistoryNetwork on the blocks in ``slots`` (newest first), and its S, c, yy."""
    P = 3
    ref = HistoryNetwork(2, cfg.history_blocks, P, sim.consts.prior)
    ref.load_state_dict(sim.history.state_dict())
    blocks = torch.from_numpy(sim.mem.blocks)
    S, c = blocks[:, :, :P * P].reshape(2, -1, P, P), blocks[:, :, P * P:P * P + P]
    return ref, S, c, blocks[:, :, -1], ref(S[:, slots], c[:, slots])


def test_history_forward_and_feedback_error_gradient_equal_autograd():
    """The compiled history network's estimate (the solve over the blocks by age) against torch's
    HistoryNetwork, and the gradient it accumulates from feedback-error-learning on one sample
    against autograd of u_fb . d u_ff / d (theta, log_prec)."""
    cfg, sim, xd, payloads, rng = _perturbed("estimation-arm", "history")
    B, G = cfg.history_blocks, cfg.history_horizon
    n = B + G + 1
    _history_state(sim, cfg, rng)
    count = 5 * sim.consts.tap + 3  # block 5 is being filled; no block completes at this sample
    slots = [(5 - a) % n for a in range(1, B + 1)]  # ages 1 ... B
    ref, S, c, yy, pt = _history_ref(sim, cfg, slots)
    ep = _epoch(sim, xd, payloads)
    j = 1
    blocks0 = sim.mem.blocks.copy()
    _step(sim, ep, j, count)  # k_reset = 0: the step stores sample count - 1, into block 5
    np.testing.assert_array_equal(sim.mem.blocks[:, slots], blocks0[:, slots])
    est = sim.trace[:, j, 3 * cfg.ndof:]
    unit = sim.consts.unit
    np.testing.assert_allclose(est, np.clip(pt.detach().numpy() * unit, 0, sim.consts.top), rtol=1e-10)
    assert ((est > 0) & (est < sim.consts.top)).all()
    nd = cfg.ndof
    g = np.einsum("nd,npd->np", sim.trace[:, j, nd:2 * nd], ep.psi[:, j])  # u_fb . Psi_j(desired)
    grads = torch.autograd.grad((pt * torch.from_numpy(g * unit)).sum(), [ref.theta, ref.log_prec])
    want = torch.cat(grads, 1).numpy()
    np.testing.assert_allclose(sim.ev.grad, want, rtol=1e-8, atol=1e-12 * np.abs(want).max())
    np.testing.assert_array_equal(sim.history.theta.detach().numpy(), ref.theta.detach().numpy())  # no step yet


def test_history_prediction_gradient_and_step_equal_autograd():
    """At a sample that completes a block: the prediction-error gradient (the estimate from the
    blocks of ages G+1 ... G+B judged on ages 1 ... G, relative log loss) against autograd, and
    the normalised step that follows against its formula."""
    cfg, sim, xd, payloads, rng = _perturbed("estimation-arm", "history")
    B, G = cfg.history_blocks, cfg.history_horizon
    n, P = B + G + 1, 3
    _history_state(sim, cfg, rng)
    count = 40 * sim.consts.tap  # block 39 completes: ages 1 ... are the slots 39, 38, ... mod n
    ev, c = sim.ev, sim.consts
    grad, msq = np.zeros_like(ev.grad[0]), rng.uniform(0.5, 2.0, ev.msq[0].shape)
    sol = evidence.Solve(np.empty((P, P)), np.empty(P), np.empty((P, P)), np.empty(P), np.empty(P), np.empty(B),
                         np.arange(B))
    m = 1
    evidence.history_learn_prediction(sim.mem.blocks[m], ev.theta[m], ev.log_prec[m], count, c, sol, 1.0, grad)
    slot = lambda age: (40 - age) % n  # noqa: E731
    ref, S, cc, yy, pt = _history_ref(sim, cfg, [slot(a) for a in range(G + 1, G + B + 1)])
    assert ((pt * torch.from_numpy(c.unit) > 0) & (pt * torch.from_numpy(c.unit) < torch.from_numpy(c.top))).all()
    recent = [slot(a) for a in range(1, G + 1)]
    p = pt[m]
    sq = (torch.einsum("p,bpq,q->b", p, S[m, recent], p) - 2 * cc[m, recent] @ p + yy[m, recent]).sum()
    loss = 0.5 * torch.log(sq / yy[m, recent].sum() + evidence.FLOOR)
    want = -torch.cat([g[m] for g in torch.autograd.grad(loss, [ref.theta, ref.log_prec])]).numpy()
    np.testing.assert_allclose(grad, want, rtol=1e-8, atol=1e-12 * np.abs(want).max())
    theta, log_prec, msq0 = ev.theta[m].copy(), ev.log_prec[m].copy(), msq.copy()
    evidence.history_step(ev.theta[m], ev.log_prec[m], grad, msq, 0.01)
    msq_want = evidence.RMS_DECAY * msq0 + (1 - evidence.RMS_DECAY) * want**2
    np.testing.assert_allclose(msq, msq_want, rtol=1e-8)
    step = 0.01 * want / np.sqrt(msq_want)
    np.testing.assert_allclose(ev.theta[m] - theta, step[:B], rtol=1e-6, atol=1e-14)
    np.testing.assert_allclose(ev.log_prec[m] - log_prec, step[B:], rtol=1e-6, atol=1e-14)
    assert not grad.any()  # summed afresh over the next block


def _run_recorded(sim, ep, steps):
    """Drive the kernel step by step, keeping each completed measured sample (x'', x', x, u)."""
    plant = sim.plants[0]
    L = sim.mem.soma.shape[1]
    samples = []
    for j in range(steps):
        _step(sim, ep, j, j)
        if j > 0:
            samples.append(sim.mem.soma[:, (j - 1) % L].copy())
        mujoco.mj_step(plant.model, plant.data)
    return np.stack(samples, 1)  # (N, steps - 1, nd, 4)


def test_history_with_learned_psi_regresses_on_the_experts_at_the_measured_state():
    """The compiled features of the measured sample and the experts on them (store_sample)
    against torch's PsiExperts on psi_features of the same (x'', x', x)."""
    cfg, sim, xd, payloads, rng = _perturbed("estimation-arm-history-learned", "history")
    plant = sim.plants[0]
    r = sim.mem.ring[:, 0]
    measured = np.stack([plant.qacc, r[..., MEAS_V], r[..., MEAS_Q]], -1)[:, None]  # (N, 1, nd, 3)
    f = torch.from_numpy(psi_features(measured, sim.consts.scale, sim.consts.center))[:, 0]  # (N, F)
    with torch.no_grad():
        want = sim.experts(f).numpy()  # (N, P, nd), before the step's learning moves the experts
    assert np.abs(want).max() > 0
    _step(sim, _epoch(sim, xd, payloads), 1, 1)
    np.testing.assert_allclose(sim.mem.phi, want, rtol=1e-12, atol=1e-15)


def test_least_squares_equals_a_direct_solve_on_the_recorded_samples():
    cfg = _cfg("estimation-arm", seeds=2, estimator="least-squares", window=0.05, sensor_noise="realistic")
    sim = _sim(cfg, compiled=False)
    rng = np.random.default_rng(3)
    steps = 120
    xd = sim.traj.sample(steps)
    sim.set_payloads(ARM_TRUTH)
    sim.reset(xd[:, 0, :, 2], xd[:, 0, :, 1])
    noise = np.stack([rng.standard_normal((steps, 2, 3)) * np.array(sim.noise_std)[::-1] for _ in range(2)])
    ep = _epoch(sim, xd, ARM_TRUTH, noise)
    samples = _run_recorded(sim, ep, steps)
    R = cfg.window_samples(sim.dt)
    assert R == 26
    last = samples[:, -R:]  # the window the last step's estimate used
    a, v, q, u = (last[..., i] for i in range(4))
    psi = twolink.psi(q, v, a, sim.arm.l1, sim.arm.l2)  # (N, R, 3, 2)
    y = u - twolink.arm_inverse_dynamics(q, v, a, sim.arm)
    for m in range(2):
        A = psi[m].transpose(0, 2, 1).reshape(-1, 3)
        direct = np.linalg.lstsq(A, y[m].reshape(-1), rcond=None)[0]
        np.testing.assert_allclose(sim.trace[m, steps - 1, 6:], np.clip(direct, 0, sim.consts.top), rtol=1e-7)
        assert np.abs(direct - ARM_TRUTH[m]).max() > 1e-3  # the noise is there: not simply the truth


def test_least_squares_keeps_its_estimate_until_full_rank():
    cfg = _cfg("estimation-arm", seeds=2, estimator="least-squares")
    sim = _sim(cfg, compiled=False)
    xd = sim.traj.sample(4)
    sim.set_payloads(ARM_TRUTH)
    sim.reset(xd[:, 0, :, 2], xd[:, 0, :, 1])
    _run_recorded(sim, _epoch(sim, xd, ARM_TRUTH), 4)
    np.testing.assert_array_equal(sim.trace[:, :2, 6:], np.tile(sim.start, (2, 2, 1)))  # 0 and 1 samples: rank < 3
    np.testing.assert_allclose(sim.trace[:, 3, 6:], ARM_TRUTH, rtol=1e-8)  # 3 samples, 6 equations: exact


@pytest.mark.parametrize("estimator", ["adaptive", "composite"])
def test_adaptive_update_follows_its_formula(estimator):
    cfg, sim, xd, payloads, rng = _perturbed("estimation-arm", estimator, adapt_rate=50.0, composite_weight=0.7)
    ep = _epoch(sim, xd, payloads)
    j, plant, c = 1, sim.plants[0], sim.consts
    q, v = plant.qpos.copy(), plant.qvel.copy()
    a0 = sim.mem.est.copy()
    _step(sim, ep, j, 1)
    d = xd[:, j]
    e, ed = q - d[:, :, 2], v - d[:, :, 1]
    vr, ar, s = d[:, :, 1] - c.lam * e, d[:, :, 0] - c.lam * ed, ed + c.lam * e
    for m in range(2):
        Y = payload_regressor_np(c.body, q[m], v[m], vr[m], ar[m])
        g = c.kd_mean * Y @ s[m]
        if estimator == "composite":  # the newest sample's payload torque, predicted minus measured
            g += cfg.composite_weight * sim.mem.phi[m] @ (a0[m] @ sim.mem.phi[m] - sim.mem.y[m])
        gamma = cfg.adapt_rate / psi_rms(cfg, sim.spec, sim.known, sim.arm) ** 2  # Gamma_j = gamma K_d / E|Psi_j|^2
        expected = np.clip(a0[m] - sim.dt * gamma * g, 0, c.top)
        np.testing.assert_allclose(sim.mem.est[m], expected, rtol=1e-10)
        np.testing.assert_allclose(sim.trace[m, j, 6:], a0[m])  # the command used the estimate before the step
        u_ff = sim.trace[m, j, :2]
        tau0 = u_ff - Y.T @ a0[m]  # what remains is the bare arm's H q_r'' + C q_r'
        np.testing.assert_allclose(tau0, twolink.arm_inverse_dynamics(q[m], v[m], ar[m], sim.arm) -
                                   twolink.arm_inverse_dynamics(q[m], v[m], np.zeros(2), sim.arm) +
                                   _coriolis(q[m], v[m], vr[m], sim.arm), rtol=1e-9)
    assert not np.allclose(sim.mem.est, a0)


def _coriolis(q, v, vr, arm):
    """C(q, v) vr of the bare arm from its Christoffel symbols (independent of the kernel)."""
    h = arm.m2 * arm.l1 * arm.r2 * np.sin(q[1])
    return h * np.array([-v[1] * vr[0] - (v[0] + v[1]) * vr[1], v[0] * vr[0]])


def test_sensor_noise_reaches_only_the_measurements():
    """With noise, the feedback and the stored samples see the noisy state; the plant moves by
    the exact equation of motion of the true state and the command."""
    cfg = _cfg("estimation-cart", seeds=2, estimator="least-squares", sensor_noise="0.01,0.1,1.0")
    sim = _sim(cfg, compiled=False)
    steps = 50
    xd = sim.traj.sample(steps)
    payloads = np.array([[3.0, 0, 0], [6.0, 0, 0]])
    sim.set_payloads(payloads)
    sim.reset(xd[:, 0, :, 2], xd[:, 0, :, 1])
    rng = np.random.default_rng(0)
    noise = np.stack([rng.standard_normal((steps, 1, 3)) * np.array(sim.noise_std)[::-1] for _ in range(2)])
    ep = _epoch(sim, xd, payloads, noise)
    plant = sim.plants[0]
    prev_true = None  # the true (x'', x', x) of the sample before
    for j in range(steps):
        q, v = plant.qpos.copy(), plant.qvel.copy()
        _step(sim, ep, j, j)
        u = plant.ctrl.copy()
        u_fb = sim.trace[:, j, 1:2]
        np.testing.assert_allclose(u_fb, 100.0 * (xd[:, j, :, 2] - q - noise[:, j, :, 2]) +
                                   20.0 * (xd[:, j, :, 1] - v - noise[:, j, :, 1]), rtol=1e-12)
        mujoco.mj_step(plant.model, plant.data)
        np.testing.assert_allclose(payloads[:, :1] * plant.qacc, u, rtol=1e-10)  # M x'' = u: B = K = 0
        if j > 0:
            stored = sim.mem.soma[:, (j - 1) % sim.mem.soma.shape[1], 0]
            np.testing.assert_allclose(stored[:, :3] - prev_true, noise[:, j - 1, 0], atol=1e-12)
        prev_true = np.concatenate([plant.qacc, v, q], 1)


def test_true_parameters_give_mujocos_inverse_dynamics_and_near_zero_tracking_error():
    cfg = _cfg("estimation-arm", seeds=3, estimator="true")
    sim = Scheme2(cfg, folders.seed_sequences(0, 3)[0])
    truth = np.array([[1.0, 2.0, 8.0], [5.0, 7.0, 4.0], [8.0, 3.0, 1.0]])
    xd = sim.traj.sample(sim.T)
    tau_known, psi = known_and_psi("arm", xd, sim.known, [0, 1, 2], sim.arm)
    u_ff = tau_known + np.einsum("nj,ntji->nti", truth, psi)
    plant = Plant("arm", 3)
    plant.set_payloads(truth)
    for t in (0, 100, 499):
        np.testing.assert_allclose(u_ff[:, t], plant.inverse_dynamics(xd[:, t, :, 2], xd[:, t, :, 1], xd[:, t, :, 0]),
                                   rtol=1e-9, atol=1e-9)
    sim.run_epoch(truth, xd, learn=False)
    rmse = np.sqrt(sim.tracking_sq_error(xd) / (sim.T * 2))
    np.testing.assert_allclose(sim.trace[:, :, :2], u_ff, rtol=1e-12)  # the kernel applied this feedforward
    sim.reset(xd[:, 0, :, 2], xd[:, 0, :, 1])
    sim.run_epoch(truth, xd, learn=False, use_ff=False)
    rmse_fb = np.sqrt(sim.tracking_sq_error(xd) / (sim.T * 2))
    # what remains is the 2 ms Euler step, not the feedforward (about 2e-4 rad here)
    assert (rmse < 1e-3).all() and (rmse < rmse_fb / 50).all(), (rmse, rmse_fb)


@pytest.mark.parametrize("name,estimator,noise", [("estimation-cart", "network", "off"),
                                                  ("estimation-arm-learned", "network", "off"),
                                                  ("estimation-arm", "history", "realistic"),
                                                  ("estimation-arm", "composite", "realistic"),
                                                  ("estimation-arm", "output-error", "realistic")])
def test_batched_equals_unbatched(name, estimator, noise):
    cfg = _cfg(name, seeds=3, hidden=8, psi_hidden=4, estimator=estimator, sensor_noise=noise)
    batch = Scheme2(cfg, folders.seed_sequences(4, 3)[0], threads=2)
    alone = [Scheme2(cfg, folders.seed_sequences(4, 3)[0][i: i + 1], threads=1, compiled=False) for i in range(3)]
    for _ in range(2):
        p, xd = batch.draw_training_payloads(), batch.traj.sample(batch.T)
        batch.run_epoch(p, xd, learn=True)
        for i, s in enumerate(alone):
            pi, xi = s.draw_training_payloads(), s.traj.sample(s.T)
            np.testing.assert_array_equal(pi[0], p[i])
            s.run_epoch(pi, xi, learn=True)
            np.testing.assert_array_equal(s.trace[0], batch.trace[i])
    for i, s in enumerate(alone):
        for a, b in zip((*s.net, *s.xp, *s.ev, *s.mem), (*batch.net, *batch.xp, *batch.ev, *batch.mem)):
            np.testing.assert_array_equal(a[0], b[i])


@pytest.mark.parametrize("estimator", ["network", "history", "output-error"])
def test_resume_equals_uninterrupted(tmp_path, estimator):
    from manip.scheme2 import train

    cfg = dataclasses.replace(EXPERIMENTS["estimation-arm"], seeds=2, sim_seconds=6, test_holds=1, test_hold=0.6,
                              metric_every=2, trace_seconds=2, checkpoint_every=3, estimator=estimator,
                              sensor_noise="realistic", test_objects=EXPERIMENTS["estimation-arm"].test_objects[:2])
    full = train(cfg, tmp_path / "full", quiet=True)
    stop = 8 if cfg.learns else 3  # inside the test phase (output-error has no learning phase)
    part = train(cfg, tmp_path / "part", stop_after_epochs=stop, quiet=True)
    assert json.loads((part / "summary.json").read_text())["status"] == "interrupted"
    train(resume=part, quiet=True)
    a, b = (json.loads((r / "summary.json").read_text()) for r in (full, part))
    for s in (a, b):
        s.pop("wall_seconds"), s.pop("setup_seconds")
    assert a == b
    ca, cb = (torch.load(r / "checkpoint.pt", weights_only=True)["sim"] for r in (full, part))
    for k in ("qpos", "qvel"):
        assert torch.equal(ca[k], cb[k])
    for group in {"network": ("est", "memory"), "history": ("history", "memory"),
                  "output-error": ("memory",)}[estimator]:
        for k, v in ca[group].items():
            assert torch.equal(v, cb[group][k]), (group, k)


def test_cli_tiny_run_writes_valid_run_folder_and_eval_tests_new_objects(cli, tmp_path):
    out = tmp_path / "run"
    r = cli("train", "estimation-cart", "--seeds", 2, "--sim-seconds", 4, "--set", "test_holds=1",
            "--set", "test_hold=0.6", "--object", "a=2,0,0", "--object", "b=6,0,0", "--out", out, "--quiet")
    assert r.returncode == 0, r.stderr
    assert {"config.json", "seeds.json", "checkpoint.pt", "metrics.npz", "summary.json", "trace_test.npz",
            "recognition.npz", "fig16.png", "learning.png", "estimates.png", "recognition.png"} <= \
        {p.name for p in out.iterdir()}
    s = json.loads((out / "summary.json").read_text())
    assert s["experiment"] == "estimation-cart" and s["seeds"] == [0, 1] and s["sim_seconds"] == 4.0
    for row in s["per_seed"]:
        assert row["status"] == "ok" and len(row["test"]) == 9
        for t in row["test"]:
            assert set(t["estimated"]) == {"M"} and t["rmse_learned"] > 0 and t["rmse_feedback_only"] > 0
            assert isinstance(t["trained"], bool) and isinstance(t["in_range"], bool)
            assert set(t["error_vs_time"]) == {"0", "0.05", "0.1", "0.25", "0.5", "end"}
            assert all(np.isfinite(v["M"]) for v in t["error_vs_time"].values())
    byname = {t["object"]: t for t in s["per_seed"][0]["test"]}
    assert byname["m12"]["in_range"] is False and byname["m4.5"]["in_range"] is True
    assert byname["m1"]["trained"] is False  # trained on a and b only
    r = cli("eval", out, "--object", "new=3.3,0,0", "--quiet")
    assert r.returncode == 0, r.stderr
    e = json.loads((out / "eval-custom" / "summary.json").read_text())
    assert list(e["objects"])[0] == "new" and len(e["objects"]) == 10  # one given: the run's own objects join
    t = e["per_seed"][0]["test"][0]
    assert t["object"] == "new" and t["trained"] is False and np.isfinite(t["error_vs_time"]["0.5"]["M"])
    for bad, msg in ((("--object", "x=3,1,0"), "B=1.0, but B is known"), ((), "needs the objects")):
        r = cli("eval", out, *bad, "--out", tmp_path / "bad")
        assert r.returncode == 2 and msg in r.stderr and not (tmp_path / "bad").exists(), r.stderr
    r = cli("train", "estimation-cart", "--set", "B_range=0,2", "--out", tmp_path / "bad")
    assert r.returncode == 2 and "B is not estimated" in r.stderr and not (tmp_path / "bad").exists()
    r = cli("train", "estimation-arm", "--set", "estimator=kalman", "--out", tmp_path / "bad")
    assert r.returncode == 2 and "expected one of network" in r.stderr and not (tmp_path / "bad").exists()
    r = cli("train", "estimation-arm", "--set", "sensor_noise=1,2", "--out", tmp_path / "bad")
    assert r.returncode == 2 and "sensor_noise" in r.stderr and not (tmp_path / "bad").exists()


@pytest.mark.parametrize("estimator", ["true", "adaptive", "composite", "supervised", "least-squares"])
@pytest.mark.parametrize("name", ["estimation-cart", "estimation-arm"])
def test_every_estimator_completes_with_finite_recognition_and_tracking(tmp_path, name, estimator):
    from manip.scheme2 import train

    cfg = dataclasses.replace(EXPERIMENTS[name], seeds=2, sim_seconds=2, test_holds=1, test_hold=0.6,
                              estimator=estimator, trace_seconds=1, test_objects=EXPERIMENTS[name].test_objects[:3])
    s = json.loads((train(cfg, tmp_path / "run", quiet=True) / "summary.json").read_text())
    assert s["status"] == "complete" and s["sim_seconds"] == (2.0 if estimator == "supervised" else 0.0)
    for row in s["per_seed"]:
        for t in row["test"]:
            assert all(np.isfinite(v) for e in t["error_vs_time"].values() for v in e.values())
            assert np.isfinite(t["rmse_learned"]) and np.isfinite(t["rmse_feedback_only"])
            if estimator == "true":
                assert all(v == 0 for e in t["error_vs_time"].values() for v in e.values())
                assert t["recognition_time"] == 0.0 and t["rmse_learned"] < t["rmse_feedback_only"] / 20


@pytest.mark.parametrize("name", ["estimation-cart", "estimation-arm", "estimation-arm-rigid"])
def test_the_kernels_constants_are_c_contiguous(name):
    # a strided field would be a second argument type, and a second compilation of every epoch kernel
    consts = _sim(_cfg(name, seeds=2)).consts
    arrays = {f: v for f, v in consts._asdict().items() if isinstance(v, np.ndarray)}
    assert arrays and all(v.flags.c_contiguous for v in arrays.values()), \
        [f for f, v in arrays.items() if not v.flags.c_contiguous]
