"""Registers ``anic/Contact-v0`` with Gymnasium when it is installed (``import anic`` calls
:func:`register_gym`; nothing is imported from Gymnasium when it is not)."""

from __future__ import annotations

import importlib.util

ENV_ID = "anic/Contact-v0"


def register_gym() -> bool:
    """Register :data:`ENV_ID` (idempotent); False when Gymnasium is not installed."""
    if importlib.util.find_spec("gymnasium") is None:
        return False
    from gymnasium.envs.registration import register, registry

    if ENV_ID not in registry:
        register(id=ENV_ID, entry_point="anic.envs.contact:ContactEnv", vector_entry_point="anic.envs.vector:ContactVectorEnv")
    return True
