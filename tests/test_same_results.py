"""scripts/same_results.py's comparison of two run folders: exact, and within a relative tolerance."""
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

_spec = importlib.util.spec_from_file_location(
    "same_results", Path(__file__).resolve().parents[1] / "scripts" / "same_results.py")
same_results = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(same_results)


def _run(folder: Path, x, summary: dict) -> Path:
    folder.mkdir()
    np.savez(folder / "metrics.npz", x=np.asarray(x, dtype=float))
    (folder / "summary.json").write_text(json.dumps({**summary, "wall_seconds": float(np.random.rand())}))
    return folder


def test_exact_and_tolerant_comparison(tmp_path):
    old = _run(tmp_path / "old", [1.0, np.nan, 0.0], {"median": 2.0, "name": "a"})
    same = _run(tmp_path / "same", [1.0, np.nan, 0.0], {"median": 2.0, "name": "a", "new_key": 1})
    bits = _run(tmp_path / "bits", [1.0 + 1e-14, np.nan, 0.0], {"median": 2.0 * (1 - 1e-13), "name": "a"})
    assert same_results.differences(old, same) == ([], 0.0)  # wall time and keys only the newer has: not compared
    diff, worst = same_results.differences(old, bits)
    assert diff == ["metrics.npz:x", "summary.json"] and worst == pytest.approx(1e-13, rel=0.01)
    assert same_results.differences(old, bits, rtol=1e-12) == ([], worst)
    nan = _run(tmp_path / "nan", [1.0, 3.0, 0.0], {"median": 2.0, "name": "b"})
    diff, worst = same_results.differences(old, nan, rtol=1.0)
    assert diff == ["metrics.npz:x", "summary.json"] and worst == np.inf  # a NaN that became a number; a changed name
