"""Scheme 2 (Section 5): an estimation network whose outputs are M, B, K, with expert
preprocessing Psi, and the ladder of estimators measured beside it. Its config and named
experiments (`config`), torch networks (`networks`), the compiled step and its estimators
(`estimators`, `evidence`, `weakform`), Section 7's visual prior (`look`), the closed loop
(`loop`), the test holds and what they measure
(`record`, `recognition`), summaries (`summary`), `train` / `evaluate` (`training`) and a
ladder row (`ladder`). May import manip.runs, manip.physics, manip.paper, manip.errors."""
from .config import EXPERIMENTS, PARAMS, EstimationConfig, config_from_json, config_to_json
from .training import evaluate, train

__all__ = ["EXPERIMENTS", "PARAMS", "EstimationConfig", "config_from_json", "config_to_json", "evaluate", "train"]
