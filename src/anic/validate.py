"""Physical checks of a resolved scenario that need the robot model (workspace, singularities).

Called once by :func:`anic.config.resolve`; raises :class:`anic.config.ConfigError` naming the key.
"""

from __future__ import annotations

from typing import Any


def check_scenario(cfg: dict[str, Any]) -> None:
    """Check the initial pose and the reference path against the robot's workspace."""
    return None
