"""The registries walked, as a suite's tests walk its environments: every experiment of
`manip train` trains a tiny run into a complete run folder, and every rung of the ladder runs a
hold after a switch on both models with what that rung guarantees."""
import dataclasses
import json

import numpy as np
import pytest

from manip import scheme2
from manip.estimators.rungs import RUNGS
from manip.physics.payloads import Payload
from manip.runs import folders
from manip.scheme2.loop import Scheme2
from manip.study.experiments import configure, named

TINY = {"scheme1": {"sim_seconds": 2.0, "test_seconds": 1.0, "trace_seconds": 1.0},
        "scheme2": {"sim_seconds": 2.0, "test_holds": 1, "test_hold": 0.6, "trace_seconds": 1.0,
                    "calibration_seconds": 0.2}}


@pytest.mark.parametrize("experiment", sorted(named()))
def test_every_experiment_trains_a_tiny_run(experiment, tmp_path):
    cfg, scheme = configure(experiment, seeds=1)
    cfg = dataclasses.replace(cfg, threads=1, **TINY[scheme.__name__.rsplit(".", 1)[1]])
    out = scheme.train(cfg.resolved(), tmp_path / "run", quiet=True)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "complete" and summary["experiment"] == experiment
    assert folders.read_config(out)["experiment"] == experiment
    assert [row["status"] for row in summary["per_seed"]] == ["ok"]
    if scheme is scheme2:  # every test object held once, after a switch, with an estimate at every probe
        tested = [t["object"] for t in summary["per_seed"][0]["test"]]
        assert tested == [o.name for o in cfg.test_objects]
        assert all(np.isfinite(v) for t in summary["per_seed"][0]["test"] for v in t["error_vs_time"]["0.5"].values())


A, B = Payload("a", 3.0, 2.0, 5.0), Payload("b", 6.0, 5.0, 2.0)
EXACT = {"true": 0.0, "least-squares": 1e-6, "window-fit": 1e-6}  # noise-free, 0.5 s after the switch


def _hold_after_switch(model: str, rung: str) -> tuple[Scheme2, np.ndarray]:
    """A Scheme2 of ``rung`` that held object a, then b for 0.6 s; (sim, truth of b)."""
    base = "estimation-arm" if model == "arm" else "estimation-cart"
    changes = {"estimator": rung, "seeds": 2, "threads": 1, "window": 0.25}
    if model == "cart":
        objs = (Payload("a", 3.0, 0, 0), Payload("b", 6.0, 0, 0))
    else:
        objs = (A, B)
    cfg = dataclasses.replace(scheme2.EXPERIMENTS[base], test_objects=objs, **changes).resolved()
    sim = Scheme2(cfg, folders.seed_sequences(0, cfg.seeds)[0])
    sim.start_test_pass(cfg.seed)
    for obj in objs:
        payloads = np.tile(obj.params, (sim.n, 1))
        sim.run_epoch(payloads, sim.test_traj.sample(int(round(0.6 / sim.dt))), learn=False,
                      noise_rngs=sim.test_noise_rngs)
    return sim, np.array(objs[1].params)[cfg.est_index]


@pytest.mark.parametrize("model", ["arm", "cart"])
@pytest.mark.parametrize("rung", [r for r in RUNGS if r != "external"])  # external: tests/test_scheme2_external.py
def test_every_rung_holds_an_object_after_a_switch(model, rung):
    sim, truth = _hold_after_switch(model, rung)
    est = sim.p_hat()  # (N, T, P) the estimate used in each command of the hold after the switch
    top = sim.consts.top
    assert (sim.status[:, 0] == 1).all()
    assert np.isfinite(est).all() and (est >= 0).all() and (est <= top).all()
    assert np.isfinite(sim.trace).all()
    if rung in EXACT:
        err = np.abs(est[:, int(round(0.5 / sim.dt))] - truth) / truth
        assert err.max() <= EXACT[rung], (rung, model, err)
    if rung in ("adaptive", "composite"):  # they adapt from the middle of the range
        assert not np.allclose(est[:, -1], sim.start)
