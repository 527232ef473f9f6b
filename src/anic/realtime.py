"""The observer and controller as a real-time loop calls them: one sample per call.

A 1 kHz loop on a real arm reads the joint encoders and the force sensor, asks for the
armature voltages, applies them and waits for the next tick. :class:`RealtimeController`
is that interface (``reset``, ``step``), in the spirit of Gymnasium's small stable API::

    ctrl = anic.RealtimeController("case1")          # any preset, TOML file or resolved config
    ctrl.reset()
    for k in range(n):
        u = ctrl.step(q_measured, F_measured)          # numpy in [rad], [N]; numpy out [V]

Each call runs :func:`anic.engine.update` (reference, ANIC Eqs. 41-71, drive limit) and the
NAO step (Eqs. 27-34) with that u, i.e. the same functions as the simulation loop, compiled
once; the observer is fed the voltage after the drive's limit. The scenario's plant, sensor
and delay models are not used (the real arm and sensors take their place); sample k is at
t = k dt from :meth:`reset`. ``benchmarks/bench_realtime.py`` measures the latency of
``step`` (docs/performance.md).

Safety: the returned voltage is always finite and within ``actuator.voltage_limit`` (when one is
set). The health rule is the run's (:class:`anic.metrics.Failure`, the functions beside it): divergence
as in the simulation loop (a non-finite state or voltage, or an observer state or voltage beyond
``simulation.max_state``), a commanded voltage beyond ``simulation.voltage_plausible`` after the
first second (as ``max_abs_voltage_V``) when no actuator limit is set, and a force error whose RMS over
the latest 0.5 s in contact (after the first 0.5 s of a contact; the running :class:`Monitor`) exceeds
the desired force. From the first such sample on the states are held, :attr:`healthy` is False
(:attr:`problem` says why, :attr:`failure` by which rule) and ``step`` returns 0 V until :meth:`reset`. :attr:`info` holds
what the sample used: the reference X_r [m], Ẋ_r [m/s], F_d [N], the force reference F_ref [N],
the contact mode per task axis (1 = contact) and the controller networks' outputs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

from ._setup import configure
from .control.blocks import CORE_OUTPUTS, ObserverInputs
from .engine import Model, init_state, update
from .errors import ArgumentError
from .metrics import CONTACT_SETTLE_S, OBSERVER_AFTER_S, Failure, bounded, failure, force_lost, voltage_implausible
from .scenario.build import build
from .scenario.resolve import resolve

#: what :attr:`RealtimeController.problem` says, by the rule that was broken
_PROBLEMS = {
    Failure.DIVERGED: "diverged at sample {k}: a state or the voltage left the finite/bounded region",
    Failure.VOLTAGE: "at sample {k} it commanded a voltage beyond simulation.voltage_plausible = {V:g} V (no actuator limit is set)",
    Failure.FORCE_LOST: "at sample {k} the force error's RMS over the latest 0.5 s in contact exceeded the desired force",
}


class Monitor(NamedTuple):
    """The force rule in running form (:func:`anic.metrics.force_lost` over the latest ~0.5 s in
    contact): along the wall normal, while in contact mode (0 outside it)."""

    t_contact: Any  # [s] the time since the contact's entry
    err2: Any  # [N²] the running mean of the squared force error (F_d − F_e)², time constant CONTACT_SETTLE_S
    F_d_abs: Any  # [N] the running mean of |F_d|, the same time constant

    @classmethod
    def zero(cls) -> Monitor:
        return cls(np.float64(0.0), np.float64(0.0), np.float64(0.0))

    def update(self, contact, F_d, F_e, dt) -> Monitor:
        """The monitor after a sample in which the controller's mode along the normal was ``contact``
        (0/1), the desired force ``F_d`` and the measured force ``F_e`` [N] (normal components)."""
        a = dt / CONTACT_SETTLE_S
        c = contact > 0.5
        e = F_d - F_e
        return Monitor(
            jnp.where(c, self.t_contact + dt, 0.0),
            jnp.where(c, self.err2 + a * (e * e - self.err2), 0.0),
            jnp.where(c, self.F_d_abs + a * (jnp.abs(F_d) - self.F_d_abs), 0.0),
        )

    def force_lost(self):
        """The force rule, judged from 2 CONTACT_SETTLE_S in contact on (the first half settles)."""
        return (self.t_contact >= 2.0 * CONTACT_SETTLE_S) & force_lost(jnp.sqrt(self.err2), self.F_d_abs)


class RealtimeController:
    """NAO + ANIC for one arm, one sample per :meth:`step`.

    ``source`` is a preset name, a TOML path, a resolved scenario (dict) or a built
    :class:`~anic.engine.Model`; ``overrides`` are dotted keys as for :func:`anic.resolve`.
    """

    def __init__(self, source: str | Path | dict | Model = "case1", overrides: dict[str, Any] | None = None, variant: str | None = None):
        configure()
        if isinstance(source, Model):
            self.model = source
        else:
            cfg = source if isinstance(source, dict) else resolve(source, overrides, variant)
            self.model = build(cfg)
        m = self.model
        self.n = int(m.q0.shape[0])  # joints
        self.d = int(np.shape(m.reference.X0)[0])  # task coordinates (fewer than n on a redundant arm)
        self._frame = None if m.reference.frame is None else np.asarray(m.reference.frame)
        self.dt = float(m.dt)
        _, os0, cs0, _ = init_state(m)
        x0, unravel = ravel_pytree((os0, cs0))

        info_keys = ("X_r", "dX_r", "F_d", *CORE_OUTPUTS, *m.controller.signals())

        def _step(x, mon: Monitor, failed, k, q, F_e, current):
            os_, cs = unravel(x)
            cs2, u, out = update(m, k, os_, cs, q, F_e, x3=current if m.measured_current else None)
            os2, _ = m.observer.step(os_, ObserverInputs(q=q, u=u, F_e=F_e, dt=m.dt))
            x2 = ravel_pytree((os2, cs2))[0]
            est = m.observer.estimate(os2)
            # the loop's divergence rule (engine._healthy) on what a real arm has: the observer's and the
            # controller's states finite, the estimate and u within the bound (a NaN or infinite u fails it)
            healthy = bounded(x2, [est.q, est.dq, est.i, u], m.max_state)
            mon = mon.update(out["contact"][0], out["F_d"][0], F_e[0], m.dt)
            # as max_abs_voltage_V: from t = OBSERVER_AFTER_S on (the start transient of the observer is not judged)
            late = k * m.dt >= OBSERVER_AFTER_S
            volt_bad = late & jnp.any(voltage_implausible(jnp.abs(u), m.voltage_plausible, m.actuator.limit_voltage))
            why = failure(healthy, volt_bad, mon.force_lost())
            bad = failed | (why > 0)
            info = {k_: out[k_] for k_ in info_keys}
            return jnp.where(bad, x, x2), mon, jnp.where(bad, 0.0, u), bad, why, info

        # the model is a constant of the compiled function: a call passes 4 small arrays; the jitted
        # function (not its ``Compiled`` object) takes JAX's C++ dispatch path
        self._step = jax.jit(_step)
        z, zd = np.zeros(self.n), np.zeros(self.d)
        jax.block_until_ready(self._step(x0, Monitor.zero(), np.bool_(False), np.int64(0), z, zd, z))  # compile now
        self._unravel = unravel
        self._init = jax.jit(lambda q0: ravel_pytree(init_state(m.replace(q0=q0))[1:3])[0])
        self.reset()

    def reset(self, q0=None) -> None:
        """Start again at sample 0: x̂1(0) = q0 (default: the scenario's initial pose), x̂2 = x̂3 = 0,
        weights 0, controller in free-space mode."""
        q0 = self.model.q0 if q0 is None else self._vector("q0", q0)
        self._x = self._init(jnp.asarray(q0, jnp.float64))
        self._mon = Monitor.zero()
        self._failed = np.bool_(False)
        self.problem: str | None = None  # why it is not healthy (None while it is)
        self.failure = Failure.NONE  # by which rule it is not healthy
        self._info = None
        self.k = 0
        self.failed_at: int | None = None  # sample index of the divergence, if any

    def _vector(self, name: str, v, size: int | None = None) -> np.ndarray:
        size = self.n if size is None else size
        a = np.asarray(v, dtype=np.float64)
        if a.shape != (size,):
            per = "joint" if size == self.n and name != "F_e" else "task axis"
            raise ArgumentError(name, f"expected {size} values (one per {per}), got shape {a.shape}")
        if not np.isfinite(a).all():
            raise ArgumentError(name, f"must be finite, got {a.tolist()}")
        return a

    def step(self, q, F_e, current=None) -> np.ndarray:
        """One sample: measured joint positions ``q`` [rad] and contact force ``F_e`` [N] (task
        axes) in, armature voltages u [V] out; the internal sample counter advances by one.
        ``current`` [A], the measured armature currents, is required by a controller built for a
        current sensor (the baselines: ``model.measured_current``) and refused by the others."""
        F = self._vector("F_e", F_e, self.d)
        if self._frame is not None:  # task axes -> the told wall's frame (controller.normal_nominal), in which the controller works
            F = self._frame @ F
        if self.model.measured_current:
            if current is None:
                raise ArgumentError(
                    "current",
                    "this controller is built for a current sensor: pass the measured armature currents [A], step(q, F_e, current)",
                )
            cur = self._vector("current", current)
        elif current is not None:
            raise ArgumentError(
                "current", "this controller estimates the currents (the NAO); it takes no measured current, call step(q, F_e)"
            )
        else:
            cur = np.zeros(self.n)
        x, mon, u, bad, why, info = self._step(self._x, self._mon, self._failed, np.int64(self.k), self._vector("q", q), F, cur)
        self._x, self._mon, self._info = x, mon, info
        if bad and not self._failed:
            self.failed_at = self.k
            self.failure = Failure(int(why))
            self.problem = _PROBLEMS[self.failure].format(dt=self.dt, k=self.k, V=float(self.model.voltage_plausible))
        self._failed = bad
        self.k += 1
        return np.asarray(u)

    @property
    def healthy(self) -> bool:
        """False from the first sample that broke the health rule (module docstring; then ``step``
        returns 0 V until :meth:`reset`); see :attr:`failed_at` and :attr:`problem`."""
        return not bool(self._failed)

    @property
    def info(self) -> dict[str, np.ndarray] | None:
        """What the last :meth:`step` used: ``X_r`` [m], ``dX_r`` [m/s], ``F_d`` [N], ``F_ref`` [N],
        ``contact`` (per task axis, 1 = contact), the controller's own outputs (its ``SIGNALS``: for
        the ANIC the networks' outputs ``nn1`` [N] and ``nn2`` [V], ...), ``healthy``; None before the
        first step."""
        if self._info is None:
            return None
        return {**{k: np.asarray(v) for k, v in self._info.items()}, "healthy": self.healthy}

    @property
    def state(self):
        """The current (observer, controller) states (pytrees of JAX arrays)."""
        return self._unravel(self._x)
