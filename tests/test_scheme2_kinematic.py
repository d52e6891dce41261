"""The structured Psi experts on a learned tip kinematics (manip.learned_psi.kinematic) and how they learn."""
import dataclasses
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from manip.errors import InputError
from manip.learned_psi import tip_learning
from manip.learned_psi.experts import KinematicExperts
from manip.learned_psi.kinematic import Kinematics, kinematic_psi
from manip.learned_psi.tip_learning import TipLearner, smooth_weights, smoothed, unit_equations
from manip.physics import twolink
from manip.physics.plant import Plant
from manip.runs import folders
from manip.scheme2 import EXPERIMENTS
from manip.scheme2.config import config_from_json, config_to_json
from manip.scheme2.loop import weak_functions, weak_whitened
from manip.scheme2.training import weak_unit_equations


def _experts(n=3, hidden=12, seed=0, sine=False):
    k = KinematicExperts(n, hidden, [0.3, 1.2], [0.3, 0.3], sine).init_([np.random.default_rng(seed + i)
                                                                         for i in range(n)])
    with torch.no_grad():
        k.scale[:] = torch.from_numpy(np.random.default_rng(9).uniform(0.5, 2.0, (n, 3)))
    return k


@pytest.mark.parametrize("sine", [False, True])
def test_compiled_experts_equal_the_torch_module(sine):
    k = _experts(sine=sine)
    kin = Kinematics(*(t.detach().numpy() for t in (k.W1, k.b1, k.W2, k.b2, k.scale, k.center, k.std)), sine)
    rng = np.random.default_rng(1)
    q, v, a = rng.normal(0.5, 0.5, (3, 2)), rng.normal(0, 1, (3, 2)), rng.normal(0, 2, (3, 2))
    with torch.no_grad():
        want = k(*(torch.from_numpy(x) for x in (q, v, a))).numpy()
    out, h = np.empty((3, 2)), np.empty((3, 12))
    for m in range(3):
        kinematic_psi(m, kin, q[m], v[m], a[m], np.array([0, 1, 2]), out, h)
        np.testing.assert_allclose(out, want[m], rtol=1e-12, atol=1e-14)
    kinematic_psi(1, kin, q[1], v[1], a[1], np.array([2, 0]), out, h)  # a subset, in the order asked
    np.testing.assert_allclose(out[:2], want[1, [2, 0]], rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("sine", [False, True])
def test_the_mass_expert_is_the_learned_tips_acceleration_and_the_others_its_velocity_and_position(sine):
    """Psi^_M = J^T x^'' along any path (finite differences of the learned x^), Psi^_B = J^T e_x x^'_x,
    Psi^_K = J^T e_x x^_x: the structure of a point payload, whatever the learned kinematics."""
    k = _experts(n=2, sine=sine)
    with torch.no_grad():
        k.scale[:] = 1.0
    rng = np.random.default_rng(2)
    q0, v0, a0 = rng.normal(0.5, 0.4, (2, 2)), rng.normal(0, 1, (2, 2)), rng.normal(0, 2, (2, 2))
    eps = 1e-4
    path = lambda t: q0 + v0 * t + 0.5 * a0 * t * t  # noqa: E731
    with torch.no_grad():
        x = [k.tip(torch.from_numpy(path(t)))[0].numpy() for t in (-eps, 0.0, eps)]
        _, J, _, _ = k.tip(torch.from_numpy(q0))
        psi = k(*(torch.from_numpy(z) for z in (q0, v0, a0))).numpy()
    J = J.numpy()
    xdd = (x[2] - 2 * x[1] + x[0]) / eps**2
    xd = (x[2] - x[0]) / (2 * eps)
    np.testing.assert_allclose(psi[:, 0], np.einsum("nad,na->nd", J, xdd), rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(psi[:, 1], J[:, 0] * xd[:, :1], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(psi[:, 2], J[:, 0] * x[1][:, :1], rtol=1e-12)


def test_the_exact_tip_kinematics_make_the_experts_the_analytic_psi():
    """KinematicExperts.exact_: four sin units are the two-link tip, so the experts (torch and
    compiled) are eqns 12-17's Psi at any state; tanh units or too few of them are refused."""
    k = _experts(n=2, hidden=6, sine=True).exact_(0.4, 0.35)
    rng = np.random.default_rng(4)
    q, v, a = rng.normal(0.6, 0.8, (2, 2)), rng.normal(0, 1.5, (2, 2)), rng.normal(0, 3, (2, 2))
    want = twolink.psi(q, v, a, 0.4, 0.35)
    with torch.no_grad():
        np.testing.assert_allclose(k(*(torch.from_numpy(x) for x in (q, v, a))).numpy(), want, rtol=1e-12, atol=1e-14)
    kin = Kinematics(*(t.detach().numpy() for t in (k.W1, k.b1, k.W2, k.b2, k.scale, k.center, k.std)), True)
    out, h = np.empty((3, 2)), np.empty((3, 6))
    kinematic_psi(1, kin, q[1], v[1], a[1], np.array([0, 1, 2]), out, h)
    np.testing.assert_allclose(out, want[1], rtol=1e-12, atol=1e-14)
    for bad in (_experts(n=1, hidden=6, sine=False), _experts(n=1, hidden=3, sine=True)):
        with pytest.raises(ValueError, match="exact tip kinematics"):
            bad.exact_(0.4, 0.35)


def test_the_bare_arm_with_the_exact_experts_payload_steps_as_mujoco_does():
    """scripts/learned_members.py's replay: the bare arm's known dynamics plus the experts' payload
    (its mass term through the mass matrix), stepped as MuJoCo's Euler, is MuJoCo's arm holding the
    payload when the experts are exact, and its fit recovers the payload, with the hold's start state
    fitted too; a wrong payload does not replay."""
    spec = importlib.util.spec_from_file_location(
        "learned_members", Path(__file__).resolve().parents[1] / "scripts" / "learned_members.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    plant = Plant("arm", 2)
    arm = twolink.arm_params(plant.model)
    k = _experts(n=2, hidden=4, sine=True).exact_(arm.l1, arm.l2)
    p = np.array([[8.0, 3.0, 1.0], [2.0, 3.0, 7.0]])
    plant.set_payloads(p)
    plant.reset(np.array([[0.3, 1.2], [0.5, 0.9]]), np.array([[0.4, -0.6], [-1.0, 0.5]]))
    q0, v0 = plant.qpos.copy(), plant.qvel.copy()
    t = np.arange(60)[:, None, None] * plant.dt
    u = 2.0 * np.sin(7.0 * t + np.array([[0.0, 1.0], [2.0, 3.0]]))  # (T, N, nd) [N m]
    y = np.empty_like(u)
    for i in range(len(u)):
        plant.step(u[i])
        y[i] = plant.qpos
    one = lambda x: torch.from_numpy(np.ascontiguousarray(x[..., None, :, :]))  # noqa: E731
    with torch.no_grad():
        q = mod.replay(k, arm, plant.dt, one(p), one(q0), one(v0), one(u))
        np.testing.assert_allclose(q[:, 0].numpy(), y, rtol=0, atol=1e-12)
        wrong = mod.replay(k, arm, plant.dt, one(p * 1.1), one(q0), one(v0), one(u))
        assert np.abs(wrong[:, 0].numpy() - y).max() > 1e-5
        np.testing.assert_allclose(mod.fit(k, arm, plant.dt, one(p * 1.3), one(q0), one(v0), one(u), one(y))[0],
                                   p, rtol=1e-7)
        start = mod.fit(k, arm, plant.dt, one(p * 1.3), one(q0 + 1e-4), one(v0 - 1e-2), one(u), one(y), state=True)
        np.testing.assert_allclose(start[0], p, rtol=1e-6)  # the start state fitted too


def _segment(arm, rng, n, T):
    """A segment's samples (n, T, 2, 4) of the real arm moving sinusoidally with a random payload
    each, u = tau_arm + sum_j p_j Psi_j, and its (q, q', q'')."""
    t = np.arange(T) * 0.002
    ph = rng.uniform(0, 6, (n, 1, 2))
    q = np.array([0.3, 1.2]) + 0.3 * np.sin(2.0 * t[None, :, None] + ph)
    v = 0.6 * np.cos(2.0 * t[None, :, None] + ph)
    a = -1.2 * np.sin(2.0 * t[None, :, None] + ph)
    p = rng.uniform([1, 1, 1], [9, 8, 9], (n, 3))
    u = twolink.arm_inverse_dynamics(q, v, a, arm) + np.einsum("nj,ntjd->ntd", p, twolink.psi(q, v, a, arm.l1, arm.l2))
    return np.stack([a, v, q, u], -1), (q, v, a)


def test_variable_projection_learns_the_arm_from_payload_torque_alone():
    """Segments of one payload each, the torque of M J^T x'' + B J^T e_x x'_x + K J^T e_x x_x of the
    real arm and no labels: a few hundred steps bring the experts' residual after the best scale per
    parameter well below that of the untrained experts."""
    arm = twolink.arm_params(Plant("arm", 1).model)
    n, T = 2, 200
    k = KinematicExperts(n, 16, [0.3, 1.2], [0.3, 0.3]).init_([np.random.default_rng(i) for i in range(n)])
    learner = TipLearner(k, arm, 1e-2, n, T, 2, None)
    rng = np.random.default_rng(3)

    def residual():
        _, (q, v, a) = _segment(arm, rng, n, T)
        with torch.no_grad():
            learned = k(*(torch.from_numpy(z.transpose(1, 0, 2).copy()) for z in (q, v, a))).numpy()  # (T, N, 3, 2)
        true = twolink.psi(q, v, a, arm.l1, arm.l2).transpose(1, 0, 2, 3)
        worst = 0.0
        for m in range(n):
            for j in range(3):
                x, y = learned[:, m, j].ravel(), true[:, m, j].ravel()
                c = x @ y / (x @ x)
                worst = max(worst, np.linalg.norm(c * x - y) / np.linalg.norm(y))
        return worst
    before = residual()
    for i in range(300):
        learner.add(_segment(arm, rng, n, T)[0])
        learner.step(i / 300)  # the rate decays as in a run's learning
    after = residual()
    assert before > 0.3 and after < 0.5 * before, (before, after)
    assert learner.count == 300 and np.isfinite(k.scale.numpy()).all()


def test_learning_ends_on_the_experts_weights_averaged_over_its_last_steps(monkeypatch):
    """From AVERAGE_FROM of learning on, the learner averages the experts' weights after each step;
    `finish` writes the mean into the experts' own memory (the compiled loop reads it there), and
    the average survives a checkpoint."""
    monkeypatch.setattr(tip_learning, "STEPS", 1)
    arm = twolink.arm_params(Plant("arm", 1).model)
    n, T, n_epochs = 2, 100, 60
    k = KinematicExperts(n, 8, [0.3, 1.2], [0.3, 0.3]).init_([np.random.default_rng(i) for i in range(n)])
    learner = TipLearner(k, arm, 1e-2, n, T, 2, None)
    weights = [k.W1, k.b1, k.W2, k.b2]
    memory = [w.data_ptr() for w in weights]
    rng, seen = np.random.default_rng(4), []
    for e in range(n_epochs):
        learner.add(_segment(arm, rng, n, T)[0])
        learner.step(e / n_epochs)
        if e / n_epochs >= tip_learning.AVERAGE_FROM and e >= tip_learning.BATCH - 1:
            seen.append([w.detach().numpy().copy() for w in weights])
    last = [w.detach().numpy().copy() for w in weights]
    resumed = TipLearner(k, arm, 1e-2, n, T, 2, None)
    resumed.load_state_dict(learner.state_dict())
    resumed.finish()
    assert len(seen) >= 5 and [w.data_ptr() for w in weights] == memory
    for w, mean, end in zip(weights, (np.mean(x, 0) for x in zip(*seen)), last):
        np.testing.assert_allclose(w.detach().numpy(), mean, rtol=1e-12, atol=1e-15)
        assert np.abs(mean - end).max() > 1e-9  # the mean is not the last step's weights


def test_a_checkpoint_made_with_another_stride_keeps_its_samples_and_its_stride(monkeypatch):
    """A run made when STRIDE was another value resumes (or is evaluated) with the buffer it had,
    and keeps adding every stride-th sample; a buffer of other seeds or joints is refused."""
    arm = twolink.arm_params(Plant("arm", 1).model)
    n, T = 2, 100
    k = KinematicExperts(n, 8, [0.3, 1.2], [0.3, 0.3]).init_([np.random.default_rng(i) for i in range(n)])
    monkeypatch.setattr(tip_learning, "STRIDE", 4)
    old = TipLearner(k, arm, 1e-2, n, T, 2, None)
    log = _segment(arm, np.random.default_rng(5), n, T)[0]
    old.add(log)
    monkeypatch.setattr(tip_learning, "STRIDE", 8)
    new = TipLearner(k, arm, 1e-2, n, T, 2, None)
    assert new.buf.shape[2] == 13 and old.buf.shape[2] == 25
    new.load_state_dict(old.state_dict())
    new.add(log)
    assert new.stride == 4 and new.count == 2
    np.testing.assert_array_equal(new.buf[1], old.buf[0])
    legacy = TipLearner(k, arm, 1e-2, n, T, 2, None)  # a checkpoint from before the stride was kept: 4
    legacy.load_state_dict({key: v for key, v in old.state_dict().items() if key != "stride"})
    assert legacy.stride == 4
    other = TipLearner(k, arm, 1e-2, n, T, 2, None)
    state = old.state_dict()
    state["buf"] = state["buf"][:, :1]
    with pytest.raises(ValueError, match="does not fit"):
        other.load_state_dict(state)


def test_a_checkpoint_made_with_a_smaller_buffer_keeps_its_ring(monkeypatch):
    """A run made when BUFFER was smaller (256 until the segment fit) resumes with its own ring: the
    next segments wrap around at its length."""
    arm = twolink.arm_params(Plant("arm", 1).model)
    n, T = 2, 100
    k = KinematicExperts(n, 8, [0.3, 1.2], [0.3, 0.3]).init_([np.random.default_rng(i) for i in range(n)])
    logs = [_segment(arm, np.random.default_rng(s), n, T)[0] for s in range(4)]
    monkeypatch.setattr(tip_learning, "BUFFER", 3)
    old = TipLearner(k, arm, 1e-2, n, T, 2, None)
    for log in logs[:3]:
        old.add(log)
    monkeypatch.setattr(tip_learning, "BUFFER", 1024)
    new = TipLearner(k, arm, 1e-2, n, T, 2, None)
    new.load_state_dict(old.state_dict())
    new.add(logs[3])
    assert new.buf.shape[0] == 3 and new.count == 4
    np.testing.assert_array_equal(new.buf[1:], old.buf[1:])
    assert not np.array_equal(np.nan_to_num(new.buf[0]), np.nan_to_num(old.buf[0]))  # the fourth wrapped onto the first


def test_a_smoothed_sample_reads_q_double_prime_from_q_alone():
    """On a trajectory of MuJoCo's Euler step (v_k+1 = v_k + dt a_k, q_k+1 = q_k + dt v_k+1) the
    smoothed q'' is the window's weighted mean of the true q'' whatever the measured q'' says, and
    q, q', u are the weighted means of theirs; samples whose window leaves the epoch are NaN."""
    rng = np.random.default_rng(6)
    dt, T, n = 0.002, 120, 16
    a = rng.normal(0, 2, (2, T, 2))
    v = np.cumsum(np.concatenate([rng.normal(0, 1, (2, 1, 2)), dt * a[:, :-1]], 1), 1)
    q = np.cumsum(np.concatenate([rng.normal(0, 1, (2, 1, 2)), dt * v[:, 1:]], 1), 1)
    u = rng.normal(0, 1, (2, T, 2))
    log = np.stack([a + rng.normal(0, 5, a.shape), v, q, u], -1)  # a measured q'' far off: not read
    out = smoothed(log, dt, n)
    K, _ = smooth_weights(n)
    for c in (n // 2, 50, T - 1 - n // 2):
        w = slice(c - n // 2, c + n // 2 + 1)
        np.testing.assert_allclose(out[:, c, :, 0], np.einsum("i,nid->nd", K, a[:, w]), rtol=1e-6, atol=1e-6)
        for i, x in ((1, v), (2, q), (3, u)):
            np.testing.assert_allclose(out[:, c, :, i], np.einsum("i,nid->nd", K, x[:, w]), rtol=1e-12)
    assert np.isnan(out[:, :n // 2]).all() and np.isnan(out[:, T - n // 2:]).all()
    assert np.isfinite(out[:, n // 2:T - n // 2]).all()


def test_calibration_needs_an_object_in_range():
    cfg = EXPERIMENTS["estimation-arm-history-structured"]
    assert cfg.calibration_object().params == (5.0, 4.5, 5.0)
    assert dataclasses.replace(cfg, calibration="none").calibration_object() is None
    assert dataclasses.replace(cfg, calibration="4,5,6").calibration_object().params == (4.0, 5.0, 6.0)
    for bad in ("12,1,1", "x", "1,2"):
        with pytest.raises(InputError):
            dataclasses.replace(cfg, calibration=bad).resolved()


def test_the_calibration_object_recovers_each_experts_unit():
    """A payload torque that is sum_j p_j s_j Psi^_j of the experts themselves: the calibration's
    least squares on the known p gives back s (manip.learned_psi.tip_learning.unit_equations)."""
    arm = twolink.arm_params(Plant("arm", 1).model)
    k = _experts(n=2)
    rng = np.random.default_rng(4)
    q, v, a = rng.normal(0.5, 0.4, (2, 300, 2)), rng.normal(0, 1, (2, 300, 2)), rng.normal(0, 2, (2, 300, 2))
    p, s = np.array([[5.0, 4.5, 5.0], [2.0, 7.0, 3.0]]), np.array([[0.5, 2.0, 1.3], [3.0, 0.2, 0.9]])
    with torch.no_grad():
        phi = k(*(torch.from_numpy(z.transpose(1, 0, 2).copy()) for z in (q, v, a))).numpy().transpose(1, 0, 2, 3)
    u = twolink.arm_inverse_dynamics(q, v, a, arm) + np.einsum("nj,ntjd->ntd", p * s, phi)
    log = np.stack([a, v, q, u], -1)
    log[0, 7] = np.nan  # an incomplete sample is left out
    A, b = unit_equations(k, arm, log, p)
    np.testing.assert_allclose(np.linalg.solve(A, b[..., None])[..., 0], s, rtol=1e-9)


def test_the_weak_forms_calibration_recovers_each_experts_unit():
    """Equations y = sum_j p_j s_j Phi_j of a segment, held as its statistics in the solvers' units
    (S of Phi~ = unit Phi, c = Phi~ y): weak_unit_equations on the known p gives back s."""
    rng = np.random.default_rng(5)
    unit, p, s = np.array([0.3, 2.0, 0.7]), np.array([[5.0, 4.5, 5.0], [2.0, 7.0, 3.0]]), \
        np.array([[0.5, 2.0, 1.3], [3.0, 0.2, 0.9]])
    phi = rng.normal(0, 1, (2, 3, 4))  # (N, P, equations)
    y = np.einsum("nj,nje->ne", p * s, phi)
    pt = phi * unit[None, :, None]
    items = np.concatenate([np.einsum("nje,nke->njk", pt, pt).reshape(2, 9), np.einsum("nje,ne->nj", pt, y),
                            (y**2).sum(1, keepdims=True)], 1)
    A, b = weak_unit_equations(items, unit, p)
    np.testing.assert_allclose(np.linalg.solve(A, b[..., None])[..., 0], s, rtol=1e-9)


def test_structured_psi_reads_the_weak_form_and_runs_made_before_keep_their_evidence():
    """psi=structured reads its experts' weak form with the switch detector, noise-free too; a run of
    it made before (no psi_model_error in its config) keeps the per-sample evidence it had, one made
    before weak_weights its equal weights, one made before history_prior its learned prior; psi=learned
    under noise has no regressor for the weak
    form: one clear error."""
    cfg = EXPERIMENTS["estimation-arm-history-structured"].resolved()
    assert cfg.weak_evidence and cfg.history_evidence == "weak"
    old = {k: v for k, v in config_to_json(cfg).items() if k != "psi_model_error"}
    assert config_from_json(old).history_evidence == "sample"
    noisy = {**old, "sensor_noise": "realistic"}
    assert config_from_json(noisy).history_evidence == "weak"
    whitened = dataclasses.replace(cfg, weak_weights="noise", weak_functions=6)
    assert config_from_json(config_to_json(whitened)).weak_weights == "noise"
    before = {k: v for k, v in config_to_json(whitened).items() if k != "weak_weights"}
    assert cfg.weak_weights == "auto" and config_from_json(before).weak_weights == "equal"
    assert cfg.history_prior == "range"
    for noise, want in (("off", (4, False)), ("realistic", (6, True)), ("3e-5,0,0", (6, True)),
                        ("encoder", (4, False))):
        c = dataclasses.replace(cfg, sensor_noise=noise).resolved()
        assert (weak_functions(c), weak_whitened(c)) == want, noise  # auto: whitened under white q noise alone
    analytic = EXPERIMENTS["estimation-arm-history"].resolved()
    assert (weak_functions(analytic), weak_whitened(analytic)) == (2, False)
    assert config_from_json({k: v for k, v in config_to_json(cfg).items() if k != "history_prior"}).history_prior \
        == "learned"
    with pytest.raises(InputError, match="weak_weights"):
        dataclasses.replace(cfg, weak_weights="gls").resolved()
    with pytest.raises(InputError, match="psi=learned"):
        dataclasses.replace(EXPERIMENTS["estimation-arm-history-learned"], sensor_noise="realistic").resolved()


def test_train_calibrates_the_structured_experts_and_eval_keeps_their_units(cli, tmp_path):
    """`manip train` holds the calibration object after learning and scales each expert by the
    factor it finds (the experts start at scale 1, so the checkpoint's scale is that factor);
    `manip eval` tests with those units and reports them; calibration=none leaves the scale at 1."""
    short = ["--seeds", "2", "--sim-seconds", "12", "--set", "test_holds=1", "--set", "test_hold=0.6",
             "--set", "calibration_seconds=2", "--quiet"]
    r = cli("train", "estimation-arm-history-structured", *short, "--out", tmp_path / "run")
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    factor = np.array(s["calibration"]["unit_factor"], dtype=float)
    assert s["calibration"]["object"] == {"M": 5.0, "B": 4.5, "K": 5.0} and np.all(factor > 0)
    scale = folders.load_checkpoint(tmp_path / "run" / "checkpoint.pt")["sim"]["kinematics"]["scale"].numpy()
    np.testing.assert_allclose(scale, factor, rtol=1e-12)
    assert all({"rel_residual", "mix_residual"} <= set(r["psi_fit"]["K"]) for r in s["per_seed"])
    r = cli("eval", tmp_path / "run", "--object", "u1=3.3,4.4,6.6", "--out", tmp_path / "eval", "--quiet")
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "eval" / "summary.json").read_text())["calibration"] == s["calibration"]
    r = cli("train", "estimation-arm-history-structured", *short, "--set", "calibration=none",
                "--out", tmp_path / "none")
    assert r.returncode == 0, r.stderr
    assert "calibration" not in json.loads((tmp_path / "none" / "summary.json").read_text())
    scale = folders.load_checkpoint(tmp_path / "none" / "checkpoint.pt")["sim"]["kinematics"]["scale"].numpy()
    assert np.all(scale == 1.0)
