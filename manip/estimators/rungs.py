"""The ladder's rungs: a registry of every estimator scheme 2 can run, by name (what
``EstimationConfig.estimator`` and ``--set estimator=...`` accept), with the code the compiled
step dispatches on. Every rung's estimate enters the same feedforward, u_ff = tau_known +
sum_j p_hat_j Psi_j(desired) (eqn 11), except the adaptive ones, which use Slotine and Li's own
law (manip.estimators.adaptive); the feedback is the same PD law on the measured state for all.
docs/architecture.md describes each rung's evidence."""
from __future__ import annotations

from typing import NamedTuple

NETWORK, SUPERVISED, TRUE, LEAST_SQUARES, ADAPTIVE, COMPOSITE, HISTORY, WINDOW_FIT, EXTERNAL, OUTPUT_ERROR = range(10)


class Rung(NamedTuple):
    """One estimator of the ladder."""

    code: int      # what the compiled step dispatches on
    learns: bool   # it has a learning phase (the others skip it)
    summary: str   # one line: what it is


RUNGS: dict[str, Rung] = {
    "network": Rung(NETWORK, True, "the paper's estimation network (Fig. 14) on the last four somatic samples, "
                                   "trained by feedback-error-learning: dw = eta u_fb . d u_ff / d w"),
    "supervised": Rung(SUPERVISED, True, "the same network and inputs trained on the true parameters (an oracle)"),
    "true": Rung(TRUE, False, "the true parameters (the tracking upper bound)"),
    "least-squares": Rung(LEAST_SQUARES, False, "least squares of the measured payload torque on Psi of the measured "
                                                "state, over a sliding window of samples"),
    "adaptive": Rung(ADAPTIVE, False, "Slotine and Li: u_ff = H q_r'' + C q_r' + Y p_hat, p_hat' = -Gamma Y^T s"),
    "composite": Rung(COMPOSITE, False, "the same plus the payload torque's prediction error: -Gamma W^T e"),
    "history": Rung(HISTORY, True, "an estimation network with memory: a least-squares layer over blocks of past "
                                   "evidence whose memory kernel and prior are learned (manip.estimators.evidence)"),
    "window-fit": Rung(WINDOW_FIT, False, "least squares of the weak form of the equation of motion, from the "
                                          "measured q alone, over the segment since the last detected switch"),
    "output-error": Rung(OUTPUT_ERROR, False, "the maximum-likelihood payload from the measured q over the segment "
                                              "since the detected switch, the plant replayed by MuJoCo "
                                              "(manip.estimators.output_error)"),
    "external": Rung(EXTERNAL, False, "a user's estimator in Python (manip.ladder.external), its estimate written "
                                      "before each sample"),
}
ESTIMATORS = {name: r.code for name, r in RUNGS.items()}
LEARNING = tuple(name for name, r in RUNGS.items() if r.learns)
