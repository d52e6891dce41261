"""`manip sweep`: the grid, cell names, the run folders per cell, resume/skip, failed cells and
both executors (a local process pool and submitit's local executor)."""
import json
import subprocess
import sys

import pytest

from manip import scheme1
from manip.errors import InputError
from manip.study import experiments, sweep

BASE = ("test_seconds=2", "trace_seconds=2")
GRID = ("sigma=0.4,0.8", "traj_std=0.6,1.0")


def _spec(grid=GRID, executor="local", **kw):
    return sweep.SweepSpec("gating-somatic", tuple(grid), seeds=2, sim_seconds=10.0, set=BASE, executor=executor, **kw)


def _stamps(out):
    return {p.parent.name: p.stat().st_mtime_ns for p in (out / "cells").glob("*/summary.json")}


def _weights(out, cell):
    return [r["expert_weights"] for r in json.loads((out / cell["run"] / "summary.json").read_text())["per_seed"]]


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "local"
    return out, sweep.sweep(_spec(), out, quiet=True)


def test_grid_product_zip_and_names():
    cfg = scheme1.EXPERIMENTS["gating-somatic"]
    g = sweep.parse_grid(["sigma=0.4,0.8", 'objects=["fig6","fig8"]', "gate_input=somatic,visual"], cfg)
    assert g == {"sigma": [0.4, 0.8], "objects": ["fig6", "fig8"], "gate_input": ["somatic", "visual"]}
    cs = sweep.cells(g)
    assert len(cs) == 8 and cs[0] == {"sigma": 0.4, "objects": "fig6", "gate_input": "somatic"}
    assert cs[-1] == {"sigma": 0.8, "objects": "fig8", "gate_input": "visual"}
    assert sweep.cells(g | {"gate_input": ["somatic", "visual"]}, zipped=True)[1] == {
        "sigma": 0.8, "objects": "fig8", "gate_input": "visual"}
    with pytest.raises(InputError, match="equal length"):
        sweep.cells({"a": [1, 2], "b": [1]}, zipped=True)
    assert sweep.cell_name({"sigma": -1.5, "objects": "fig6"}) == "sigma=-1.5_objects=fig6"
    assert sweep.cell_name({"traj_std": [0.3, 0.5]}) == "traj_std=0.3x0.5"
    c = sweep.cell_config(cfg, {"sigma": 1.2, "objects": "fig8", "n_experts": 2})
    assert (c.sigma, c.n_experts, [o.name for o in c.objects]) == (1.2, 2, ["alpha", "alpha*", "gamma"])


@pytest.mark.parametrize("specs, message", [
    (["sigmas=1,2"], "not a field"),
    (["sigma=1,1.0"], "appears twice"),
    (["sigma=1", "sigma=2"], "given twice"),
    (["sigma=[1,"], "not a JSON list"),
    (["objects=fig6,fig8"], "JSON list"),
    (["sigma="], "expected FIELD"),
    (["seeds=1,2"], "not a field"),
])
def test_bad_grids_are_refused(specs, message):
    with pytest.raises(InputError, match=message):
        sweep.parse_grid(specs, scheme1.EXPERIMENTS["gating-somatic"])


def test_tuple_field_takes_a_json_list():
    from manip.scheme2 import EXPERIMENTS

    cfg = EXPERIMENTS["estimation-arm"]
    g = sweep.parse_grid(["traj_std=[[0.3,0.3],[0.5,0.4]]"], cfg)
    assert sweep.cell_config(cfg, sweep.cells(g)[1]).traj_std == (0.5, 0.4)
    with pytest.raises(InputError, match="list of numbers"):
        sweep.cell_config(cfg, {"traj_std": ["a"]})


def test_local_sweep_writes_every_cell_and_again_runs_nothing(local_sweep):
    out, record = local_sweep
    assert [c["status"] for c in record["cells"]] == ["complete"] * 4
    names = sorted(p.name for p in (out / "cells").iterdir())
    assert names == ["sigma=0.4_traj_std=0.6", "sigma=0.4_traj_std=1.0", "sigma=0.8_traj_std=0.6",
                     "sigma=0.8_traj_std=1.0"]
    for c in record["cells"]:  # each cell an ordinary run folder of its settings, same root seed
        cfg = json.loads((out / c["run"] / "config.json").read_text())
        assert (cfg["sigma"], cfg["traj_std"], cfg["seed"], cfg["seeds"]) == (c["fields"]["sigma"],
                                                                             c["fields"]["traj_std"], 0, 2)
        assert c["metrics"]["success_rate"] in (0, 0.5, 1)
    rows = (out / "sweep.csv").read_text().splitlines()
    assert len(rows) == 5 and rows[0].startswith("cell,sigma,traj_std,status")
    assert (out / "sweep.png").stat().st_size > 0
    files = {n: (out / n).read_bytes() for n in ("sweep.json", "sweep.csv")}
    stamps = _stamps(out)
    again = sweep.sweep(_spec(), out, quiet=True)
    assert _stamps(out) == stamps  # no cell ran again
    assert {n: (out / n).read_bytes() for n in files} == files
    assert again == json.loads(files["sweep.json"])


def test_submitit_local_gives_the_same_results(local_sweep, tmp_path):
    out, record = local_sweep
    other = sweep.sweep(_spec(executor="submitit-local", workers=2), tmp_path / "s", quiet=True)
    for a, b in zip(record["cells"], other["cells"]):
        assert (a["run"], a["status"], a["metrics"]) == (b["run"], b["status"], b["metrics"])
        assert _weights(out, a) == _weights(tmp_path / "s", b)  # every learned weight, to the last bit


def test_failed_cell_is_recorded_and_the_others_complete(tmp_path):
    record = sweep.sweep(_spec(grid=("sigma=0.8,-1",)), tmp_path / "s", quiet=True)
    ok, bad = record["cells"]
    assert ok["status"] == "complete" and ok["error"] is None
    assert bad["status"] == "failed" and bad["error"] == "sigma=-1.0: expected > 0" and bad["metrics"] is None
    assert not (tmp_path / "s" / bad["run"]).exists()
    assert "failed" in (tmp_path / "s" / "sweep.csv").read_text().splitlines()[2]


def test_interrupted_cell_resumes_and_a_larger_grid_adds_cells(local_sweep, tmp_path):
    out, record = local_sweep
    ref = record["cells"][0]
    dest = tmp_path / "s"
    cfg = sweep.cell_config(experiments.configure("gating-somatic", BASE, 2, None, 10.0)[0], ref["fields"])
    scheme1.train(cfg, dest / ref["run"], stop_after_epochs=4, quiet=True)  # as a killed sweep leaves it
    (dest / "cells" / "sigma=0.4_traj_std=9").mkdir()  # a cell folder without a checkpoint: started afresh
    first = sweep.sweep(_spec(grid=("sigma=0.4", "traj_std=0.6,9")), dest, quiet=True)
    assert first["cells"][0]["metrics"] == ref["metrics"] and _weights(dest, ref) == _weights(out, ref)
    assert first["cells"][1]["status"] == "complete"
    stamps = _stamps(dest)
    larger = sweep.sweep(_spec(grid=("sigma=0.4,0.8", "traj_std=0.6,9")), dest, quiet=True)
    assert len(larger["cells"]) == 4 and all(c["status"] == "complete" for c in larger["cells"])
    assert {k: v for k, v in _stamps(dest).items() if k in stamps} == stamps  # the old cells did not run


def test_cli_refuses_bad_sweeps_before_writing(tmp_path, local_sweep):
    out, _ = local_sweep
    cases = [
        (["--grid", "sigmaa=1,2"], tmp_path / "a", "not a field"),
        (["--grid", "sigma=1", "--executor", "slurm"], tmp_path / "b", "sbatch"),
        (["--grid", "sigma=0.4,0.8", "--grid", "traj_std=0.6,1.0", "--seeds", "3"], out, "other settings"),
    ]
    for extra, dest, message in cases:
        r = subprocess.run([sys.executable, "-m", "manip", "sweep", "gating-somatic", *extra, "--sim-seconds", "10",
                            *sum((["--set", s] for s in BASE), []), "--out", str(dest), "--quiet"],
                           capture_output=True, text=True)
        assert r.returncode == 2 and message in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert dest == out or not dest.exists()


def test_report_renders_a_sweep(local_sweep, tmp_path):
    from manip.study import report

    out, record = local_sweep
    md = report.build(report.find_runs([out]), tmp_path / "r", verify_states=10)[0].read_text()
    rows = [line for line in md.splitlines() if line.startswith("| 0.")]
    assert "## Sweep: gating-somatic over sigma × traj_std" in md and len(rows) == 4
    assert all(r.split(" | ")[2] == "complete" for r in rows)
    link = md.split("![local/sweep.png](")[1].split(")")[0]
    assert not link.startswith("/") and (tmp_path / "r" / link).resolve() == (out / "sweep.png").resolve()
    assert sweep.command(record, "X") == ("manip sweep gating-somatic --grid sigma=0.4,0.8 --grid traj_std=0.6,1.0 "
                                          "--seeds 2 --seed 0 --sim-seconds 10 --set test_seconds=2 "
                                          "--set trace_seconds=2 --out X")
