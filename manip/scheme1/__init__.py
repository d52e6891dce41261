"""Scheme 1 (Sections 3-4, 6.4): a gating network over linear experts, or one network in their
place, learning by feedback-error-learning on the cart. Its config and named experiments
(`config`), torch networks (`networks`), the eqns 1-6 reference and compiled step (`fel`), the
single network (`monolithic`), the closed loop (`loop`), summaries (`summary`) and `train` /
`evaluate` (`training`). May import manip.runs, manip.physics, manip.paper, manip.errors."""
from .config import EXPERIMENTS, GatingConfig, config_from_json, config_to_json
from .training import evaluate, train

__all__ = ["EXPERIMENTS", "GatingConfig", "config_from_json", "config_to_json", "evaluate", "train"]
