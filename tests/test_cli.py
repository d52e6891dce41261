"""The `manip` command: verify, simulate, and one-line errors with exit 2."""
import json

import numpy as np
import pytest

from manip.physics.verify import PSI_KEYS


def test_verify_json_meets_tolerances(cli, tmp_path):
    r = cli("verify", "--states", 300, "--seed", 3, "--json", cwd=tmp_path)  # from another folder
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    for key in ("cart_max_rel_err", "arm_payload_max_rel_err", "arm_full_max_rel_err"):
        assert out[key] <= 1e-9
    assert set(out["printed_max_abs_diff"]) == set(PSI_KEYS)
    wrong = {k for k, v in out["printed_max_abs_diff"].items() if v > 1e-9}
    assert wrong == {"psi12", "psi22", "psi31", "psi32"}


def test_verify_table(cli):
    r = cli("verify", "--states", 50)
    assert r.returncode == 0 and "(b) arm: payload torque" in r.stdout and "psi32 (eqn 17)" in r.stdout


def test_simulate_writes_run_folder_and_is_reproducible(cli, tmp_path):
    args = ["simulate", "--model", "arm", "--object", "alpha", "--object", "heavy=9,0.5,0", "--seconds", 2.5,
            "--seed", 4]
    r1, r2 = cli(*args, "--out", tmp_path / "a"), cli(*args, "--out", tmp_path / "b")
    assert r1.returncode == 0 and r2.returncode == 0, r1.stderr + r2.stderr
    run = tmp_path / "a"
    assert {p.name for p in run.iterdir()} == {"config.json", "seeds.json", "signals.npz", "summary.json", "fig3.png"}
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["model"] == "arm" and cfg["seconds"] == 2.5 and cfg["objects"][1] == {
        "name": "heavy", "M": 9.0, "B": 0.5, "K": 0.0, "cue": 1}
    assert json.loads((run / "seeds.json").read_text())["root_seed"] == 4
    with np.load(run / "signals.npz") as a, np.load(tmp_path / "b" / "signals.npz") as b:
        assert a["desired"].shape == (1250, 2, 3) and a["u_fb"].shape == (1250, 2)
        assert list(np.unique(a["obj"])) == [0, 1] and a["obj"][499] == 0 and a["obj"][500] == 1
        for k in a.files:
            np.testing.assert_array_equal(a[k], b[k])
    assert not list(tmp_path.glob(".*partial*"))


@pytest.mark.parametrize("args,needle", [
    (["simulate", "--object", "alpha=0,1,1"], "M=0.0, expected finite and > 0"),
    (["simulate", "--object", "alpha=1,nan,1"], "B=nan"),
    (["simulate", "--object", "alpha=1,2"], "expected NAME=M,B,K"),
    (["simulate", "--object", "delta"], "unknown object 'delta'"),
    (["simulate", "--object", "alpha", "--model", "tank"], "unknown model 'tank'"),
    (["simulate", "--object", "alpha", "--seconds", "-1"], "expected a finite number > 0"),
    (["simulate", "--object", "alpha", "--seconds", "nan"], "expected a finite number > 0"),
    (["simulate", "--object", "alpha", "--model-file", "missing.xml"], "cannot be read as MJCF"),
    (["verify", "--states", "0"], "expected an integer >= 1"),
    (["verify", "--bogus"], "unrecognized arguments"),
    (["frobnicate"], "invalid choice"),
    *((["train", "estimation-arm", "--set", f"sensor_noise={v}"], "sensor_noise=")
      for v in ("realistic:-1", "realistic:nan", "encoder:x", "sonar")),
    (["train", "estimation-arm", "--set", "sensor_delay=0.003"], "whole number of 2 ms steps"),
    (["train", "estimation-arm", "--set", "model_error=2"], "model_error=2.0"),
    (["train", "estimation-arm", "--set", "evidence=magic"], "evidence 'magic'"),
])
def test_bad_input_one_line_exit_2(cli, tmp_path, args, needle):
    r = cli(*args, "--out", tmp_path / "run") if args[0] in ("simulate", "train") else cli(*args)
    assert r.returncode == 2
    assert needle in r.stderr and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert not (tmp_path / "run").exists()


def test_existing_run_folder_is_never_overwritten(cli, tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    r = cli("simulate", "--object", "alpha", "--seconds", 1, "--out", out)
    assert r.returncode == 2 and "already exists" in r.stderr
    assert [p.name for p in out.iterdir()] == ["keep.txt"]


def test_bench_json_has_every_figure(cli):
    r = cli("bench", "--quick", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    for key in ("physics_us_per_step", "train_us_per_step", "naive_us_per_step", "arm_us_per_step", "render_fps",
                "warmup_seconds", "ratio_train_to_physics", "vector_env_us_per_env_step", "sync_env_us_per_env_step",
                "vector_env_floor_us_per_env_step", "protocol_overhead_us_per_sample",
                "protocol_overhead_us_per_sample_1_seed"):
        assert out[key] > 0, key
    assert set(out["train_us_per_seed_step"]) == {"16", "64", "256"}
    for model in ("cart", "arm"):
        assert set(out[f"floor_{model}_us_per_seed_step"]) == {"16", "32", "64", "256"}
        assert all(v > 0 for v in out[f"floor_{model}_us_per_seed_step"].values())
        sp = out["floor_spread_us_per_seed_step"][model]  # the floor's spread alone, and on every core at once
        assert 0 < sp["best"] <= sp["median"] <= sp["worst"] and len(sp["all_cores_best"]) == out["threads"]
        np.testing.assert_allclose(out["floor_two_core_slowdown"][model],
                                   np.median(sp["all_cores_best"]) / sp["best"])
    for name, loop in out["loops_against_floor"].items():  # the breakdown adds up to the ratio's numerator
        floor = loop["floor_us_per_seed_step"]
        assert floor == out[f"floor_{loop['model']}_us_per_seed_step"].get(str(loop["floor_seeds"]), floor)
        np.testing.assert_allclose(sum(loop["breakdown_us_per_core"].values()),
                                   out["threads"] * loop["us_per_seed_step"])
        np.testing.assert_allclose(loop["ratio_per_core"], out["threads"] * loop["us_per_seed_step"] / floor)
        assert loop["ratio_one_thread"] > 0
    np.testing.assert_allclose(out["ratio_train_to_physics"], out["train_us_per_step"] / out["physics_us_per_step"])
    np.testing.assert_allclose(out["ratio_vector_env_to_floor"],
                               out["vector_env_us_per_env_step"] / out["vector_env_floor_us_per_env_step"])
