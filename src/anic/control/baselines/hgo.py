"""A linear high-gain observer for the baselines (and the ANIC + HGO pairing)."""

from __future__ import annotations

import jax.numpy as jnp

from ..._pytree import Pytree, pytree
from ..._types import Scalar, Vec
from ...world.motor import MotorParams
from ...world.robots.base import RobotModel
from ..blocks import Estimate, Observer, ObserverInputs

#: HGO time-scale ε [s]: error poles at the roots of s² + (a1/ε) s + a2/ε², i.e. a double pole at −1/ε = −60 rad/s.
HGO_EPS = 1.0 / 60.0
#: HGO coefficient a1 [-] (s² + a1 s + a2 = (s + 1)² in the ε-scaled time).
HGO_A1 = 2.0
#: HGO coefficient a2 [-].
HGO_A2 = 1.0


@pytree
class HGOState(Pytree):
    x1: Vec  # x̂1 [rad]
    x2: Vec  # x̂2 [rad/s]
    x3: Vec  # x̂3 [A], open-loop nominal current model


@pytree
class HighGainObserver(Observer):
    """Linear high-gain observer (Khalil) for q̇, plus an open-loop current model.

    Per joint, with ỹ = q − x̂1 (q measured) and u the applied voltage:

        x̂1' = x̂2 + (a1/ε) ỹ                         [rad/s]
        x̂2' = (a2/ε²) ỹ                              [rad/s²]
        L0 x̂3' = u − R0 x̂3 − K_B0 x̂2                 [V]   (nominal armature, open loop)

    The estimation error obeys x̃1'' + (a1/ε) x̃1' + (a2/ε²) x̃1 = q̈, so x̃ → 0 for constant
    velocity and x̃2 → a1 ε q̈ / a2 (= 0.033 s · q̈ with the defaults) for constant acceleration;
    no model enters the velocity channel, so unlike the NAO it has no model bias, only lag.
    x̂3 is only as good as the nominal R0, K_B0 (and ignores u_e): the baselines use a current
    sensor instead (``measured_current=True``); the ANIC+HGO pairing uses x̂3.

    Gains: a1 = 2, a2 = 1, ε = 1/60 s, i.e. a double pole at −60 rad/s with the NAO's first
    injection gain g1 = a1/ε = 120 1/s (module docstring). Explicit Euler at dt: the sampled
    error poles are the double root z = 1 − dt/ε = 0.94 (e^{−0.062}; the exact one is
    e^{−0.060}). The current model's pole −R0/L0 = −64 rad/s is sampled at 1 − 0.064.
    It has no network: ``step`` outputs nothing and :meth:`weights` is empty.
    """

    robot: RobotModel  # nominal robot (only for the engine's X̂ = P0(x̂1) record)
    motor: MotorParams  # nominal motor parameters
    a1: Scalar
    a2: Scalar
    eps: Scalar  # [s]

    def init(self, q0: Vec) -> HGOState:
        """x̂1(0) = q(0) (measured), x̂2(0) = 0 rad/s, x̂3(0) = 0 A, as the NAO (D11)."""
        z = jnp.zeros(q0.shape[0])
        return HGOState(x1=q0, x2=z, x3=z)

    def step(self, state: HGOState, inputs: ObserverInputs) -> tuple[HGOState, dict]:
        s, i = state, inputs
        m = self.motor
        y = i.q - s.x1
        d1 = s.x2 + (self.a1 / self.eps) * y
        d2 = (self.a2 / self.eps**2) * y
        d3 = (i.u - m.R * s.x3 - m.K_B * s.x2) / m.L
        return HGOState(x1=s.x1 + i.dt * d1, x2=s.x2 + i.dt * d2, x3=s.x3 + i.dt * d3), {}

    def estimate(self, state: HGOState) -> Estimate:
        return Estimate(state.x1, state.x2, state.x3)
