"""Scheme 2 (Section 5): an estimation network whose outputs are M, B, K, with expert
preprocessing Psi, and the ladder of estimators (manip.estimators) measured beside it. Its config
and named experiments (`config`, its groups `settings`), torch networks (`networks`), the
estimation network's kernels (`network_kernels`), the compiled step (`step`, over the named tuples
of `state`) that dispatches to the rungs, the output-error rung's epoch (`output_error_rung`), the
closed loop (`loop`), the test holds (`record`), summaries (`summary`) and `train` / `evaluate`
(`training`). May import manip.integrated, manip.learned_psi, manip.estimators, manip.runs,
manip.physics, manip.paper, manip.errors."""
from .config import EXPERIMENTS, PARAMS, EstimationConfig, config_from_json, config_to_json
from .training import SECTION_7_TESTS, evaluate, train

__all__ = ["EXPERIMENTS", "PARAMS", "EstimationConfig", "config_from_json", "config_to_json", "evaluate", "train",
           "SECTION_7_TESTS"]
