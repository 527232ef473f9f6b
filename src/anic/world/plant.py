"""The electrically driven robot manipulator (EDRM), Eqs. (7)-(8) and Sec. 5.2.

State ``PlantState(q [rad], dq [rad/s], i [A])``; input: armature voltages u [V].

$M(q)\\ddot q + C(q,\\dot q)\\dot q + G(q) + \\tau_f(\\dot q) + \\tau_d = K_T I - J^T(q) F_e$ (7)

$L \\dot I + R I + K_B \\dot q + u_e = u$ (8)

with friction $\\tau_f = F_v \\dot q + F_c \\tanh(\\dot q / v_s)$ (the paper's sign(.) smoothed
over ``v_smooth`` so that RK4 sees a Lipschitz right-hand side), disturbances
$\\tau_d, u_e$ as sums of a cos and a sin per joint, and the contact force F_e of the environment
block (:mod:`anic.world.contact`) evaluated on the *actual* kinematics, in the wall's frame.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .._pytree import Pytree, pytree
from .._types import Scalar, Vec
from .contact import Environment
from .drive import ActuatorParams, clamp_current, limit_current_rate
from .motor import MotorParams, current_rate, torque
from .robots.base import RobotModel, forward_dynamics, matvec, potential_energy, rmatvec


@pytree
class PlantState(Pytree):
    """q [rad], q̇ [rad/s], I [A], each (n,)."""

    q: Vec
    dq: Vec
    i: Vec


@pytree
class Disturbance(Pytree):
    """tau_d = scale (a cos(w t) + b sin(w t)) [N m]; u_e likewise [V] (Sec. 5.2)."""

    tau_cos: Vec
    tau_sin: Vec
    tau_freq: Vec
    u_cos: Vec
    u_sin: Vec
    u_freq: Vec
    scale: Scalar

    def tau(self, t):
        return self.scale * (self.tau_cos * jnp.cos(self.tau_freq * t) + self.tau_sin * jnp.sin(self.tau_freq * t))

    def voltage(self, t):
        return self.scale * (self.u_cos * jnp.cos(self.u_freq * t) + self.u_sin * jnp.sin(self.u_freq * t))


@pytree
class PlantParams(Pytree):
    """The actual (simulated) EDRM: robot, motors, friction, disturbances, the environment (a contact
    model in the wall's frame)."""

    robot: RobotModel
    motor: MotorParams
    viscous: Vec
    coulomb: Vec
    v_smooth: Scalar
    disturbance: Disturbance
    environment: Environment
    actuator: ActuatorParams | None = None  # current limit of the drive (drive.py), None = ideal


def friction(p: PlantParams, dq):
    """tau_f(q̇) in N m (Sec. 5.2): viscous plus smoothed Coulomb friction."""
    return p.viscous * dq + p.coulomb * jnp.tanh(dq / p.v_smooth)


def rhs(p: PlantParams, t, x: PlantState, u):
    """Time derivative of the plant state under voltage u (Eqs. 7-8)."""
    r = p.robot
    q, dq, i = x.q, x.dq, x.i
    X, J = jax.lax.optimization_barrier((r.fk(q), r.jacobian(q)))  # once, not in each consumer (docs/performance.md)
    F_e = p.environment.force(X, matvec(J, dq))
    tau = torque(p.motor, i) - friction(p, dq) - p.disturbance.tau(t) - rmatvec(J, F_e)
    ddq = forward_dynamics(r, q, dq, tau)
    di = current_rate(p.motor, i, dq, u, p.disturbance.voltage(t))
    if p.actuator is not None:
        di = limit_current_rate(p.actuator, i, di)
    return PlantState(dq, ddq, di)


def _axpy(a, x: PlantState, y: PlantState) -> PlantState:
    return PlantState(y.q + a * x.q, y.dq + a * x.dq, y.i + a * x.i)


def rk4_step(p: PlantParams, t, x: PlantState, u, dt, substeps: int = 1) -> PlantState:
    """Advance the plant by dt with u held constant (ZOH), ``substeps`` classic RK4 steps.

    With a current limit (``p.actuator``), the current is also held within ±I_max at the end of
    each step: the rate rule of :func:`anic.world.drive.limit_current_rate` alone acts on the stages,
    and a step that starts below the limit would overshoot it on a fast transient (16 A against a
    4 A limit at the first sample of Case 1, where di/dt ≈ 3·10⁴ A/s)."""
    h = dt / substeps
    for k in range(substeps):
        tk = t + k * h
        k1 = rhs(p, tk, x, u)
        k2 = rhs(p, tk + h / 2, _axpy(h / 2, k1, x), u)
        k3 = rhs(p, tk + h / 2, _axpy(h / 2, k2, x), u)
        k4 = rhs(p, tk + h, _axpy(h, k3, x), u)
        x = PlantState(
            x.q + h / 6 * (k1.q + 2 * k2.q + 2 * k3.q + k4.q),
            x.dq + h / 6 * (k1.dq + 2 * k2.dq + 2 * k3.dq + k4.dq),
            clamp_current(p.actuator, x.i + h / 6 * (k1.i + 2 * k2.i + 2 * k3.i + k4.i)),
        )
    return x


def contact_force(p: PlantParams, x: PlantState):
    """F_e (d,) [N], the force the arm exerts on the environment in state ``x`` (what a force sensor reads)."""
    r = p.robot
    return p.environment.force(r.fk(x.q), r.jacobian(x.q) @ x.dq)


def stored_energy(p: PlantParams, x: PlantState):
    """Kinetic + gravitational + magnetic + contact energy in J."""
    r = p.robot
    return 0.5 * x.dq @ r.mass(x.q) @ x.dq + potential_energy(r, x.q) + 0.5 * jnp.sum(p.motor.L * x.i**2) + p.environment.energy(r.fk(x.q))


def power_balance(p: PlantParams, t, x: PlantState, u):
    """Power terms in W: ``(supplied, dissipated, conversion)``.

    supplied = u·I - u_e·I - τ_d·q̇; dissipated = R I² + τ_f·q̇ + the environment's dissipation;
    conversion = (K_T - K_B) I·q̇, the power an electromechanical conversion with
    K_T ≠ K_B (in SI) creates. dE/dt = supplied - dissipated + conversion.
    """
    i, dq = x.i, x.dq
    supplied = u @ i - p.disturbance.voltage(t) @ i - p.disturbance.tau(t) @ dq
    X, dX = p.robot.fk(x.q), p.robot.jacobian(x.q) @ dq
    dissipated = jnp.sum(p.motor.R * i**2) + friction(p, dq) @ dq + p.environment.dissipation(X, dX)
    conversion = jnp.sum((p.motor.K_T - p.motor.K_B) * i * dq)
    return supplied, dissipated, conversion
