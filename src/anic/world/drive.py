"""The drive: what the motors receive from the commanded voltages.

All off in the paper's presets (unlimited voltage and current, no delay). Each option is switched on
by a static flag set when the model is built (so an ideal run pays nothing for it), while its size is
an array leaf (so Monte Carlo studies can vary it without recompiling).

The voltage is clipped to ±V_max; a current limit stops the armature current from growing beyond
±I_max (the drive cuts the voltage back; in the plant's RHS, dI/dt = 0 at the limit, and the current
is held within ±I_max at the end of every integration step); a delay of d samples applies at t_k the
voltage computed at t_(k-d) (zero before the first; :func:`anic.engine.delayed`).
"""

from __future__ import annotations

import jax.numpy as jnp

from .._pytree import Pytree, pytree, static
from .._types import Scalar


@pytree
class ActuatorParams(Pytree):
    voltage_limit: Scalar  # V
    current_limit: Scalar  # A
    delay_samples: int = static(default=0)
    limit_voltage: bool = static(default=False)
    limit_current: bool = static(default=False)


def saturate(p: ActuatorParams, u):
    """Voltage limit ±V_max (no-op when off)."""
    return jnp.clip(u, -p.voltage_limit, p.voltage_limit) if p.limit_voltage else u


def clamp_current(p: ActuatorParams | None, i):
    """The current held within ±I_max (the drive's limiter; identity without a limit)."""
    if p is None or not p.limit_current:
        return i
    return jnp.clip(i, -p.current_limit, p.current_limit)


def limit_current_rate(p: ActuatorParams, i, di):
    """Current limit: dI/dt may not push |I| beyond I_max."""
    if not p.limit_current:
        return di
    return jnp.where((jnp.abs(i) >= p.current_limit) & (di * i > 0), 0.0, di)
