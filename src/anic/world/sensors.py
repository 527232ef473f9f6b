"""Sensors: what the controller measures (the drive, what the motors receive, is :mod:`anic.world.drive`).

All off in the paper's presets (ideal sensors). Each option is switched on
by a static flag set when the model is built (so an ideal run pays nothing for it), while
its size is an array leaf (so Monte Carlo studies can vary it without recompiling).

Measured joint positions: $q_m = Q(q + n_q)$, $n_q \\sim N(0, \\sigma_q^2)$, Q rounding to an
encoder of N counts per turn (step 2π/N). Measured force: $F_m = F_e + n_F$, then a first-order
low-pass $\\tau_F \\dot F_f = F_m - F_f$ (discretised exactly at dt). The noise of sample k is
drawn from ``fold_in(PRNGKey(seed), k)``: the same seed gives the same noise, whatever runs
before or beside it.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .._pytree import Pytree, pytree, static
from .._types import Key, Scalar


@pytree
class SensorParams(Pytree):
    encoder_step: Scalar  # rad (2 pi / counts)
    q_noise_std: Scalar  # rad
    force_noise_std: Scalar  # N
    force_filter_tau: Scalar  # s
    seed: Key  # uint32 key data
    quantise: bool = static(default=False)
    noisy: bool = static(default=False)
    filtered: bool = static(default=False)


def measure(p: SensorParams, F_filt, k, q, F_e, dt):
    """Measured (q_m, F_m) at sample k and the new filter state."""
    if p.noisy:
        key = jax.random.fold_in(jax.random.wrap_key_data(jnp.asarray(p.seed)), k)
        kq, kf = jax.random.split(key)
        q = q + p.q_noise_std * jax.random.normal(kq, q.shape, q.dtype)
        F_e = F_e + p.force_noise_std * jax.random.normal(kf, F_e.shape, F_e.dtype)
    if p.quantise:
        q = jnp.round(q / p.encoder_step) * p.encoder_step
    if p.filtered:
        a = 1.0 - jnp.exp(-dt / p.force_filter_tau)
        F_filt = F_filt + a * (F_e - F_filt)
        F_e = F_filt
    return q, F_e, F_filt
