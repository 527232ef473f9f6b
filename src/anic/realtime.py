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
first second (as ``max_abs_voltage_V``) when no actuator limit is set, a force error whose RMS over
the latest ~2 s in contact (the running :class:`Monitor`: from 0.5 s after the entry, as the run's
metric, judged from 1 s on) exceeds ``simulation.force_err_fraction`` (0.2) of the desired force, and a
position error (X_r minus the measured q through the nominal kinematics) whose RMS over the latest ~2 s
in free space (from t = 2 s on, judged after 1 s in free mode) exceeds ``simulation.position_err_max``
(0.05 m). From the first such sample on the states are held, :attr:`healthy` is False
(:attr:`problem` says why, :attr:`failure` by which rule) and ``step`` returns 0 V until :meth:`reset`. :attr:`info` holds
what the sample used: the reference X_r [m], Ẋ_r [m/s], F_d [N], the force reference F_ref [N],
the contact mode per task axis (1 = contact) and the controller networks' outputs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ._setup import configure
from .engine import Model
from .errors import ArgumentError
from .export import CBackend
from .metrics import Failure
from .rtstep import Monitor, Sample, sample_function
from .scenario.build import build
from .scenario.resolve import resolve

__all__ = ["Monitor", "RealtimeController"]

#: what :attr:`RealtimeController.problem` says, by the rule that was broken
_PROBLEMS = {
    Failure.DIVERGED: "diverged at sample {k}: a state or the voltage left the finite/bounded region",
    Failure.VOLTAGE: "at sample {k} it commanded a voltage beyond simulation.voltage_plausible = {V:g} V (no actuator limit is set)",
    Failure.FORCE_LOST: "at sample {k} the force error's RMS over the latest 2 s in contact exceeded "
    "simulation.force_err_fraction = {f:g} of the desired force",
    Failure.POSITION_LOST: "at sample {k} the position error's RMS over the latest 2 s in free space exceeded "
    "simulation.position_err_max = {x:g} m",
}


class RealtimeController:
    """NAO + ANIC for one arm, one sample per :meth:`step`.

    ``source`` is a preset name, a TOML path, a resolved scenario (dict) or a built
    :class:`~anic.engine.Model`; ``overrides`` are dotted keys as for :func:`anic.resolve`.
    ``backend``: ``"jax"`` (default: the sample compiled by XLA, called through JAX) or ``"c"`` (the
    same sample written as C by :func:`anic.export_c`, compiled with the machine's C compiler once,
    cached, and called through ctypes: the same interface, health rule and values, a tenth of the
    latency; docs/realtime.md).
    """

    def __init__(
        self,
        source: str | Path | dict | Model = "case1",
        overrides: dict[str, Any] | None = None,
        variant: str | None = None,
        backend: str = "jax",
    ):
        if backend not in ("jax", "c"):
            raise ArgumentError("backend", f"expected 'jax' or 'c', got {backend!r}")
        configure()
        if isinstance(source, Model):
            self.model = source
        else:
            cfg = source if isinstance(source, dict) else resolve(source, overrides, variant)
            self.model = build(cfg)
        m = self.model
        sample = sample_function(m)
        self.n, self.d = sample.n, sample.d  # joints; task coordinates (fewer than n on a redundant arm)
        self.dt = float(m.dt)
        self._unravel = sample.unravel
        self.info_keys = sample.info_keys
        if backend == "jax":
            self._backend: Any = _JaxBackend(sample)
        else:
            self._backend = CBackend(m, sample)
        self.backend = backend
        self.reset()

    def reset(self, q0=None) -> None:
        """Start again at sample 0: x̂1(0) = q0 (default: the scenario's initial pose), x̂2 = x̂3 = 0,
        weights 0, controller in free-space mode."""
        q0 = self.model.q0 if q0 is None else self._vector("q0", q0)
        self._backend.reset(np.asarray(q0, np.float64))
        self._failed = False
        self.problem: str | None = None  # why it is not healthy (None while it is)
        self.failure = Failure.NONE  # by which rule it is not healthy
        self._stepped = False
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
        u, bad, why = self._backend.step(self._vector("q", q), F, cur)
        self._stepped = True
        if bad and not self._failed:
            self.failed_at = self.k
            self.failure = Failure(int(why))
            m = self.model
            self.problem = _PROBLEMS[self.failure].format(
                dt=self.dt, k=self.k, V=float(m.voltage_plausible), f=float(m.force_err_fraction), x=float(m.position_err_max)
            )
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
        if not self._stepped:
            return None
        return {**dict(zip(self.info_keys, self._backend.info())), "healthy": self.healthy}

    @property
    def state(self):
        """The current (observer, controller) states (pytrees of JAX arrays)."""
        return self._unravel(jnp.asarray(self._backend.x))


class _JaxBackend:
    """The sample compiled by XLA (:func:`jax.jit`), called through JAX's dispatch."""

    def __init__(self, sample: Sample):
        # the model is a constant of the compiled function: a call passes a few small arrays; the jitted
        # function (not its ``Compiled`` object) takes JAX's C++ dispatch path
        self._step = jax.jit(sample.step)
        jax.block_until_ready(self._step(*sample.example_args()))  # compile now
        self._init = jax.jit(sample.init)

    def reset(self, q0) -> None:
        self.x = self._init(jnp.asarray(q0, jnp.float64))
        self._mon = Monitor.zero()
        self._failed = np.bool_(False)
        self._k = 0
        self._info: tuple = ()

    def step(self, q, F, cur):
        x, mon, u, bad, why, info = self._step(self.x, self._mon, self._failed, np.int64(self._k), q, F, cur)
        self.x, self._mon, self._info, self._failed = x, mon, info, bad
        self._k += 1
        return np.asarray(u), bool(bad), int(why)

    def info(self) -> tuple:
        return tuple(np.asarray(v) for v in self._info)
