"""`manip ladder FILE.py:CLASS`: the RLS example beside the true-parameter and least-squares rungs
on the same holds, a folder `manip report` renders with a scheme-2 run's summary fields, and
bad input as one line and exit 2 with nothing written."""
import json
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SMALL = ["--set", "seeds=2", "--set", "test_holds=1", "--set", "test_hold=0.6"]


def test_ladder_runs_the_rls_example_beside_the_reference_rungs(cli, tmp_path):
    out = tmp_path / "lad"
    r = cli("ladder", f"{EXAMPLES / 'rls.py'}:RLS", "--model", "arm", *SMALL, "--out", out)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert [ln.split()[0] for ln in lines[1:4]] == ["true", "least", "RLS"]
    assert sorted(p.name for p in out.iterdir()) == ["RLS", "ladder.json", "least-squares", "true"]
    rec = json.loads((out / "ladder.json").read_text())
    assert rec["rows"]["true"]["error"]["0.5"]["M"]["median"] == 0.0
    assert rec["rows"]["RLS"]["worst_at_0.5"]["M"] < 1e-3  # noise-free, RLS recognises
    theirs, ours = (json.loads((out / k / "summary.json").read_text()) for k in ("least-squares", "RLS"))
    assert ours["estimator"] == "external" and ours["external"]["samples"] > 0
    assert [s["seed"] for s in ours["per_seed"]] == [s["seed"] for s in theirs["per_seed"]]
    for a, b in zip(ours["per_seed"], theirs["per_seed"]):  # the same test holds, the same fields
        assert [t["object"] for t in a["test"]] == [t["object"] for t in b["test"]]
        assert all(t.keys() == u.keys() for t, u in zip(a["test"], b["test"]))
        assert [t["rmse_feedback_only"] for t in a["test"]] == [t["rmse_feedback_only"] for t in b["test"]]
    # the folder keeps a copy of the file and records paths relative to itself: it can move
    assert (out / "RLS" / "estimator.py").read_bytes() == (EXAMPLES / "rls.py").read_bytes()
    assert json.loads((out / "RLS" / "config.json").read_text())["estimator_source"] == "estimator.py:RLS"
    assert ours["external"]["source"] == "estimator.py:RLS" and rec["estimator"] == "RLS/estimator.py:RLS"
    assert str(tmp_path) not in "".join(p.read_text() for p in out.rglob("*.json"))
    moved = tmp_path / "moved"
    out.rename(moved)
    rep = cli("report", moved, "--out", tmp_path / "report")
    assert rep.returncode == 0, rep.stderr
    md = (tmp_path / "report" / "report.md").read_text()
    assert "yours: RLS" in md and "manip ladder ../moved/RLS/estimator.py:RLS --model arm" in md
    assert (tmp_path / "report" / "../moved/RLS/estimator.py").is_file()


@pytest.mark.parametrize("source, extra, needle", [
    ("missing.py:RLS", [], "no file"),
    ("{ex}/rls.py:Nope", [], "has no 'Nope' (its classes: RLS)"),
    ("{ex}/rls.py", [], "expected FILE.py:CLASS"),
    ("{tmp}/bad.py:Raises", [], "Raises.update raised RuntimeError: broken"),
    ("{tmp}/bad.py:Shape", [], "Shape.update returned shape (4,)"),
    ("{tmp}/bad.py:NoUpdate", [], "not a class with methods reset(spec) and update"),
    ("{tmp}/syntax.py:X", [], "does not import (SyntaxError"),
    ("{ex}/rls.py:RLS", ["--set", "estimator=true"], "give no estimator"),
    ("{ex}/rls.py:RLS", ["--model", "boat"], "--model 'boat'"),
])
def test_bad_input_one_line_exit_2_nothing_written(cli, tmp_path, source, extra, needle):
    (tmp_path / "bad.py").write_text(
        "import numpy as np\n"
        "class Raises:\n    def reset(self, spec): pass\n"
        "    def update(self, q, qd, qdd, u): raise RuntimeError('broken')\n"
        "class Shape:\n    def reset(self, spec): pass\n    def update(self, q, qd, qdd, u): return np.zeros(4)\n"
        "class NoUpdate:\n    def reset(self, spec): pass\n")
    (tmp_path / "syntax.py").write_text("class X(:\n")
    out = tmp_path / "out"
    r = cli("ladder", source.format(ex=EXAMPLES, tmp=tmp_path), *SMALL, *extra, "--out", out)
    assert r.returncode == 2 and needle in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_estimator_file_imports_modules_beside_it(tmp_path, monkeypatch):
    """The file's folder is on sys.path while it is imported (and only then)."""
    import sys

    from manip.study.estimator_file import load_estimator

    (tmp_path / "mylib_beside_22.py").write_text("SCALE = 2.0\n")
    (tmp_path / "est.py").write_text("from mylib_beside_22 import SCALE\n"
                                     "class Mine:\n    def reset(self, spec): pass\n"
                                     "    def update(self, q, qd, qdd, u): return SCALE\n")
    monkeypatch.chdir(tmp_path.parent)  # not the file's folder
    before = list(sys.path)
    cls, target = load_estimator(f"{tmp_path / 'est.py'}:Mine")
    assert cls.__name__ == "Mine" and cls().update(0, 0, 0, 0) == 2.0 and target == f"{tmp_path / 'est.py'}:Mine"
    assert sys.path == before
    sys.modules.pop("mylib_beside_22", None)


def test_train_refuses_the_external_rung(cli, tmp_path):
    r = cli("train", "estimation-cart", "--set", "estimator=external", "--out", tmp_path / "x")
    assert r.returncode == 2 and "manip ladder" in r.stderr and not (tmp_path / "x").exists()
