"""Neuro-adaptive observer (NAO), Eqs. (25)-(34), as printed and corrected.

Inputs per sample: measured joint positions q = x1 [rad], the applied voltage u [V] and
the measured contact force F_e [N]. State: estimates x̂1 [rad], x̂2 [rad/s], x̂3 and the
weights Ŵ_o (N_s x 3n). The network input is (x1, x̂2, x̂3) as in Table 1.

**As printed** (Eqs. 17, 27, 34), per joint with ỹ = q - x̂1 and h = Ŵ_o^T φ_o:

    x̂1' = x̂2 + g1 ỹ + h1
    x̂2' = x̂3 + M0^-1(-C0(q, x̂2) x̂2 - G0 - J^T F_e) + g2 ỹ + h2
    x̂3' = L0^-1 u + g3 ỹ + h3
    Ŵ_o' = k_W [φ ỹ^T C + γ ‖ỹ‖ Ŵ_o]                                   (34)

Here x̂3 is a lumped acceleration, not the current (Eq. 17 treats M0^-1 K_T = I and
moves -L^-1(R I + K_B q̇) into the unknown part), and (34) adapts only the first block.

**Corrected** (flags ``motor_model`` and ``update_law``; docs/paper-deviations.md D2, D3):

    x̂2' = M0^-1(K_T0 x̂3 - C0(q, x̂2) x̂2 - G0 - J^T F_e) + g2 ỹ + h2
    x̂3' = L0^-1(u - R0 x̂3 - K_B0 x̂2) + g3 K_T0^-1 M0(q) ỹ + h3
    Ŵ_o' = k_W [φ (0, 0, ι3)^T - γ ‖ỹ‖ Ŵ_o]

where ι3 is the output injection of the current channel (g3 K_T0^-1 M0 ỹ). This is the
gradient law of Abdollahi, Talebi & Patel (IEEE TNN 2006), Ŵ' = -η φ ỹ^T C A'^-1 - ρ‖ỹ‖Ŵ,
with C A'^-1 = (0, 0, -1/g3) per joint, rescaled by g3^2 so that k_W keeps the size of
the paper's rate; the leakage sign is the stabilising one. The observer is integrated
with explicit Euler at the control period (the measured q, u and F_e are samples).
"""

from __future__ import annotations

from typing import ClassVar

import jax.numpy as jnp
from jaxtyping import Float

from .._pytree import Pytree, pytree, static
from .._types import Array, Scalar, Vec, Weights
from ..world.motor import MotorParams
from ..world.robots.base import RobotModel, bias, inv, matvec, norm, rmatvec
from .blocks import Estimate, Observer, ObserverInputs
from .rbf import RBF, features, output


@pytree
class ObserverState(Pytree):
    """x̂1 [rad], x̂2 [rad/s], x̂3 [A] (a lumped acceleration as printed), each (n,); Ŵ_o (N, 3n)."""

    x1: Vec
    x2: Vec
    x3: Vec
    W: Weights


@pytree
class NAO(Observer):
    """The neuro-adaptive observer (module docstring) as an observer block of the engine."""

    robot: RobotModel  # nominal robot model
    motor: MotorParams  # nominal motor parameters
    gains: Float[Array, 3]  # (g1, g2, g3) [1/s, 1/s², 1/s³]
    k_W: Scalar
    gamma: Scalar
    net: RBF
    motor_model: bool = static(default=True)
    update_law: bool = static(default=True)
    learn: bool = static(default=True)
    scaled_inputs: bool = static(
        default=True
    )  # the network inputs scaled into its centres' range, so that the Gaussians respond (D23; Table 1: raw)

    SIGNALS: ClassVar[dict[str, tuple[str, str]]] = {"nn_o": ("-", "observer network output Ŵ_o^T φ_o (3n)")}

    def init(self, q0: Vec) -> ObserverState:
        """x̂1(0) = q(0) (measured), x̂2(0) = 0 rad/s, x̂3(0) = 0 (Sec. 5.2), Ŵ_o(0) = 0 (Table 1)."""
        n = q0.shape[0]
        z = jnp.zeros(n)
        return ObserverState(q0, z, z, jnp.zeros((self.net.centers.shape[0], 3 * n)))

    def step(self, state: ObserverState, inputs: ObserverInputs) -> tuple[ObserverState, dict]:
        """One explicit-Euler step of length dt (:func:`step`); outputs ``nn_o`` = Ŵ_o^T φ_o."""
        new, h = step(self, state, inputs.q, inputs.u, inputs.F_e, inputs.dt)
        return new, {"nn_o": h}

    def estimate(self, state: ObserverState) -> Estimate:
        return Estimate(state.x1, state.x2, state.x3)

    def weights(self, state: ObserverState) -> dict:
        return {"W_o": state.W}


#: scales of the ``scaled`` network input (observer.inputs): angle, velocity, current
INPUT_SCALES = (jnp.pi, 2.0, 10.0)  # rad, rad/s, A


def network_input(p: NAO, q, x2, x3):
    """χ̂_o = (x1, x̂2, x̂3) (Table 1); with ``scaled_inputs`` the angles are wrapped to ±π and
    every block is divided by :data:`INPUT_SCALES`, so that it stays inside the centres' range."""
    if not p.scaled_inputs:
        return jnp.concatenate([q, x2, x3])
    wrapped = jnp.arctan2(jnp.sin(q), jnp.cos(q))
    a, v, i = INPUT_SCALES
    return jnp.concatenate([wrapped / a, x2 / v, x3 / i])


def rates(p: NAO, s: ObserverState, q, u, F_e):
    """Time derivatives (x̂1', x̂2', x̂3', Ŵ_o') of the observer and the NN output."""
    r, m = p.robot, p.motor
    n = q.shape[0]
    g1, g2, g3 = p.gains[0], p.gains[1], p.gains[2]
    y_err = q - s.x1
    phi = features(p.net, network_input(p, q, s.x2, s.x3))
    h = output(s.W, phi)
    h1, h2, h3 = h[:n], h[n : 2 * n], h[2 * n :]
    M0 = r.mass(q)
    Minv = inv(M0)
    known = -bias(r, q, s.x2) - rmatvec(r.jacobian(q), F_e)
    d1 = s.x2 + g1 * y_err + h1
    if p.motor_model:
        inj3 = g3 * matvec(M0, y_err) / m.K_T
        d2 = matvec(Minv, m.K_T * s.x3 + known) + g2 * y_err + h2
        d3 = (u - m.R * s.x3 - m.K_B * s.x2) / m.L + inj3 + h3
    else:
        inj3 = g3 * y_err
        d2 = s.x3 + matvec(Minv, known) + g2 * y_err + h2
        d3 = u / m.L + inj3 + h3
    if not p.learn:
        dW = jnp.zeros_like(s.W)
    elif p.update_law:
        e = jnp.concatenate([jnp.zeros(2 * n), inj3])
        dW = p.k_W * (jnp.outer(phi, e) - p.gamma * norm(y_err) * s.W)
    else:
        e = jnp.concatenate([y_err, jnp.zeros(2 * n)])  # ỹ^T C
        dW = p.k_W * (jnp.outer(phi, e) + p.gamma * norm(y_err) * s.W)
    return ObserverState(d1, d2, d3, dW), h


def step(p: NAO, s: ObserverState, q, u, F_e, dt) -> tuple[ObserverState, object]:
    """One explicit-Euler step of length dt; returns the new state and Ŵ_o^T φ_o."""
    d, h = rates(p, s, q, u, F_e)
    new = ObserverState(s.x1 + dt * d.x1, s.x2 + dt * d.x2, s.x3 + dt * d.x3, s.W + dt * d.W)
    return new, h
