"""The real-time controller's one sample as one pure function: what :class:`anic.RealtimeController`
compiles with JAX and what ``anic export`` writes as C (:mod:`anic.export`) — one definition, two
backends, so the C cannot drift from the Python.

:func:`sample_function` returns ``step(x, mon, failed, k, q, F_e, current) -> (x', mon', u, bad, why,
info)``: ``x`` the observer's and the controller's states packed into one vector, ``mon`` the running
force monitor (:class:`Monitor`), ``failed`` whether an earlier sample broke the health rule, ``k``
the sample index; ``q`` [rad], ``F_e`` [N] along the *task* axes, ``current`` [A] (read only by a
controller built for a current sensor). One sample = :func:`anic.engine.update` (reference, ANIC
Eqs. 41-71, drive limit) and the NAO step (Eqs. 27-34) with that u, then the health rule
(:class:`anic.metrics.Failure`): from the first bad sample the state is held and u = 0.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

from .control.blocks import CORE_OUTPUTS, ObserverInputs
from .engine import Model, init_state, nominal_robot, update
from .metrics import (
    CONTACT_SETTLE_S,
    FORCE_JUDGED_AFTER_S,
    FORCE_WINDOW_S,
    FREE_AFTER_S,
    OBSERVER_AFTER_S,
    POSITION_JUDGED_AFTER_S,
    POSITION_WINDOW_S,
    bounded,
    failure,
    force_lost,
    position_axes,
    position_lost,
    voltage_implausible,
)

__all__ = ["MONITOR_FIELDS", "Monitor", "Sample", "sample_function"]


class Monitor(NamedTuple):
    """The force and position rules in running form, over the windows of the run's metrics: the force
    error along the wall normal from CONTACT_SETTLE_S after a contact's entry on (while in contact mode;
    0 outside it), the position error in free mode on every axis from t = FREE_AFTER_S on (0 in
    contact). Each is a running mean that averages everything since its window opened until it spans
    its memory (FORCE_WINDOW_S, POSITION_WINDOW_S), and forgets with that time constant from then on;
    it is judged once it has FORCE_JUDGED_AFTER_S (POSITION_JUDGED_AFTER_S) of samples
    (:func:`anic.metrics.force_lost`, :func:`anic.metrics.position_lost`)."""

    t_contact: Any  # [s] the time since the contact's entry
    err2: Any  # [N²] the running mean of the squared force error (F_d − F_e)²
    F_d_abs: Any  # [N] the running mean of |F_d|, the same weights
    t_free: Any  # [s] the time in free mode since the window opened (the latest exit, or t = FREE_AFTER_S)
    pos2: Any  # [m²] the running mean of |X_r − X|² (position axes)

    @classmethod
    def zero(cls) -> Monitor:
        return cls(*(np.float64(0.0) for _ in cls._fields))

    def update(self, contact, F_d, F_e, free, e_pos2, t, dt) -> Monitor:
        """The monitor after sample time ``t`` [s], in which the controller's mode along the normal was
        ``contact`` (0/1), the desired force ``F_d`` and the measured force ``F_e`` [N] (normal
        components), ``free`` whether every axis was in free mode and ``e_pos2`` [m²] the squared
        position error."""
        c = contact > 0.5
        t_c = jnp.where(c, self.t_contact + dt, 0.0)
        on_f = c & (t_c >= CONTACT_SETTLE_S)
        a = dt / jnp.clip(t_c - CONTACT_SETTLE_S + dt, dt, FORCE_WINDOW_S)
        e = F_d - F_e
        on_x = free & (t >= FREE_AFTER_S)
        t_f = jnp.where(on_x, self.t_free + dt, 0.0)
        b = dt / jnp.clip(t_f, dt, POSITION_WINDOW_S)
        return Monitor(
            t_c,
            jnp.where(on_f, self.err2 + a * (e * e - self.err2), 0.0),
            jnp.where(on_f, self.F_d_abs + a * (jnp.abs(F_d) - self.F_d_abs), 0.0),
            t_f,
            jnp.where(on_x, self.pos2 + b * (e_pos2 - self.pos2), 0.0),
        )

    def force_lost(self, fraction):
        """The force rule on the running mean, once it holds FORCE_JUDGED_AFTER_S of samples."""
        judged = self.t_contact >= CONTACT_SETTLE_S + FORCE_JUDGED_AFTER_S
        return judged & force_lost(jnp.sqrt(self.err2), self.F_d_abs, fraction)

    def position_lost(self, bound):
        """The position rule on the running mean, once it holds POSITION_JUDGED_AFTER_S of samples."""
        return (self.t_free >= POSITION_JUDGED_AFTER_S) & position_lost(jnp.sqrt(self.pos2), bound)


#: :class:`Monitor`'s fields in words, in order (the exported C's ``mon`` array says them)
MONITOR_FIELDS = {
    "t_contact": "time in contact [s]",
    "err2": "mean squared force error [N^2]",
    "F_d_abs": "mean |F_d| [N]",
    "t_free": "time in free space since t = 2 s or the latest exit [s]",
    "pos2": "mean squared position error [m^2]",
}
assert tuple(MONITOR_FIELDS) == Monitor._fields


class Sample(NamedTuple):
    """The pieces of one model's sample function (:func:`sample_function`)."""

    step: Any  # the pure function (module docstring)
    init: Any  # q0 [rad] -> the packed state x at sample 0
    x0: Any  # the packed state at the scenario's pose
    unravel: Any  # x -> (observer state, controller state)
    info_keys: tuple  # the names of ``info``, in order
    n: int  # joints
    d: int  # task coordinates

    def example_args(self):
        """Arguments of the shapes and dtypes ``step`` takes (for tracing)."""
        z, zd = np.zeros(self.n), np.zeros(self.d)
        return (np.asarray(self.x0), Monitor.zero(), np.bool_(False), np.int64(0), z, zd, z)


def sample_function(m: Model) -> Sample:
    """The real-time sample of model ``m`` (module docstring)."""
    n = int(m.q0.shape[0])
    d = int(np.shape(m.reference.X0)[0])
    frame = None if m.reference.frame is None else jnp.asarray(m.reference.frame)
    robot, P = nominal_robot(m), position_axes(d)
    _, os0, cs0, _ = init_state(m)
    x0, unravel = ravel_pytree((os0, cs0))
    info_keys = ("X_r", "dX_r", "F_d", *CORE_OUTPUTS, *m.controller.signals())

    def step(x, mon: Monitor, failed, k, q, F_e, current):
        if frame is not None:  # task axes -> the told wall's frame (controller.normal_nominal), in which the controller works
            F_e = frame @ F_e
        os_, cs = unravel(x)
        cs2, u, out = update(m, k, os_, cs, q, F_e, x3=current if m.measured_current else None)
        os2, _ = m.observer.step(os_, ObserverInputs(q=q, u=u, F_e=F_e, dt=m.dt))
        x2 = ravel_pytree((os2, cs2))[0]
        est = m.observer.estimate(os2)
        # the loop's divergence rule (engine._healthy) on what a real arm has: the observer's and the
        # controller's states finite, the estimate and u within the bound (a NaN or infinite u fails it)
        healthy = bounded(x2, [est.q, est.dq, est.i, u], m.max_state)
        # the position error as the metrics': the reference minus the measured q through the nominal kinematics
        e_pos = (out["X_r"] - robot.fk(q))[:P]
        free = jnp.all(out["contact"] < 0.5)
        t = k * m.dt
        mon = mon.update(out["contact"][0], out["F_d"][0], F_e[0], free, jnp.sum(e_pos * e_pos), t, m.dt)
        # as max_abs_voltage_V: from t = OBSERVER_AFTER_S on (the start transient of the observer is not judged)
        volt_bad = (t >= OBSERVER_AFTER_S) & jnp.any(voltage_implausible(jnp.abs(u), m.voltage_plausible, m.actuator.limit_voltage))
        why = failure(healthy, volt_bad, mon.force_lost(m.force_err_fraction), mon.position_lost(m.position_err_max))
        bad = failed | (why > 0)
        info = tuple(jnp.asarray(out[k_], jnp.float64) for k_ in info_keys)
        return jnp.where(bad, x, x2), mon, jnp.where(bad, 0.0, u), bad, why, info

    def init(q0):
        return ravel_pytree(init_state(m.replace(q0=q0))[1:3])[0]

    return Sample(step, init, x0, unravel, info_keys, n, d)
