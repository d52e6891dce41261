#!/usr/bin/env python3
"""same_results.py OLD NEW [--out DIR]: do two checkouts of manip give the same results bit for bit?

Trains the same short run of every experiment of the registry and every kernel (scheme 1
modular and single network, every scheme-2 estimator on both models, learned and structured Psi,
the integrated look, realistic and encoder sensing) with each checkout's code and compares every
array of the older run's folders exactly: metrics.npz, recognition.npz, trace_*.npz, and the
numbers in summary.json (wall times aside); keys only the newer run has are not compared. OLD and
NEW are folders holding a checkout (`git worktree add /tmp/old HEAD~1`). ``--rtol R``: equal
within a relative tolerance R (|new - old| <= R |old|, elementwise) instead of exactly, for changes
that are expected to move the last bits; every line then also gives the largest relative difference.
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
SCHEME1 = ("gating-somatic", "gating-visual", "gating-both", "monolithic-somatic", "monolithic-both")
SCHEME2 = ("estimation-cart", "estimation-arm", "estimation-arm-learned", "estimation-cart-history",
           "estimation-arm-history", "estimation-arm-history-learned", "estimation-arm-history-structured",
           "estimation-cart-mbk-history", "integrated-arm", "integrated-cart")
ESTIMATORS = ("supervised", "true", "least-squares", "adaptive", "composite", "window-fit")
RUNS = {
    **{name: [name, *SHORT1] for name in SCHEME1},   # every experiment of the registry, short
    **{name: [name, *SHORT2] for name in SCHEME2},
    "gating-visual-exact": ["gating-visual", *SHORT1, "--set", "quasi_target=exact", "--set", "expert_bias=true"],
    "estimation-arm-history-noisy": ["estimation-arm-history", *SHORT2, "--set", "sensor_noise=realistic"],
    "estimation-arm-history-encoder": ["estimation-arm-history", *SHORT2, "--set", "sensor_noise=encoder"],
    "estimation-cart-history-noisy": ["estimation-cart-history", *SHORT2, "--set", "sensor_noise=realistic"],
    "estimation-cart-history-exact": ["estimation-cart-history", *SHORT2, "--set", "error_signal=exact"],
    "estimation-arm-structured-noisy": ["estimation-arm-history-structured", *SHORT2, "--set",
                                        "sensor_noise=realistic"],
    "integrated-arm-cue-off": ["integrated-arm", *SHORT2, "--set", "cue=off"],
    "integrated-arm-misled": ["integrated-arm", *SHORT2, "--set", "cue_shown=next"],
    "estimation-arm-least-squares-noisy": ["estimation-arm", *SHORT2, "--set", "estimator=least-squares", "--set",
                                           "sensor_noise=realistic", "--set", "window=0.1"],
    "estimation-arm-window-fit-encoder": ["estimation-arm", *SHORT2, "--set", "estimator=window-fit", "--set",
                                          "sensor_noise=encoder"],
    "estimation-arm-delay": ["estimation-arm-history", *SHORT2, "--set", "sensor_delay=0.004", "--set",
                             "model_error=0.05"],
    **{f"estimation-{m}-{e}": [f"estimation-{m}", *SHORT2, "--set", f"estimator={e}"]
       for m in ("arm", "cart") for e in ESTIMATORS},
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


def relative_difference(old, new) -> float:
    """The largest |new - old| / |old| over two equal-shaped arrays (0 where both are equal or both
    NaN; infinity where only one is NaN or the shapes differ)."""
    x, y = np.asarray(old), np.asarray(new)
    if x.shape != y.shape:
        return np.inf
    if x.dtype.kind not in "fiub" or y.dtype.kind not in "fiub":
        return 0.0 if np.array_equal(x, y) else np.inf
    x, y = x.astype(float), y.astype(float)
    both_nan = np.isnan(x) & np.isnan(y)
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.where(both_nan | (x == y), 0.0, np.abs(y - x) / np.abs(x))
    return float(np.nan_to_num(d, nan=np.inf).max(initial=0.0))


def _leaves(old, new, out: list) -> bool:
    """(old, new) number pairs of two summaries into ``out``; False if ``new`` lacks a key or a
    non-number differs (keys that only ``new`` has are not compared: a later change may add keys
    without breaking the comparison)."""
    if isinstance(old, dict):
        return isinstance(new, dict) and all(k in new and _leaves(v, new[k], out) for k, v in old.items())
    if isinstance(old, list):
        return isinstance(new, list) and len(old) == len(new) and all(_leaves(a, b, out) for a, b in zip(old, new))
    if isinstance(old, (int, float)) and not isinstance(old, bool) and isinstance(new, (int, float)):
        out.append((old, new))
        return True
    return old == new


def differences(a: Path, b: Path, rtol: float = 0.0) -> tuple[list[str], float]:
    """What of run folder ``a`` (the older) differs in ``b`` beyond ``rtol``: every array of a's .npz
    files, and every number of a's summary.json (wall times aside); and the largest relative
    difference found."""
    out, worst = [], 0.0
    for f in sorted(a.glob("*.npz")):
        if not (b / f.name).exists():
            out.append(f.name)
            continue
        x, y = np.load(f), np.load(b / f.name)
        for k in x.files:
            d = relative_difference(x[k], y[k]) if k in y.files else np.inf
            worst = max(worst, d)
            if d > rtol:
                out.append(f"{f.name}:{k}")
    pairs = []
    complete = _leaves(strip(json.loads((a / "summary.json").read_text())),
                       strip(json.loads((b / "summary.json").read_text())), pairs)
    d = max((relative_difference(x, y) for x, y in pairs), default=0.0) if complete else np.inf
    worst = max(worst, d)
    if d > rtol:
        out.append("summary.json")
    return out, worst


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("old", type=Path)
    p.add_argument("new", type=Path)
    p.add_argument("--out", type=Path, help="keep the run folders here (default: a temporary folder)")
    p.add_argument("--only", nargs="*", help="these runs of the list (default: all)")
    p.add_argument("--rtol", type=float, default=0.0, help="equal within this relative tolerance (default 0: exact)")
    a = p.parse_args()
    root = a.out or Path(tempfile.mkdtemp(prefix="same-results-"))
    bad = 0
    for name, args in RUNS.items():
        if a.only and name not in a.only:
            continue
        for side, checkout in (("old", a.old), ("new", a.new)):
            if not (root / side / name / "summary.json").exists():
                train(checkout.resolve(), args, root / side / name)
        diff, worst = differences(root / "old" / name, root / "new" / name, a.rtol)
        bad += bool(diff)
        verdict = ("identical" if worst == 0 else f"within rtol {a.rtol:g}") if not diff else \
            "DIFFERS in " + ", ".join(diff)
        print(f"{name}: {verdict}" + (f" (largest relative difference {worst:.2g})" if a.rtol else ""))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
