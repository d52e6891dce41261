"""Objects with shape in scheme 2 (estimate=rigid): the six linear parameters M, M cx, M cy, I, B,
K estimated, errors reported as M, B, K, I relative and cx, cy in metres."""
import dataclasses
import json

import numpy as np
import pytest

from manip.estimators import recognition
from manip.physics.payloads import Payload
from manip.runs import folders
from manip.scheme2 import EXPERIMENTS, train
from manip.scheme2.loop import Scheme2

A = Payload("a", 3.0, 2.0, 5.0, cx=0.05, cy=-0.03, I_com=3.0 * 0.06**2)
B = Payload("b", 6.0, 5.0, 2.0, cx=-0.04, cy=0.06, I_com=6.0 * 0.09**2)


def test_rigid_error_reports_relative_parameters_and_the_centre_of_mass_in_metres():
    true = np.array(recognition.rigid_reported(np.array(A.rigid_params)))
    np.testing.assert_allclose(true, [A.M, A.B, A.K, A.I, A.cx, A.cy])
    est = np.array(A.rigid_params) * np.array([1.1, 1.0, 0.5, 1.0, 1.0, 1.0])  # M +10 %, M cy halved
    err = recognition.rigid_error(est[None, None], true[None])[0, 0]
    cx_hat, cy_hat = A.M * A.cx / (1.1 * A.M), 0.5 * A.M * A.cy / (1.1 * A.M)
    np.testing.assert_allclose(err, [0.1, 0, 0, 0, abs(cx_hat - A.cx), abs(cy_hat - A.cy)], atol=1e-12)


@pytest.mark.parametrize("rung,tol", [("least-squares", 1e-4), ("window-fit", 1e-4), ("true", 0.0)])
def test_a_rigid_payload_is_found_exactly_without_noise(rung, tol):
    """Held after a switch, noise-free: least squares over 50 ms and the weak form's fit over the
    segment (four weights: eight equations for six parameters) give every parameter."""
    cfg = dataclasses.replace(EXPERIMENTS["estimation-arm-rigid"], estimator=rung, seeds=2, threads=1,
                              test_objects=(A, B)).resolved()
    sim = Scheme2(cfg, folders.seed_sequences(0, cfg.seeds)[0])
    sim.start_test_pass(cfg.seed)
    for obj in (A, B):
        sim.run_epoch(np.tile(cfg.payload_row(obj), (sim.n, 1)), sim.test_traj.sample(300), learn=False,
                      noise_rngs=sim.test_noise_rngs)
    true = np.array([B.M, B.B, B.K, B.I, B.cx, B.cy])
    err = recognition.rigid_error(sim.p_hat(), np.tile(true, (sim.n, 1)))  # (N, T, 6)
    assert (sim.status[:, 0] == 1).all()
    assert err[:, -1].max() <= tol, err[:, -1]  # 0.6 s after the switch


def test_a_rigid_run_reports_shape_and_the_1_s_probe(tmp_path):
    far = Payload("far", 4.0, 3.0, 3.0, cx=0.12, cy=0.0, I_com=0.02)
    cfg = dataclasses.replace(EXPERIMENTS["estimation-arm-rigid"], seeds=1, test_holds=1, threads=1,
                              test_objects=(Payload("a", 3, 2, 5, cx=0.05, cy=-0.03, I_com=0.0108), far))
    out = train(cfg, tmp_path / "run", quiet=True)
    s = json.loads((out / "summary.json").read_text())
    assert s["params"] == ["M", "B", "K", "I", "cx", "cy"] and s["estimate"] == "rigid"
    assert s["objects"]["a"] == {"M": 3.0, "B": 2.0, "K": 5.0, "cx": 0.05, "cy": -0.03, "I_com": 0.0108}
    tests = {t["object"]: t for t in s["per_seed"][0]["test"]}
    assert tests["a"]["in_range"] and not tests["far"]["in_range"]  # cx 0.12 m is outside +-0.08 m
    a = tests["a"]
    assert a["true"] == pytest.approx({"M": 3.0, "B": 2.0, "K": 5.0, "I": 0.0108 + 3 * (0.05**2 + 0.03**2),
                                       "cx": 0.05, "cy": -0.03})
    assert set(a["error_vs_time"]) == {"0", "0.05", "0.1", "0.25", "0.5", "1", "end"}  # 1.5 s holds
    assert a["error_vs_time"]["1"]["cx"] < 1e-4 and a["error_vs_time"]["1"]["I"] < 1e-3
    written = json.loads((out / "config.json").read_text())
    assert written["test_objects"][0]["I_com"] == 0.0108  # the shape recorded; point masses record none


@pytest.mark.parametrize("args,needle", [
    (["estimation-arm-rigid", "--object", "x=3,2,5,0,0,-0.1"], "I_com"),
    (["estimation-arm-rigid", "--object", "x=3,2,5,0.01"], "six"),
    (["estimation-arm", "--object", "x=3,2,5,0.01,0,0.01", "--object", "y=2,2,2"], "needs estimate=rigid"),
    (["estimation-arm-rigid", "--object", "x=3,2,5,0,0,nan"], "I_com"),
    (["estimation-arm-rigid", "--set", "estimator=adaptive"], "estimate=rigid"),
    (["estimation-cart", "--set", "estimate=rigid"], "estimate=rigid"),
])
def test_impossible_or_unsupported_shapes_are_one_line_and_exit_2(cli, tmp_path, args, needle):
    r = cli("train", *args, "--seeds", 1, "--out", tmp_path / "bad")
    assert r.returncode == 2 and needle in r.stderr and not (tmp_path / "bad").exists(), r.stderr
