"""Scheme-1 run folders: resume equals uninterrupted, interruption, eval, CLI options."""
import dataclasses
import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import torch

from manip.physics.payloads import object_set
from manip.physics.retina import CUES, POSITIONS, retina_image
from manip.runs import folders
from manip.scheme1 import EXPERIMENTS, GatingConfig, train
from manip.scheme1.loop import Scheme1
from manip.scheme1.summary import feedback_alone

TINY = dict(seeds=2, sim_seconds=12.0, test_seconds=4.0, metric_every=2.0, trace_seconds=2.0, checkpoint_every=5.0)


def _final(run):
    ck = torch.load(run / "checkpoint.pt", weights_only=True)
    summary = json.loads((run / "summary.json").read_text())
    summary.pop("wall_seconds"), summary.pop("setup_seconds")
    with np.load(run / "metrics.npz") as z:
        metrics = {k: z[k] for k in z.files}
    return ck, summary, metrics


def _assert_same_run(a, b):
    (ca, sa, ma), (cb, sb, mb) = _final(a), _final(b)
    assert sa == sb
    for k in ma:
        np.testing.assert_array_equal(ma[k], mb[k])
    for part in ("gate", "experts"):
        for k, v in ca["sim"][part].items():
            assert torch.equal(v, cb["sim"][part][k]), k
    for k in ("qpos", "qvel", "qacc", "soma", "traj_state", "status"):
        assert torch.equal(ca["sim"][k], cb["sim"][k]), k


def test_resume_equals_uninterrupted(tmp_path):
    cfg = dataclasses.replace(GatingConfig(), **TINY)
    full = train(cfg, tmp_path / "full", quiet=True)
    part = train(cfg, tmp_path / "part", stop_after_epochs=7, quiet=True)  # stops as SIGINT would
    partial = json.loads((part / "summary.json").read_text())
    assert partial["status"] == "interrupted" and partial["sim_seconds"] == 7.0
    train(resume=part, quiet=True)
    _assert_same_run(full, part)


def test_sigint_writes_valid_partial_run_and_resume_completes(tmp_path, cli):
    out = tmp_path / "run"
    opts = ["--seeds", "2", "--sim-seconds", "1000", "--set", "test_seconds=4", "--set", "checkpoint_every=100",
            "--quiet"]
    proc = subprocess.Popen([sys.executable, "-m", "manip", "train", "gating-somatic", *opts, "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while not (out / "checkpoint.pt").exists() and time.time() < deadline:  # in the learning loop now
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and 0 < summary["sim_seconds"] < 1000
    assert {"config.json", "seeds.json", "checkpoint.pt", "metrics.npz",
            "summary.json"} <= {p.name for p in out.iterdir()}
    r = cli("train", "--resume", out, "--quiet")
    assert r.returncode == 0, r.stderr
    assert json.loads((out / "summary.json").read_text())["status"] == "complete"
    ref = cli("train", "gating-somatic", *opts, "--out", tmp_path / "ref")
    assert ref.returncode == 0, ref.stderr
    _assert_same_run(out, tmp_path / "ref")


def test_cli_tiny_run_writes_valid_run_folder_and_eval(cli, tmp_path):
    out = tmp_path / "run"
    r = cli("train", "gating-both", "--seeds", 2, "--seed", 3, "--sim-seconds", 6, "--set", "test_seconds=3",
            "--set", "trace_seconds=2", "--set", "sigma=0.9", "--out", out, "--quiet")
    assert r.returncode == 0, r.stderr
    files = {p.name for p in out.iterdir()}
    assert {"config.json", "seeds.json", "checkpoint.pt", "metrics.npz", "summary.json", "trace_learn.npz",
            "trace_test.npz", "fig3.png", "fig4.png", "fig5.png", "fig10.png", "fig11.png"} <= files
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["sigma"] == 0.9 and cfg["hidden"] == 50 and cfg["gate_input"] == "both" and cfg["git_commit"] is not None
    s = json.loads((out / "summary.json").read_text())
    assert s["experiment"] == "gating-both" and s["seeds"] == [0, 1] and s["sim_seconds"] == 6.0
    assert set(s["objects"]) == {"alpha", "beta*", "gamma"} and s["objects"]["beta*"] == {"M": 5.0, "B": 7.0, "K": 4.0}
    for row in s["per_seed"]:
        assert row["status"] == "ok" and np.shape(row["expert_weights"]) == (3, 3)
        assert all(len(g) == 3 and abs(sum(g) - 1) < 1e-9 for g in row["gating_mean"].values())
        assert row["ufb_ms_start"] > 0 and row["ufb_ms_end"] > 0
    ck = torch.load(out / "checkpoint.pt", weights_only=True)
    assert ck["sim"]["step_count"] == 9 * 500 and json.loads(ck["config"])["seed"] == 3
    r = cli("eval", out, "--object", "soft=2,1,0.5", "--object", "hard=3,0,9", "--test-seconds", 2, "--quiet")
    assert r.returncode == 0, r.stderr
    e = json.loads((out / "eval-custom" / "summary.json").read_text())
    assert e["evaluated_on"] == "custom" and set(e["objects"]) == {"soft", "hard"}
    assert all("goes_to_nearest" in row["assessment"] for row in e["per_seed"])
    assert (out / "eval-custom" / "fig6.png").exists()


@pytest.mark.parametrize("args,needle", [
    (["train", "gating-nothing"], "unknown experiment 'gating-nothing'"),
    (["train", "gating-somatic", "--set", "sigmaa=1"], "unknown field"),
    (["train", "gating-somatic", "--set", "sigma=abc"], "expected float"),
    (["train", "gating-somatic", "--set", "sigma=-1"], "sigma=-1.0: expected > 0"),
    (["train", "gating-somatic", "--set", "gate_input=smell"], "gate_input 'smell'"),
    (["train", "gating-somatic", "--seeds", "0"], "expected an integer >= 1"),
    (["train", "gating-visual", "--object", "a=1,1,1", "--object", "b=2,2,2", "--object", "c=3,3,3",
      "--object", "d=4,4,4"], "there are 3 cues"),
    (["train", "--resume", "nowhere"], "is this a run folder"),
    (["eval", "nowhere"], "is this a run folder"),
])
def test_train_bad_input_one_line_exit_2(cli, tmp_path, args, needle):
    r = cli(*args, "--out", tmp_path / "run") if args[1] != "--resume" and args[0] != "eval" else cli(*args)
    assert r.returncode == 2, r.stderr
    assert needle in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "run").exists()


def test_retina_cues_and_positions():
    images = {(c, p): retina_image(c, p) for c in range(len(CUES)) for p in range(len(POSITIONS))}
    assert len({v.tobytes() for v in images.values()}) == len(CUES) * len(POSITIONS)  # all distinct
    for (c, p), img in images.items():
        assert img.shape == (16,) and set(np.unique(img)) <= {0.0, 1.0}
        assert img.sum() == CUES[c].sum()
        r, q = POSITIONS[p]
        np.testing.assert_array_equal(img.reshape(4, 4)[r : r + 3, q : q + 3], CUES[c])
    fig8, fig10 = object_set("fig8"), object_set("fig10")
    assert fig8[0].params == fig8[1].params and fig8[0].cue != fig8[1].cue   # alpha, alpha*: physics, not cue
    assert fig10[0].params != fig10[1].params and fig10[0].cue == fig10[1].cue  # alpha, beta*: cue, not physics


def test_feedback_alone_replays_the_learning_phase_with_no_feedforward():
    """Section 6.2's reference sees the trajectories and objects the learning phase sees, with u_ff = 0."""
    cfg = GatingConfig(seeds=3, sim_seconds=3.0, test_seconds=1.0).resolved()
    learner = Scheme1(cfg, folders.seed_sequences(cfg.seed, cfg.seeds)[0])
    drawn = [learner.run_epoch(cfg.objects, learn=True) for _ in range(3)]
    ufb, rmse = feedback_alone(cfg, epochs=3)
    replay = Scheme1(cfg, folders.seed_sequences(cfg.seed, cfg.seeds)[0])
    with torch.no_grad():
        replay.experts.W.zero_()
    sq = np.zeros(3)
    for obj, xd in drawn:
        obj2, xd2 = replay.run_epoch(cfg.objects, learn=False)
        np.testing.assert_array_equal(obj2, obj)
        np.testing.assert_array_equal(xd2, xd)
        assert not replay.trace[:, :, 0].any()  # u_ff = 0: feedback alone
        sq += ((xd[:, :, 2] - replay.trace[:, :, 2]) ** 2).mean(1)
    np.testing.assert_allclose(rmse, np.sqrt(sq / 3), rtol=1e-12)
    assert np.all(ufb > 0)


def test_feedback_alone_of_a_single_network_has_no_feedforward():
    cfg = dataclasses.replace(EXPERIMENTS["monolithic-somatic"], seeds=2, sim_seconds=2.0).resolved()
    ufb, _ = feedback_alone(cfg, epochs=2)
    modular = dataclasses.replace(cfg, network="modular", hidden=30, n_experts=3).resolved()
    np.testing.assert_array_equal(ufb, feedback_alone(modular, epochs=2)[0])  # the same plant, u_ff = 0
