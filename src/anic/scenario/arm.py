"""The scenario's arm: the paper's two-link arm or a URDF chain (``robot.*``), loaded once per file.

A URDF is parsed by :func:`anic.load_robot` (Pinocchio; the dynamics run in JAX) and cached per file
version and settings, so that the many resolves of a Monte Carlo study load it once.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..world.robots.chain import Chain, load_robot
from ..world.robots.pose import POSE_AXES, PoseTask

__all__ = ["TWO_LINK", "chain_task_dim", "is_pose", "joint_count", "reference_orientation", "robot_chain", "task_dim", "task_model"]

#: what an arm of the paper's kind is called in messages
TWO_LINK = "the paper's two-link arm"


def robot_chain(cfg: Mapping[str, Any]) -> Chain | None:
    """The nominal :class:`anic.Chain` of a scenario with ``robot.urdf`` (parsed once per file
    version and settings), or None for the paper's two-link arm. Raises :class:`ConfigError`."""
    if not cfg["robot.urdf"]:
        return None
    path = Path(cfg["robot.urdf"])
    if not path.is_file():
        raise ConfigError("robot.urdf", f"robot description {str(path)!r} not found")
    if not cfg["robot.end_effector"]:
        raise ConfigError("robot.end_effector", "must name the URDF link or frame whose origin is the task point (robot.urdf is set)")
    axes = tuple(cfg["robot.task_axes"])
    try:
        return _chain(
            str(path),
            path.stat().st_mtime_ns,
            cfg["robot.end_effector"],
            tuple(cfg["robot.gravity"]),
            None if is_pose(cfg) else axes or None,
        )
    except ImportError as e:  # Pinocchio missing: one line naming the extra
        raise ConfigError("robot.urdf", str(e)) from None
    except ValueError as e:
        text = str(e)
        key = (
            "robot.end_effector" if text.startswith("end_effector") else "robot.task_axes" if text.startswith("task_axes") else "robot.urdf"
        )
        raise ConfigError(key, text) from None


def is_pose(cfg: Mapping[str, Any]) -> bool:
    """True for the pose task of a spatial arm (``robot.task_axes = [x, y, z, rx, ry, rz]``)."""
    return tuple(cfg["robot.task_axes"]) == POSE_AXES


def task_model(cfg: Mapping[str, Any]) -> Chain | PoseTask | None:
    """The nominal arm's kinematics in task coordinates (a Chain, or its :class:`PoseTask` with the
    reference orientation of the initial pose), or None for the paper's arm."""
    chain = robot_chain(cfg)
    if chain is None or not is_pose(cfg):
        return chain
    return PoseTask(chain, reference_orientation(chain, cfg["initial.q"]))


def reference_orientation(chain: Chain, q0) -> np.ndarray:
    """A pose task's reference orientation: the end effector's rotation at the initial pose ``q0``."""
    return np.asarray(PoseTask(chain, np.eye(3)).rotation(np.asarray(q0, float)))


def joint_count(cfg: Mapping[str, Any]) -> int:
    """n, the arm's number of joints."""
    chain = robot_chain(cfg)
    return 2 if chain is None else chain.n


def task_dim(cfg: Mapping[str, Any]) -> int:
    """d, the number of task coordinates (= n for the square Jacobian of Sec. 2.2)."""
    return chain_task_dim(robot_chain(cfg), is_pose(cfg))


def chain_task_dim(chain: Chain | None, pose: bool) -> int:
    """:func:`task_dim` of an arm already loaded (``chain``, None for the paper's arm; ``pose``: a pose task)."""
    return 2 if chain is None else 6 if pose else len(chain.task_axes)


@functools.lru_cache(maxsize=32)
def _chain(path: str, mtime_ns: int, end_effector: str, gravity: tuple, task_axes: tuple | None) -> Chain:
    return load_robot(path, end_effector, gravity=gravity, task_axes=task_axes)
