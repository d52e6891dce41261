"""Registers the payload environments with gymnasium: ``manip/PayloadArm-v0`` and
``manip/PayloadCart-v0``, each with a native vector entry point (``gymnasium.make_vec(ID, N,
vectorization_mode="vector_entry_point")``). The entry points are strings, so the environment
modules load only when one is made."""
from __future__ import annotations

import gymnasium

IDS = {"manip/PayloadArm-v0": "PayloadArm", "manip/PayloadCart-v0": "PayloadCart"}


def register_envs() -> None:
    """Register both environments (once; again is a no-op)."""
    for env_id, name in IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=f"manip.envs.payload_env:{name}Env",
                               vector_entry_point=f"manip.envs.vector:{name}VectorEnv")
