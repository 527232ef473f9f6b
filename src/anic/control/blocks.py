"""The block interfaces of the closed loop: what a controller and an observer must provide.

A block is an immutable pytree of parameters (arrays as leaves, flags and sizes static, see
:func:`anic.pytree`) with pure methods; its state is a separate pytree that ``init`` makes and
``step`` returns anew, as diffrax's ``AbstractSolver`` declares ``init`` and ``step``. The engine
(:mod:`anic.engine`) calls, per control sample k (t_k = k dt)::

    est          = observer.estimate(obs_state)                       # x̂1, x̂2, x̂3 of t_k
    ctrl_state, u, out = controller.step(ctrl_state, ControlInputs(...))   # u [V] for [t_k, t_k+1)
    obs_state, obs_out = observer.step(obs_state, ObserverInputs(...))      # to t_k+1

and records a common core of signals (q, the estimates, F_e, u, X_r, F_d, and the controller's
``contact`` and ``F_ref``) plus each block's own outputs named in its :attr:`SIGNALS`; network
weights are recorded from :meth:`weights` (empty for a block without networks).

To add a controller: subclass :class:`Controller` in a file of :mod:`anic.control` (or your own),
decorate it with :func:`anic.pytree`, and register a factory in :mod:`anic.scenario.blocks`
(docs/architecture.md has the worked example that the tests run).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar

from .._pytree import Pytree, pytree
from .._types import Scalar, TaskVec, Vec

__all__ = ["CORE_OUTPUTS", "ControlInputs", "Controller", "Estimate", "Observer", "ObserverInputs"]

#: Outputs every controller's ``step`` returns (recorded in the common core): the contact mode per
#: task axis (0/1 float) and the force reference F_ref [N] per task axis (wall's frame).
CORE_OUTPUTS = ("contact", "F_ref")


@pytree
class ControlInputs(Pytree):
    """What a controller receives at sample k. Task quantities are in the wall's frame (the first
    axis is the wall's normal, into the wall), n joints, d task axes.

    - ``X_r`` (d,) [m], ``dX_r`` (d,) [m/s]: the reference and its velocity at t_k;
    - ``F_d`` (d,) [N]: the desired contact force (along the normal: ``F_d[0]``);
    - ``q`` (n,) [rad]: the measured joint positions;
    - ``dq_hat`` (n,) [rad/s], ``i_hat`` (n,) [A]: the velocity and current estimates (the observer's
      x̂2 and x̂3, or the true / measured values where the loop is built so);
    - ``F_e`` (d,) [N]: the measured contact force the arm exerts on the environment;
    - ``dt`` [s]: the sample period.
    """

    X_r: TaskVec
    dX_r: TaskVec
    F_d: TaskVec
    q: Vec
    dq_hat: Vec
    i_hat: Vec
    F_e: TaskVec
    dt: Scalar


@pytree
class ObserverInputs(Pytree):
    """What an observer receives at sample k: the measured joint positions ``q`` (n,) [rad], the
    voltage applied over [t_k, t_k+1) ``u`` (n,) [V], the measured contact force ``F_e`` (d,) [N] and
    the sample period ``dt`` [s]; its ``step`` advances the estimate to t_k+1."""

    q: Vec
    u: Vec
    F_e: TaskVec
    dt: Scalar


@pytree
class Estimate(Pytree):
    """An observer's estimate: joint positions ``q`` [rad], velocities ``dq`` [rad/s] and armature
    currents ``i`` [A], each (n,)."""

    q: Vec
    dq: Vec
    i: Vec


class Controller(Pytree, ABC):
    """A controller block: from the measured state and the reference, the armature voltages.

    :attr:`SIGNALS` names the outputs of ``step`` the engine records beside the common core, with
    unit and description; they must not reuse a core signal's name. :attr:`TASK_SIGNALS` says
    which of them are per task axis (columns ``_n``, ``_t1``, ...) rather than per joint (``_1``, ...).
    The engine asks :meth:`signals` and :meth:`task_signals`, which a block with sub-blocks extends."""

    SIGNALS: ClassVar[dict[str, tuple[str, str]]] = {}
    TASK_SIGNALS: ClassVar[frozenset[str]] = frozenset()

    def signals(self) -> dict[str, tuple[str, str]]:
        """The outputs this block records (its class's :attr:`SIGNALS`, and a sub-block's, e.g. the ANIC's contact law)."""
        return dict(type(self).SIGNALS)

    def task_signals(self) -> frozenset[str]:
        """Which of :meth:`signals` are per task axis."""
        return type(self).TASK_SIGNALS

    @abstractmethod
    def init(self, n: int) -> Any:
        """The state at the first sample, for an arm of ``n`` joints."""

    @abstractmethod
    def step(self, state: Any, inputs: ControlInputs) -> tuple[Any, Vec, dict[str, Any]]:
        """One sample: ``(new state, u (n,) [V], outputs)``; outputs hold at least
        :data:`CORE_OUTPUTS` and every name of :attr:`SIGNALS`."""

    def weights(self, state: Any) -> dict[str, Any]:
        """The network weights to record (name -> array); a block without networks has none."""
        return {}

    def at_pose(self, q0: Any) -> Controller:
        """The block with the parameters it derives once from the start pose ``q0`` [rad] (the build calls
        it; none by default)."""
        return self


class Observer(Pytree, ABC):
    """An observer block: from the measured q, the applied u and the measured F_e, the estimate of the
    joint velocities and currents (:meth:`estimate`). :attr:`SIGNALS` and :attr:`TASK_SIGNALS`
    as for :class:`Controller`."""

    SIGNALS: ClassVar[dict[str, tuple[str, str]]] = {}
    TASK_SIGNALS: ClassVar[frozenset[str]] = frozenset()

    def signals(self) -> dict[str, tuple[str, str]]:
        """The outputs this block records (its class's :attr:`SIGNALS`)."""
        return dict(type(self).SIGNALS)

    def task_signals(self) -> frozenset[str]:
        """Which of :meth:`signals` are per task axis."""
        return type(self).TASK_SIGNALS

    @abstractmethod
    def init(self, q0: Vec) -> Any:
        """The state at the first sample, from the measured initial joint positions ``q0`` [rad]."""

    @abstractmethod
    def step(self, state: Any, inputs: ObserverInputs) -> tuple[Any, dict[str, Any]]:
        """Advance the estimate by one sample: ``(new state, outputs)`` (every name of :attr:`SIGNALS`)."""

    @abstractmethod
    def estimate(self, state: Any) -> Estimate:
        """The estimate held in ``state``."""

    def weights(self, state: Any) -> dict[str, Any]:
        """The network weights to record (name -> array); none for an observer without a network."""
        return {}
