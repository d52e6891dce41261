#!/usr/bin/env python3
"""same_results.py OLD NEW [--out DIR]: do two checkouts of manip give the same results bit for bit?

Trains the same short run of every kernel (scheme 1 modular and single network, every scheme-2
estimator, learned Psi, sensor noise) with each checkout's code and compares every array of the
run folders exactly: metrics.npz, recognition.npz, trace_*.npz, and the numbers in summary.json
(wall times aside). OLD and NEW are folders holding a checkout (`git worktree add /tmp/old HEAD~1`).
Prints one line per run and exits 1 if any differs."""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

SHORT1 = ["--seeds", "2", "--sim-seconds", "20", "--set", "test_seconds=3"]
SHORT2 = ["--seeds", "2", "--sim-seconds", "6", "--set", "test_holds=1", "--set", "test_hold=0.6"]
RUNS = {
    "gating-somatic": ["gating-somatic", *SHORT1],
    "gating-both": ["gating-both", *SHORT1],
    "gating-visual-exact": ["gating-visual", *SHORT1, "--set", "quasi_target=exact", "--set", "expert_bias=true"],
    "monolithic-somatic": ["monolithic-somatic", *SHORT1],
    "estimation-cart": ["estimation-cart", *SHORT2],
    "estimation-arm": ["estimation-arm", *SHORT2],
    "estimation-arm-learned": ["estimation-arm-learned", *SHORT2],
    "estimation-arm-history-noisy": ["estimation-arm-history", *SHORT2, "--set", "sensor_noise=realistic"],
    "estimation-arm-history-learned": ["estimation-arm-history-learned", *SHORT2],
    "estimation-cart-history-exact": ["estimation-cart-history", *SHORT2, "--set", "error_signal=exact"],
    "estimation-arm-least-squares-noisy": ["estimation-arm", *SHORT2, "--set", "estimator=least-squares", "--set",
                                           "sensor_noise=realistic", "--set", "window=0.1"],
    **{f"estimation-arm-{e}": ["estimation-arm", *SHORT2, "--set", f"estimator={e}"]
       for e in ("supervised", "true", "least-squares", "adaptive", "composite")},
}
VOLATILE = {"wall_seconds", "setup_seconds", "created", "git_commit"}


def train(checkout: Path, args: list[str], out: Path) -> None:
    env = dict(os.environ, PYTHONPATH=str(checkout), PYTHONWARNINGS="ignore")
    subprocess.run([sys.executable, "-m", "manip", "train", *args, "--out", str(out), "--quiet"], env=env,
                   check=True, cwd=checkout, stdout=subprocess.DEVNULL)


def strip(x):
    if isinstance(x, dict):
        return {k: strip(v) for k, v in x.items() if k not in VOLATILE}
    if isinstance(x, list):
        return [strip(v) for v in x]
    return x


def differences(a: Path, b: Path) -> list[str]:
    out = []
    for f in sorted(a.glob("*.npz")):
        x, y = np.load(f), np.load(b / f.name)
        for k in x.files:
            if k not in y.files or not np.array_equal(x[k], y[k], equal_nan=x[k].dtype.kind == "f"):
                out.append(f"{f.name}:{k}")
    if strip(json.loads((a / "summary.json").read_text())) != strip(json.loads((b / "summary.json").read_text())):
        out.append("summary.json")
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("old", type=Path)
    p.add_argument("new", type=Path)
    p.add_argument("--out", type=Path, help="keep the run folders here (default: a temporary folder)")
    a = p.parse_args()
    root = a.out or Path(tempfile.mkdtemp(prefix="same-results-"))
    bad = 0
    for name, args in RUNS.items():
        for side, checkout in (("old", a.old), ("new", a.new)):
            if not (root / side / name / "summary.json").exists():
                train(checkout.resolve(), args, root / side / name)
        diff = differences(root / "old" / name, root / "new" / name)
        bad += bool(diff)
        print(f"{name}: {'identical' if not diff else 'DIFFERS in ' + ', '.join(diff)}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
