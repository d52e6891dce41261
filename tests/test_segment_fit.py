"""The output-error fit of a segment on the structured experts (manip.learned_psi.segment_fit): its
replay is MuJoCo's arm holding the payload when the experts are exact, its fit recovers the payload
and the start state, and the segment it fits is the one since the detected switch."""
import dataclasses

import numpy as np
import pytest

from manip.errors import InputError
from manip.learned_psi import segment_fit
from manip.learned_psi.experts import KinematicExperts
from manip.physics import twolink
from manip.physics.dynamics import body_of
from manip.physics.plant import Plant
from manip.runs import folders
from manip.scheme2 import EXPERIMENTS
from manip.scheme2.loop import LOG_HEAD, Scheme2, kinematics_arrays
from manip.study import learned_psi


def _exact_hold(T=80):
    """Two seeds of MuJoCo's arm holding payloads p under sinusoidal commands: (kin, body, dt, p, Segment)."""
    plant = Plant("arm", 2)
    arm = twolink.arm_params(plant.model)
    k = KinematicExperts(2, 4, [0.3, 1.2], [0.3, 0.3], True).init_([np.random.default_rng(i) for i in range(2)])
    kin = kinematics_arrays(k.exact_(arm.l1, arm.l2), 2, 2)
    p = np.array([[8.0, 3.0, 1.0], [2.0, 3.0, 7.0]])
    plant.set_payloads(p)
    plant.reset(np.array([[0.3, 1.2], [0.5, 0.9]]), np.array([[0.4, -0.6], [-1.0, 0.5]]))
    q0, v0 = plant.qpos.copy(), plant.qvel.copy()
    t = np.arange(T)[None, :, None] * plant.dt
    u = 2.0 * np.sin(7.0 * t + np.array([[[0.0, 1.0]], [[2.0, 3.0]]]))  # (N, T, nd) [N m]
    y = np.empty_like(u)
    for i in range(T):
        plant.step(u[:, i])
        y[:, i] = plant.qpos
    return kin, body_of("arm", arm), plant.dt, p, segment_fit.Segment(u, y, np.full(2, T), q0, v0)


def test_the_replay_is_mujocos_with_exact_experts_and_the_fit_recovers_payload_and_start():
    kin, body, dt, p, seg = _exact_hold()
    out = np.zeros((2, 2, seg.u.shape[1], 2))
    z = np.concatenate([p, seg.q0, seg.v0], 1)
    segment_fit.replay(kin, body, dt, np.stack([z, z * [1.1, 1, 1, 1, 1, 1, 1]], 1), seg.u, seg.n, out)
    np.testing.assert_allclose(out[:, 0], seg.y, rtol=0, atol=1e-12)
    assert np.abs(out[:, 1] - seg.y).max() > 1e-5  # a wrong mass does not replay
    start = seg._replace(q0=seg.q0 + 1e-4, v0=seg.v0 - 1e-2)
    np.testing.assert_allclose(segment_fit.fit(kin=kin, body=body, dt=dt, p0=p * 1.3, seg=start), p, rtol=1e-6)


def test_a_short_or_broken_segment_keeps_the_start_and_bad_input_is_refused():
    kin, body, dt, p, seg = _exact_hold(T=40)
    short = seg._replace(n=np.array([segment_fit.MIN_SAMPLES - 1, 40]))
    y = seg.y.copy()
    y[1, 3] = np.nan
    got = segment_fit.fit(kin=kin, body=body, dt=dt, p0=p * 1.2, seg=short._replace(y=y))
    np.testing.assert_array_equal(got, p * 1.2)
    with pytest.raises(InputError, match="p0"):
        segment_fit.fit(kin=kin, body=body, dt=dt, p0=p[:1], seg=seg)
    with pytest.raises(InputError, match="dt"):
        segment_fit.fit(kin=kin, body=body, dt=0.0, p0=p, seg=seg)


def test_the_segment_runs_from_the_detected_switch_to_the_last_sample_before_the_probe():
    N, T, nd = 3, 20, 2
    log = np.arange(N * T * nd * 4, dtype=float).reshape(N, T, nd, 4)
    age = np.tile(np.arange(T) - 5, (N, 1))  # seed 0: the segment began at sample 5
    age[1] = np.arange(T) + 4                # seed 1: before the epoch's first sample
    age[2, :] = -1                           # seed 2: no segment yet
    seg = segment_fit.segment_before(log, age, probe=13, delay=1)  # the last completed sample: 11
    np.testing.assert_array_equal(seg.n, [6, 11, 0])
    np.testing.assert_array_equal(seg.u[0, :6], log[0, 5:11, :, 3])
    np.testing.assert_array_equal(seg.y[0, :6], log[0, 6:12, :, 2])
    assert np.isnan(seg.u[0, 6:]).all() and np.isnan(seg.y[2]).all()  # past a seed's samples: none
    np.testing.assert_array_equal(seg.q0[1], log[1, 0, :, 2])
    np.testing.assert_array_equal(seg.v0[0], log[0, 5, :, 1])
    with pytest.raises(InputError, match="probe"):
        segment_fit.segment_before(log, age, probe=1, delay=0)


def test_the_segment_fit_is_the_structured_runs_and_auto_means_under_white_q_noise():
    base = EXPERIMENTS["estimation-arm-history-structured"]
    assert not dataclasses.replace(base, segment_fit="auto").resolved().fits_segment
    assert dataclasses.replace(base, segment_fit="auto", sensor_noise="realistic").resolved().fits_segment
    assert not dataclasses.replace(base, segment_fit="auto", sensor_noise="encoder").resolved().fits_segment
    assert not dataclasses.replace(EXPERIMENTS["estimation-arm-history"], segment_fit="auto",
                                   sensor_noise="realistic").resolved().fits_segment
    with pytest.raises(InputError, match="segment_fit=output-error"):
        dataclasses.replace(EXPERIMENTS["estimation-arm-history"], segment_fit="output-error").resolved()
    with pytest.raises(InputError, match="segment_fit 'on'"):
        dataclasses.replace(base, segment_fit="on").resolved()


def _summary(k_net: float, k_fit: float | None) -> dict:
    """A structured run's summary.json under realistic sensing: two seeds, one in-range object, its
    K 0.5 s after a switch k_net off by the network and k_fit by the segment's fit (None: no fit)."""
    est = {"M": 0.001, "B": 0.01, "K": k_net}
    test = {"object": "gamma", "in_range": True, "error_vs_time": {"0.5": est}, "recognition_time": 0.1,
            "rmse_feedback_only": 20.0, "rmse_learned": 1.0,
            **({"output_error_fit": {"0.5": {**est, "K": k_fit}}} if k_fit is not None else {})}
    fit = {p: {"rel_residual": 0.001, "mix_residual": 0.001} for p in "MBK"}
    return {"psi": "structured", "status": "complete", "estimate": "MBK", "sensor_noise": "realistic",
            "estimator": "history", "experiment": "estimation-arm-history-structured", "model": "arm",
            "sim_seconds": 1.0, "calibration": {"object": {"M": 5, "B": 4.5, "K": 5}, "seconds": 10},
            "per_seed": [{"status": "ok", "test": [test], "psi_fit": fit} for _ in range(2)]}


def test_the_learned_psi_verdict_judges_the_segments_fit_where_the_run_made_one(tmp_path):
    for k_net, k_fit, verdict in ((0.10, 0.04, "holds with structure"), (0.04, 0.10, "does not hold"),
                                  (0.10, None, "does not hold")):
        md, (_, said) = learned_psi.section([(tmp_path / "run", _summary(k_net, k_fit), {})], tmp_path)
        assert verdict in said
        row = next(line for line in md if line.startswith("| `run`"))
        assert ("4 %" in row) == (k_fit is not None or k_net == 0.04)



def test_the_log_keeps_the_epoch_befores_last_samples_and_completes_them():
    """A structured run's log of measured samples starts with the last LOG_HEAD samples of the epoch
    before, the one completed only in this epoch included, so that a segment reaching back across
    the switch reads contiguous samples; epoch_log is this epoch's own rows."""
    cfg = dataclasses.replace(EXPERIMENTS["estimation-arm-history-structured"], sensor_noise="realistic",
                              sensor_delay=0.004).resolved()
    sim = Scheme2(cfg, folders.seed_sequences(0, 2)[0], threads=1)
    payloads = np.tile(cfg.payload_row(cfg.test_objects[0]), (2, 1))
    sim.run_epoch(payloads, sim.traj.sample(100), learn=False)
    first = sim.epoch_log()
    assert first.shape == (2, 100, 2, 4) and np.isnan(first[:, -3:]).all() and np.isfinite(first[:, 2:-3]).all()
    sim.run_epoch(payloads, sim.traj.sample(100), learn=False)
    head = sim.log[:, :LOG_HEAD]
    np.testing.assert_array_equal(head[:, :-3], first[:, -LOG_HEAD:-3])
    assert np.isfinite(head[:, -3:]).all()  # the delay's 2 samples and the last: completed in this epoch
    assert (np.diff(sim.age[:, LOG_HEAD - 4:LOG_HEAD + 4], axis=1) == 1).all()  # one segment across the boundary


def test_a_replay_that_blows_up_stops_its_seed_quietly(recwarn):
    """A seed whose replay overflows (commands of 1e300 N m) keeps its best iterate, finite, and
    nothing warns; the other seed fits as before."""
    kin, body, dt, p, seg = _exact_hold()
    u = seg.u.copy()
    u[0] = 1e300
    got = segment_fit.fit(kin=kin, body=body, dt=dt, p0=p * 1.1, seg=seg._replace(u=u))
    assert np.isfinite(got).all() and not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]
    np.testing.assert_allclose(got[1], p[1], rtol=1e-6)
