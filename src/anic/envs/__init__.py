"""Gymnasium environments on anic's engine (needs ``anic[gym]``; docs/gym.md).

- :class:`ContactEnv` (``gymnasium.make("anic/Contact-v0", scenario=..., **overrides)``): one arm,
  armature voltages in, measurements and the reference out, the tuner's objective as reward;
- :class:`ResidualANIC`: a wrapper whose action adds to the scenario's controller's voltage;
- :class:`ContactVectorEnv` (``gymnasium.make_vec("anic/Contact-v0", num_envs=B,
  vectorization_mode="vector_entry_point")``): B environments stepped in one compiled call;
- :mod:`anic.envs.core`: the pure functions all three run (``reset``, ``step``), for ``jax.vmap`` and
  ``jax.grad`` of your own.

``import anic`` registers ``anic/Contact-v0`` when Gymnasium is installed (:func:`register`, which is idempotent).
"""

from __future__ import annotations

from .._registration import ENV_ID as ENV_ID
from .._registration import register_gym as register
from .contact import ContactEnv as ContactEnv
from .residual import ResidualANIC as ResidualANIC
from .vector import ContactVectorEnv as ContactVectorEnv

__all__ = ["ENV_ID", "ContactEnv", "ContactVectorEnv", "ResidualANIC", "register"]

register()
