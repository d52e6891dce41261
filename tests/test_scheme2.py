"""Scheme 2: the compiled estimation update against autograd, exact feedforward with the true
parameters, batched against unbatched, and a tiny run folder."""
import dataclasses
import json

import numpy as np
import pytest
import torch

from manip import runs
from manip.plant import Plant
from manip.scheme2 import EXPERIMENTS, Scheme2, est_step, known_and_psi, psi_features, reference_update


def _cfg(name, **kw):
    return dataclasses.replace(EXPERIMENTS[name], **kw).resolved()


@pytest.mark.parametrize("name", ["estimation-cart", "estimation-arm", "estimation-arm-learned"])
@pytest.mark.parametrize("hold,normalize,stride", [(0.0, False, 1), (0.5, True, 3)])
def test_estimation_update_equals_autograd(name, hold, normalize, stride):
    cfg = _cfg(name, seeds=2, hidden=6, psi_hidden=5, eta_est=1e-2, eta_psi=1e-2, hold=hold, normalize_samples=normalize,
               somatic_stride=stride)
    sim = Scheme2(cfg, runs.seed_sequences(0, 2)[0], threads=1, compiled=False)
    rng = np.random.default_rng(1)
    xd = sim.traj.sample(3)
    nd = cfg.ndof
    plant = sim.plants[0]
    plant.set_payloads(np.array([[3.0, 2.0, 5.0], [6.0, 1.0, 2.0]])[:, :] if cfg.estimate == "MBK"
                       else np.array([[3.0, 0, 0], [6.0, 0, 0]]))
    plant.reset(xd[:, 0, :, 2] + rng.normal(0, 0.05, (2, nd)), xd[:, 0, :, 1])
    sim.soma[:] = rng.normal(0, 2, sim.soma.shape)
    sim.held[:] = rng.uniform(1, 5, sim.held.shape)
    with torch.no_grad():  # move away from the initial weights so every term matters
        for p in (*sim.est.parameters(), *sim.experts.parameters()):
            p += torch.from_numpy(rng.normal(0, 0.3, p.shape))
    tau_known, psi = known_and_psi(cfg.model, xd, sim.known, cfg.est_index, sim.arm)
    feat = psi_features(xd, sim.scale, sim.center) if cfg.psi == "learned" else np.zeros((2, 1, 1))
    j = 1
    sim.last[:] = rng.normal(0, 1, sim.last.shape)
    # at sample k = 1 the kernel stores step 0's sample in slot 0 of the ring buffer, then reads
    # the slots of steps 0, 0 - stride, 0 - 2 stride, 0 - 3 stride
    new = np.stack([plant.qacc, sim.last[:, :, 1], sim.last[:, :, 0], sim.last[:, :, 2]], -1)
    ring = sim.soma.copy()
    ring[:, 0] = new
    L = ring.shape[1]
    x = ring[:, [(-r * cfg.somatic_stride) % L for r in range(4)]]
    x[:, :, :, 2] -= sim.center
    x = x / sim.scale
    if cfg.normalize_samples:  # each sample (x'', x', x, u of every dof) to unit length
        x = x / np.linalg.norm(x, axis=(2, 3), keepdims=True)
    x = torch.from_numpy(x.reshape(2, -1))
    u_fb = torch.from_numpy(sim.kp * (xd[:, j, :, 2] - plant.qpos) + sim.kd * (xd[:, j, :, 1] - plant.qvel))
    ref_est, ref_exp = (type(m)(*a) for m, a in ((sim.est, (2, x.shape[1], cfg.hidden, sim.top.tolist())),
                                                 (sim.experts, (2, len(cfg.estimate), sim.experts.A1.shape[3],
                                                                sim.experts.A1.shape[2], nd))))
    ref_est.load_state_dict(sim.est.state_dict())
    ref_exp.load_state_dict(sim.experts.state_dict())
    before = {**{k: v.clone() for k, v in ref_est.state_dict().items()},
              **{"x" + k: v.clone() for k, v in ref_exp.state_dict().items()}}
    learned = cfg.psi == "learned"
    reference_update(ref_est, ref_exp if learned else None, x,
                     torch.from_numpy(feat[:, j]) if learned else torch.from_numpy(psi[:, j]),
                     torch.from_numpy(tau_known[:, j]), u_fb, cfg.eta_est, cfg.eta_psi,
                     *((torch.from_numpy(sim.held.copy()), torch.from_numpy(sim.hold2)) if hold else ()))
    sim.flags[0] = 1
    est_step(j, 1, 0, xd, psi, tau_known, feat, plant.qpos, plant.qvel, plant.qacc, plant.ctrl, sim.soma, sim.last,
             sim.held, *sim.weights, sim.top, sim.hold2, sim.kp, sim.kd, sim.scale, sim.center, sim.rates, sim.flags,
             sim.status, sim.trace)
    mine = {**sim.est.state_dict(), **{"x" + k: v for k, v in sim.experts.state_dict().items()}}
    ref = {**ref_est.state_dict(), **{"x" + k: v for k, v in ref_exp.state_dict().items()}}
    for k in before:
        if k == "top":
            continue
        d_mine, d_ref = (mine[k] - before[k]).numpy(), (ref[k] - before[k]).numpy()
        if k.startswith("x") and not learned:
            assert not d_mine.any()
            continue
        assert np.abs(d_ref).max() > 0, k
        np.testing.assert_allclose(d_mine, d_ref, rtol=1e-9, atol=1e-12 * np.abs(d_ref).max(), err_msg=k)


def test_true_parameters_with_analytic_psi_give_mujocos_inverse_dynamics_and_near_zero_tracking_error():
    cfg = _cfg("estimation-arm", seeds=3)
    sim = Scheme2(cfg, runs.seed_sequences(0, 3)[0])
    truth = np.array([[1.0, 2.0, 8.0], [5.0, 7.0, 4.0], [8.0, 3.0, 1.0]])
    with torch.no_grad():  # the estimation network outputs the true parameters, whatever its input
        sim.est.V2.zero_()
        sim.est.c2[:] = torch.logit(torch.from_numpy(truth) / sim.est.top)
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
    xd_fb = xd.copy()
    sim.reset(xd[:, 0, :, 2], xd[:, 0, :, 1])
    sim.run_epoch(truth, xd_fb, learn=False, use_ff=False)
    rmse_fb = np.sqrt(sim.tracking_sq_error(xd_fb) / (sim.T * 2))
    # what remains is the 2 ms Euler step, not the feedforward (about 2e-4 rad here)
    assert (rmse < 1e-3).all() and (rmse < rmse_fb / 50).all(), (rmse, rmse_fb)


@pytest.mark.parametrize("name", ["estimation-cart", "estimation-arm-learned"])
def test_batched_equals_unbatched(name):
    cfg = _cfg(name, seeds=3, hidden=8, psi_hidden=4)
    batch = Scheme2(cfg, runs.seed_sequences(4, 3)[0], threads=2)
    alone = [Scheme2(cfg, runs.seed_sequences(4, 3)[0][i : i + 1], threads=1, compiled=False) for i in range(3)]
    for _ in range(2):
        p, xd = batch.draw_training_payloads(), batch.traj.sample(batch.T)
        batch.run_epoch(p, xd, learn=True)
        for i, s in enumerate(alone):
            pi, xi = s.draw_training_payloads(), s.traj.sample(s.T)
            np.testing.assert_array_equal(pi[0], p[i])
            s.run_epoch(pi, xi, learn=True)
            np.testing.assert_array_equal(s.trace[0], batch.trace[i])
    for i, s in enumerate(alone):
        for a, b in zip(s.weights, batch.weights):
            np.testing.assert_array_equal(a[0], b[i])


def test_resume_equals_uninterrupted(tmp_path):
    from manip.scheme2 import train

    cfg = dataclasses.replace(EXPERIMENTS["estimation-arm"], seeds=2, sim_seconds=6, test_epochs=2,
                              metric_every=2, trace_seconds=2, checkpoint_every=3,
                              test_objects=EXPERIMENTS["estimation-arm"].test_objects[:2])
    full = train(cfg, tmp_path / "full", quiet=True)
    part = train(cfg, tmp_path / "part", stop_after_epochs=8, quiet=True)  # inside the test phase
    assert json.loads((part / "summary.json").read_text())["status"] == "interrupted"
    train(resume=part, quiet=True)
    a, b = (json.loads((r / "summary.json").read_text()) for r in (full, part))
    for s in (a, b):
        s.pop("wall_seconds"), s.pop("setup_seconds")
    assert a == b
    ca, cb = (torch.load(r / "checkpoint.pt", weights_only=True)["sim"] for r in (full, part))
    for k in ("qpos", "qvel", "soma"):
        assert torch.equal(ca[k], cb[k])
    for k, v in ca["est"].items():
        assert torch.equal(v, cb["est"][k])


def test_cli_tiny_run_writes_valid_run_folder(cli, tmp_path):
    out = tmp_path / "run"
    r = cli("train", "estimation-cart", "--seeds", 2, "--sim-seconds", 4, "--set", "test_epochs=2",
            "--object", "a=2,0,0", "--object", "b=6,0,0", "--out", out, "--quiet")
    assert r.returncode == 0, r.stderr
    assert {"config.json", "seeds.json", "checkpoint.pt", "metrics.npz", "summary.json", "trace_test.npz",
            "fig16.png", "learning.png", "estimates.png"} <= {p.name for p in out.iterdir()}
    s = json.loads((out / "summary.json").read_text())
    assert s["experiment"] == "estimation-cart" and s["seeds"] == [0, 1] and s["sim_seconds"] == 4.0
    for row in s["per_seed"]:
        assert row["status"] == "ok" and len(row["test"]) == 9
        for t in row["test"]:
            assert set(t["estimated"]) == {"M"} and t["rmse_learned"] > 0 and t["rmse_feedback_only"] > 0
            assert isinstance(t["trained"], bool) and isinstance(t["in_range"], bool)
    byname = {t["object"]: t for t in s["per_seed"][0]["test"]}
    assert byname["m12"]["in_range"] is False and byname["m4.5"]["in_range"] is True
    assert byname["m1"]["trained"] is False  # trained on a and b only
    r = cli("train", "estimation-cart", "--set", "B_range=0,2", "--out", tmp_path / "bad")
    assert r.returncode == 2 and "B is not estimated" in r.stderr and not (tmp_path / "bad").exists()
