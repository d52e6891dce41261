"""The information limit in the runs: every noisy test hold records the Cramer-Rao bound of its
own commands (manip.estimators.bound), the ladder's efficiency ratio reads it, and `manip bound`
prints it for one object before anything is trained."""
import dataclasses
import json

import numpy as np
import pytest

from manip.ladder import table
from manip.scheme2 import EXPERIMENTS, train


@pytest.fixture(scope="module")
def noisy_run(tmp_path_factory):
    cfg = dataclasses.replace(EXPERIMENTS["estimation-arm"], estimator="output-error", sensor_noise="realistic",
                              seeds=2, threads=1, test_holds=1, test_hold=0.6,
                              test_objects=EXPERIMENTS["estimation-arm"].test_objects[:3])
    return train(cfg, tmp_path_factory.mktemp("noisy") / "run", quiet=True)


def test_every_noisy_hold_records_the_bound_of_its_own_commands(noisy_run):
    s = json.loads((noisy_run / "summary.json").read_text())
    rec = np.load(noisy_run / "recognition.npz")
    bound = rec["hold_bound"]  # (seeds, holds, probes + end, P)
    assert bound.shape == (2, 3, 6, 3)
    assert np.isinf(bound[:, :, 0]).all()  # at the switch nothing is known of the payload
    assert np.isfinite(bound[:, :, 2:]).all() and (bound[:, :, 2:] > 0).all()
    assert (np.diff(bound[:, :, 1:], axis=2) < 0).all()  # information only grows with the samples
    for m, row in enumerate(s["per_seed"]):
        for t in row["test"]:
            hs = np.flatnonzero(rec["hold_object"] == [o["object"] for o in row["test"]].index(t["object"]))
            assert t["bound_vs_time"]["0"]["M"] is None  # inf: not determined
            assert t["bound_vs_time"]["0.5"]["B"] == pytest.approx(np.median(bound[m, hs, 4, 1]), rel=1e-12)
    eff = table.row(s)["efficiency"]
    assert set(eff) == set(table.labels_of(s))  # 0.6 s holds: no 1 s probe
    pooled = [eff[lab][p]["pooled"] for lab in ("0.25", "0.5") for p in "MBK"]
    assert all(v is not None and 0.05 < v < 10 for v in pooled), pooled  # output-error: near the bound


def test_a_noise_free_run_has_no_bound(tmp_path):
    cfg = dataclasses.replace(EXPERIMENTS["estimation-cart"], estimator="least-squares", seeds=1, test_holds=1,
                              test_hold=0.6, test_objects=EXPERIMENTS["estimation-cart"].test_objects[:2])
    s = json.loads((train(cfg, tmp_path / "run", quiet=True) / "summary.json").read_text())
    assert all("bound_vs_time" not in t for t in s["per_seed"][0]["test"]) and "efficiency" not in table.row(s)


def test_manip_bound_prints_the_bound_against_time(cli):
    r = cli("bound", "--model", "arm", "--object", "beta=5,7,4", "--seconds", "0.5", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["seconds"] == [0.0, 0.05, 0.1, 0.25, 0.5] and set(out) == {"seconds", "M", "B", "K"}
    for p in "MBK":
        assert out[p][0] is None and all(a > b > 0 for a, b in zip(out[p][1:], out[p][2:]))
    coarse = json.loads(cli("bound", "--object", "beta=5,7,4", "--seconds", "0.5", "--json", "--set",
                            "sensor_noise=realistic:3").stdout)
    np.testing.assert_allclose(coarse["M"][1:], 3 * np.array(out["M"][1:]), rtol=1e-9)  # the std scales with sigma
    cart = json.loads(cli("bound", "--model", "cart", "--object", "m5=5,0,0", "--json").stdout)
    assert set(cart) == {"seconds", "M"} and cart["seconds"][-1] == 1.0
    shaped = json.loads(cli("bound", "--object", "hammer=3,2.5,6,0.07,0.02,0.02", "--json").stdout)
    assert set(shaped) == {"seconds", "M", "cx", "cy", "I", "B", "K"}  # an object with shape: all six unknown
    assert shaped["cx"][-1] < shaped["cx"][-2] and shaped["M"][-1] > out["M"][-1] / 10  # a shape costs information
    text = cli("bound", "--object", "beta=5,7,4", "--seconds", "0.25")
    assert text.returncode == 0 and "PD feedback plus the bare plant's feedforward" in text.stdout


@pytest.mark.parametrize("args,needle", [
    (["--object", "beta=5,7,4", "--set", "sensor_noise=off"], "exact sensing has no bound"),
    (["--object", "beta=5,7,4", "--set", "window=3"], "takes --set sensor_noise=S alone"),
    (["--object", "beta=5,7,4", "--model", "moon"], "expected arm or cart"),
    (["--object", "m=5,1,0", "--model", "cart"], "B = K = 0"),
    (["--object", "x=1,2"], "x=1,2"),
    (["--object", "beta=5,7,4", "--seconds", "-1"], "seconds"),
])
def test_manip_bound_bad_input_is_one_line_and_exit_2(cli, args, needle):
    r = cli("bound", *args)
    assert r.returncode == 2 and needle in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
