"""Section 6.2: how fast learning removes the feedback command, independent of the rule.

A run's learning speed is its time to criterion: the end of the first span of
``SPAN_SECONDS`` (consecutive metrics windows) over which the mean square of u_fb is at most
``CRITERION`` of a reference that no learning rule affects, the mean square of u_fb with
feedback alone (no feedforward) on the same seed's trajectory and objects over the first
``REFERENCE_SECONDS`` of learning. The span averages over about a hundred objects: a single
10 s window holds ten, and which ten moves its mean square by a factor of two or more, so
that a first window below the line would time the luck of the draw, not the learning.
"""
from __future__ import annotations

import numpy as np

CRITERION = 0.1           # fraction of the feedback-alone mean square of u_fb
REFERENCE_SECONDS = 100.0  # [s] of learning replayed with feedback alone
SPAN_SECONDS = 100.0       # [s] over which the learning run's mean square of u_fb is averaged


def time_to_criterion(window_end_s: np.ndarray, ufb_ms: np.ndarray, reference: np.ndarray,
                      fraction: float = CRITERION, span: float = SPAN_SECONDS) -> list[float | None]:
    """Per seed, the end [s] of the first run of consecutive windows covering ``span`` s whose
    mean of the windows' mean square of u_fb (ufb_ms (W, N), windows ending at window_end_s
    (W,), equally long) is <= fraction * reference (N,); None if none gets there."""
    W = len(window_end_s)
    if W == 0:
        return [None] * ufb_ms.shape[1]
    k = min(W, max(1, int(round(span / window_end_s[0]))))
    c = np.cumsum(np.vstack([np.zeros((1, ufb_ms.shape[1])), ufb_ms]), axis=0)
    mean = (c[k:] - c[:-k]) / k  # (W - k + 1, N): span means, the i-th ending at window i + k - 1
    out = []
    for m in range(ufb_ms.shape[1]):
        hit = np.flatnonzero(mean[:, m] <= fraction * reference[m])
        out.append(float(window_end_s[hit[0] + k - 1]) if hit.size else None)
    return out


def reference_epochs(cfg) -> int:
    """Epochs of learning that the feedback-alone reference replays."""
    return max(1, int(round(min(REFERENCE_SECONDS, cfg.sim_seconds) / cfg.epoch)))
