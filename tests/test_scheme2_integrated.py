"""Section 7's integrated scheme: the object classes, the class-changing test schedule, the
visual prior's label-free learning, and in the compiled loop the look's prior at a change of cue,
the prior alone (evidence=off), and the switch detector ending a misleading prior."""
import dataclasses
import json

import numpy as np
import pytest

from manip.errors import InputError
from manip.estimators import recognition, weakform
from manip.integrated.look import VisualPrior, image
from manip.physics.payloads import CLASS_SETS, class_set, class_test_objects
from manip.physics.retina import CUES, UNKNOWN_CUE
from manip.runs import folders
from manip.scheme2.config import EXPERIMENTS, PARAMS
from manip.scheme2.loop import Scheme2
from manip.scheme2.record import shown_cue
from manip.study import integrated


def _cfg(name="integrated-arm", **kw):
    return dataclasses.replace(EXPERIMENTS[name], **kw).resolved()


@pytest.mark.parametrize("model", ["arm", "cart"])
def test_classes_lie_in_the_ranges_and_their_test_objects_are_off_the_means_with_their_cues(model):
    cfg = _cfg(f"integrated-{model}")
    classes = class_set(model)
    assert len(classes) >= 3 and UNKNOWN_CUE not in {c for _, _, c in classes} and UNKNOWN_CUE < len(CUES)
    objs = class_test_objects(model)
    for name, mean, cue in classes:
        mine = [o for o in objs if o.name.startswith(name + "-")]
        assert len(mine) >= 2 and all(o.cue == cue for o in mine)
        for o in mine:
            for j, p in enumerate(PARAMS):
                lo, hi = cfg.ranges()[j]
                assert lo <= getattr(o, p) <= hi
                if mean[j]:
                    assert abs(getattr(o, p) / mean[j] - 1) == pytest.approx(0.06)
    with pytest.raises(InputError, match="class_box"):
        _cfg(f"integrated-{model}", class_box=0.6)


def test_the_test_schedule_changes_class_at_every_switch():
    groups = [0, 0, 1, 1, 2, 2]
    for seed in range(20):
        seq = recognition.hold_sequence(6, 4, seed, groups)
        cls = np.array(groups)[seq]
        assert (cls[1:] != cls[:-1]).all()
        assert sorted(np.bincount(seq[1:])) == [4] * 6
    np.testing.assert_array_equal(recognition.hold_sequence(6, 4, 3, groups),
                                  recognition.hold_sequence(6, 4, 3, groups))
    with pytest.raises(ValueError, match="classes"):
        recognition.hold_sequence(4, 2, 0, [0, 0, 0, 1])


def test_misleading_and_unknown_cues_are_the_next_class_and_the_unused_pattern():
    cfg = _cfg()
    cues = [c for _, _, c in class_set("arm")]
    for o in cfg.test_objects:
        assert shown_cue(cfg, o) == o.cue
        assert shown_cue(dataclasses.replace(cfg, cue_shown="next"), o) == cues[(cues.index(o.cue) + 1) % len(cues)]
        assert shown_cue(dataclasses.replace(cfg, cue_shown="unknown"), o) == UNKNOWN_CUE


@pytest.mark.parametrize("kw, match", [(dict(cue="on", estimator="network"), "cue=on"),
                                       (dict(cue="off", evidence="off"), "evidence=off"),
                                       (dict(cue="maybe"), "cue"), (dict(cue_shown="all"), "cue_shown"),
                                       (dict(modules=2), "modules"), (dict(classes="zoo"), "class set")])
def test_bad_section_7_settings_are_refused(kw, match):
    with pytest.raises(InputError, match=match):
        _cfg(**kw)


@pytest.mark.parametrize("model", sorted(CLASS_SETS))
def test_the_visual_prior_learns_each_class_from_unlabelled_estimates(model):
    """Targets: each hold's object, drawn in its class's box, with 1 % noise (what the somatic
    evidence gives at the end of a hold); no class labels reach the learner."""
    cfg = _cfg(f"integrated-{model}")
    classes, est = class_set(model), cfg.est_index
    n, rng = 8, np.random.default_rng(1)
    vp = VisualPrior(n, cfg.modules, cfg.ranges()[est], [np.random.default_rng(i) for i in range(n)])
    for h in range(1500):
        k = rng.integers(len(classes), size=n)
        mean = np.array([classes[i][1] for i in k])[:, est]
        target = mean * (1 + 0.08 * (2 * rng.random(mean.shape) - 1)) * (1 + 0.01 * rng.standard_normal(mean.shape))
        vp.learn(np.array([image(classes[i][2], h) for i in k]), target, 0.05 * 0.1 ** (h / 1500), 0.5,
                 np.arange(n) != 7 if h < 50 else np.ones(n, dtype=bool))  # seed 7 sees no target at first
    for _, mean, cue in classes:
        for pos in range(4):
            m, var = vp.prior(np.tile(image(cue, pos), (n, 1)))
            np.testing.assert_allclose(m, np.tile(np.array(mean)[est], (n, 1)), rtol=0.03)
            # the spread of a box of +-8 %: sd 4.6 % of the mean, with the targets' 1 %
            np.testing.assert_allclose(np.sqrt(var) / np.array(mean)[est], 0.047, rtol=0.3)


def test_the_moment_matched_prior_of_an_even_gate_spans_the_modules():
    vp = VisualPrior(1, 2, np.array([[1.0, 9.0]]), [np.random.default_rng(0)])
    vp.W[:] = 0.0
    vp.mu[0, :, 0], vp.var[0, :, 0] = (2.0, 8.0), (0.01, 0.04)
    mean, var = vp.prior(image(UNKNOWN_CUE, 0)[None])
    assert mean[0, 0] == pytest.approx(5.0) and var[0, 0] == pytest.approx(0.025 + 9.0)


def _sim(cfg, n=2):
    """A sim whose visual prior knows the classes: module j is class j, and the gate says so."""
    sim = Scheme2(cfg, folders.seed_sequences(0, n)[0], threads=1)
    classes = class_set(cfg.classes)
    which = {tuple(image(cue, pos)): j for j, (_, _, cue) in enumerate(classes) for pos in range(4)}
    for j, (_, mean, _) in enumerate(classes):
        mu = np.array(mean)[cfg.est_index]  # the spread of the class's box: sd 4.6 % of its mean
        sim.visual.mu[:, j], sim.visual.var[:, j], sim.visual.used[:, j] = mu, (0.046 * mu) ** 2, True
    sim.visual.gate = lambda img: np.eye(cfg.modules)[[which[tuple(x)] for x in img]]
    sim.ev.theta[:, 1] = -60.0  # no carried evidence: the estimate at a switch is the prior's alone
    return sim


def _hold(sim, obj, cue, learn=False, seconds=0.6):
    payloads = np.tile(obj.params, (sim.n, 1))
    sim.run_epoch(payloads, sim.traj.sample(int(round(seconds / sim.dt))), learn=learn, cues=np.full(sim.n, cue))
    return sim.p_hat()


def test_a_change_of_cue_puts_the_classes_prior_in_force_at_the_first_sample_and_restarts_the_evidence():
    cfg = _cfg()
    sim = _sim(cfg)
    objs = {o.name: o for o in cfg.test_objects}
    _hold(sim, objs["sponge-a"], 0)
    sim.see(np.full(2, 0))  # the same cue: nothing announced
    first = sim.seg.first[:, 0].copy()
    assert (first < sim.step_count - sim.k_reset).all()
    sim.see(np.full(2, 1))  # a change of cue: the segment restarts at the next sample, with no evidence yet
    assert (sim.seg.first[:, 0] == sim.step_count - sim.k_reset).all() and (sim.seg.first[:, 1] == first).all()
    assert not sim.seg.items[:, weakform.SEGMENT].any() and (sim.look.on == 1).all()
    sim.last_cue[:] = 0
    est = _hold(sim, objs["bottle-b"], 1)
    np.testing.assert_allclose(est[:, 0], np.tile(class_set("arm")[1][1], (2, 1)), rtol=1e-6)
    # the evidence then moves the estimate from the class mean toward the object
    true = np.array(objs["bottle-b"].params)
    assert (np.abs(est[:, -1] / true - 1).max(axis=1) < np.abs(est[:, 0] / true - 1).max(axis=1)).all()


def test_evidence_off_tests_on_the_prior_alone():
    sim = _sim(_cfg(evidence="off"))
    obj = sim.cfg.test_objects[0]
    est = _hold(sim, obj, obj.cue)
    np.testing.assert_allclose(est, np.broadcast_to(class_set("arm")[0][1], est.shape), rtol=1e-9)


def test_the_switch_detector_ends_a_misleading_prior():
    sim = _sim(_cfg())
    obj = sim.cfg.test_objects[0]  # a sponge, shown as a brick
    est = _hold(sim, obj, 2, seconds=1.0)
    assert (sim.look.on == 0).all()
    true = np.array(obj.params)
    np.testing.assert_allclose(est[:, 0], np.tile(class_set("arm")[2][1], (2, 1)), rtol=1e-6)
    assert (np.abs(est[:, -1] / true - 1).max(axis=1) < 0.5 * np.abs(est[:, 0] / true - 1).max(axis=1)).all()


def test_eval_hard_cases_record_the_cues_shown_and_the_rungs_equal_their_trained_runs(tmp_path, cli):
    run = tmp_path / "ia"
    assert cli("train", "integrated-cart", "--seeds", "1", "--sim-seconds", "3", "--set", "test_holds=1",
               "--set", "test_hold=0.6", "--out", run, "--quiet").returncode == 0
    cues = [c for _, _, c in class_set("cart")]
    for flag, name, want in (("--mislead", "mislead", lambda c: cues[(cues.index(c) + 1) % 3]),
                             ("--unknown-cue", "unknown-cue", lambda c: UNKNOWN_CUE)):
        r = cli("eval", run, flag, "--quiet")
        assert r.returncode == 0, r.stderr
        s = json.loads((run / f"eval-{name}" / "summary.json").read_text())
        tests = s["per_seed"][0]["test"]
        assert [t["object"] for t in tests] == [o.name for o in EXPERIMENTS["integrated-cart"].test_objects]
        assert all(t["cue_shown"] == want(t["cue_own"]) for t in tests)
        assert set(tests[0]["error_vs_time"]) == {"0", "0.05", "0.1", "0.25", "0.5", "end"}
    r = cli("eval", run, "--mislead", "--object", "x=2,0,0")
    assert r.returncode == 2 and "own test objects" in r.stderr
    r = cli("eval", run, *(f"--object=o{i}={2 + i},0,0" for i in range(5)))  # object 4 would get cue 4: none
    assert r.returncode == 2 and "cue in 0..3" in r.stderr and not (run / "eval-custom").exists()
    # the look is not shown while learning: the history network learns as without it, bit for bit
    off = tmp_path / "off"
    assert cli("train", "integrated-cart", "--seeds", "1", "--sim-seconds", "3", "--set", "test_holds=1",
               "--set", "test_hold=0.6", "--set", "cue=off", "--out", off, "--quiet").returncode == 0
    on_h, off_h = (folders.load_checkpoint(d / "checkpoint.pt")["sim"]["history"] for d in (run, off))
    assert all(np.array_equal(on_h[k].numpy(), off_h[k].numpy()) for k in ("theta", "log_prec"))
    with np.load(run / "trace_learn.npz") as a, np.load(off / "trace_learn.npz") as b:
        np.testing.assert_array_equal(a["trace"], b["trace"])
    # so a rung is the integrated run's test with the cue or the evidence off, bit for bit
    prior = tmp_path / "prior"
    assert cli("train", "integrated-cart", "--seeds", "1", "--sim-seconds", "3", "--set", "test_holds=1",
               "--set", "test_hold=0.6", "--set", "evidence=off", "--out", prior, "--quiet").returncode == 0
    for flag, trained in (("--cue-off", off), ("--evidence-off", prior)):
        assert cli("eval", run, flag, "--quiet").returncode == 0
        tested, want = (json.loads((d / "summary.json").read_text())["per_seed"]
                        for d in (run / f"eval-{flag[2:]}", trained))
        assert [r["test"] for r in tested] == [r["test"] for r in want], flag
    r = cli("eval", off, "--evidence-off")
    assert r.returncode == 2 and "integrated run (cue=on)" in r.stderr and not (off / "eval-evidence-off").exists()


def test_the_section_reads_run_folders_made_before_the_probe_at_0():
    """summary.json of a run made before the probe "0": the pooled errors there are NaN, the rest stand."""
    t = {"object": "x", "in_range": True, "recognition_time": None, "rmse_learned": 1.0, "rmse_feedback_only": 3.0,
         "error_vs_time": {lab: {"M": 0.5} for lab in ("0.05", "0.1", "0.25", "0.5", "end")}}
    r = integrated.pooled({"estimate": "M", "per_seed": [{"status": "ok", "test": [t]}]})
    assert np.isnan(r["error"]["0"]["M"]) and r["error"]["0.5"]["M"] == 0.5
    assert r["gain"] == 3.0 and r["recognition"] == {"x": np.inf}
