"""The rigid-arm interface that the plant, the observer and the controller use.

A robot model is an immutable pytree with the functions of Eqs. (7), (12)-(13):
``mass(q)`` M(q), ``coriolis(q, dq)`` C(q, q̇) (Christoffel form, so that Ṁ - 2C is
skew, Property 2), ``gravity(q)`` G(q), ``fk(q)`` X = P(q), ``jacobian(q)`` J(q) and
``jacobian_dot(q, dq)`` J̇(q, q̇), and optionally ``forward_dynamics(q, dq, tau)``, a closed form
of q̈ = M⁻¹(τ − C q̇ − G) (:func:`forward_dynamics`). The paper's controller needs a square,
invertible J (task space of dimension n, Sec. 2.2); an arm with more joints than task coordinates gets
J's dynamically consistent inverse and a null-space term instead (:mod:`anic.control.redundancy`, D30). ``check_robot`` tests a model
numerically, as Gymnasium's ``check_env`` tests an environment, and raises :class:`anic.RobotModelError`.
"""

from __future__ import annotations

from typing import Protocol

import jax
import jax.numpy as jnp
import numpy as np

from ..._pytree import Pytree, pytree
from ..._setup import configure
from ..._types import TaskMat, Vec
from ...errors import RobotModelError


class RobotModel(Protocol):
    """What the plant, the observer and the controller need of an arm (shapes: q, q̇ (n,), X (d,))."""

    @property
    def n(self) -> int: ...

    def mass(self, q): ...
    def coriolis(self, q, dq): ...
    def gravity(self, q): ...
    def fk(self, q): ...
    def jacobian(self, q): ...
    def jacobian_dot(self, q, dq): ...


def matvec(A, x):
    """A x for a small matrix as elementwise products and a sum: on CPU it fuses with what builds A,
    where ``A @ x`` is a separate dot kernel (the loop's cost is its kernel count, docs/performance.md)."""
    return jnp.sum(A * x[None, :], axis=1)


def rmatvec(A, y):
    """Aᵀ y, the same way as :func:`matvec`."""
    return jnp.sum(A * y[:, None], axis=0)


def norm(z):
    """‖z‖ with a finite derivative at z = 0 (0 there; ``jnp.linalg.norm``'s is NaN, which would
    poison every gradient through the loop where an error vanishes exactly, e.g. the observer's
    ỹ = 0 at the first sample)."""
    s = jnp.sum(z * z)
    pos = s > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, s, 1.0)), 0.0)


def inv(A):
    """Inverse of a small square matrix; written out for 2x2 and 3x3 (5x faster than solve in a scan)."""
    if A.shape == (2, 2):
        a, b, c, d = A[0, 0], A[0, 1], A[1, 0], A[1, 1]
        det = a * d - b * c
        return jnp.array([[d, -b], [-c, a]]) / det
    if A.shape == (3, 3):  # the adjugate over the determinant, no LAPACK call
        cof = jnp.array(
            [
                [
                    A[(i + 1) % 3, (j + 1) % 3] * A[(i + 2) % 3, (j + 2) % 3] - A[(i + 1) % 3, (j + 2) % 3] * A[(i + 2) % 3, (j + 1) % 3]
                    for j in range(3)
                ]
                for i in range(3)
            ]
        )
        return cof.T / (A[0] @ cof[0])
    return jnp.linalg.inv(A)


def forward_dynamics(robot, q, dq, tau):
    """q̈ = M(q)⁻¹(τ − C(q, q̇) q̇ − G(q)) (Eq. 7 solved for q̈): the model's own
    ``forward_dynamics(q, dq, tau)`` if it has one (a closed form, like Pinocchio's ABA next to
    CRBA + solve), else from ``mass``, ``coriolis`` and ``gravity``."""
    if hasattr(robot, "forward_dynamics"):
        return robot.forward_dynamics(q, dq, tau)
    return matrix_forward_dynamics(robot, q, dq, tau)


def matrix_forward_dynamics(robot, q, dq, tau):
    """q̈ = M⁻¹(τ − C q̇ − G) from the model's ``mass``, ``coriolis`` and ``gravity``."""
    return inv(robot.mass(q)) @ (tau - bias(robot, q, dq))


def potential_energy(robot, q):
    """V(q) with G = dV/dq: the model's ``potential(q)`` if it has one, else the integral
    of G along the straight line from 0 to q (65-point trapezoid)."""
    if hasattr(robot, "potential"):
        return robot.potential(q)
    s = jnp.linspace(0.0, 1.0, 65)
    g = jax.vmap(lambda a: robot.gravity(a * q) @ q)(s)
    return jnp.trapezoid(g, s)


def _require(ok, prop: str, problem: str) -> None:
    if not bool(ok):
        raise RobotModelError(prop, problem)


def check_robot(robot, n_samples: int = 16, seed: int = 0, atol: float = 1e-9) -> None:
    """Check a robot model at random states; raise :class:`anic.RobotModelError` naming the failed
    property (its ``property``: ``shape``, ``symmetric``, ``positive_definite``, ``skew``, ``jacobian``,
    ``jacobian_dot``, ``gravity``, ``forward_dynamics``).

    Checks: shapes; M(q) symmetric positive definite; Ṁ - 2C skew-symmetric (Ṁ by autodiff);
    J = ∂P/∂q (for a model with ``task_error``, a pose task: J q̇ = d/dt E(X(q(t)), X(q))); J̇ = d/dt J;
    G is a gradient field (its Jacobian is symmetric); an optional closed-form
    ``forward_dynamics(q, dq, tau)`` equals M⁻¹(τ − C q̇ − G). Runs under ``python -O`` too.
    """
    configure()
    rng = np.random.default_rng(seed)
    n = robot.n
    for _ in range(n_samples):
        q = jnp.asarray(rng.uniform(-np.pi, np.pi, n))
        dq = jnp.asarray(rng.normal(0.0, 2.0, n))
        at = f"at q = {np.round(np.asarray(q), 4).tolist()}"
        M = robot.mass(q)
        _require(M.shape == (n, n), "shape", f"mass(q) has shape {M.shape}, expected {(n, n)}")
        _require(jnp.allclose(M, M.T, atol=atol), "symmetric", f"mass(q) is not symmetric {at}")
        _require(float(jnp.linalg.eigvalsh(M).min()) > 0, "positive_definite", f"mass(q) is not positive definite {at}")
        Mdot = jax.jvp(robot.mass, (q,), (dq,))[1]
        S = Mdot - 2 * robot.coriolis(q, dq)
        _require(jnp.allclose(S, -S.T, atol=1e-8), "skew", f"Mdot - 2C is not skew-symmetric {at}")
        J = robot.jacobian(q)
        if hasattr(robot, "task_error"):  # J q̇ is the rate of the task error: d/dt E(X(q(t)), X(q)) at t = 0
            rate = jax.jvp(lambda x: task_error(robot, robot.fk(x), robot.fk(q)), (q,), (dq,))[1]
            _require(jnp.allclose(J @ dq, rate, atol=1e-8), "jacobian", f"jacobian(q) q_dot != d/dt task_error(fk(q(t)), fk(q)) {at}")
        else:
            _require(jnp.allclose(J, jax.jacfwd(robot.fk)(q), atol=atol), "jacobian", f"jacobian(q) != d fk / dq {at}")
        Jdot = jax.jvp(robot.jacobian, (q,), (dq,))[1]
        _require(jnp.allclose(robot.jacobian_dot(q, dq), Jdot, atol=1e-8), "jacobian_dot", f"jacobian_dot != d/dt jacobian {at}")
        dG = jax.jacfwd(robot.gravity)(q)
        _require(jnp.allclose(dG, dG.T, atol=1e-8), "gravity", f"gravity(q) is not the gradient of a potential {at}")
        if hasattr(robot, "forward_dynamics"):
            tau = jnp.asarray(rng.normal(0.0, 10.0, n))
            ddq = jnp.linalg.solve(M, tau - robot.coriolis(q, dq) @ dq - robot.gravity(q))
            _require(
                jnp.allclose(robot.forward_dynamics(q, dq, tau), ddq, rtol=1e-10, atol=1e-10),
                "forward_dynamics",
                f"forward_dynamics(q, dq, tau) != M^-1 (tau - C dq - G) {at}",
            )


def task_error(robot, X_r, X):
    """E = X_r - X [m], or the model's own ``task_error(X_r, X)`` (a pose task: position
    difference and orientation error as a rotation vector, :mod:`anic.world.robots.so3`)."""
    if hasattr(robot, "task_error"):
        return robot.task_error(X_r, X)
    return X_r - X


def bias(robot, q, dq):
    """b(q, q̇) = C(q, q̇) q̇ + G(q) [N m]: the model's own ``bias(q, dq)`` if it has one (a recursive
    Newton-Euler pass, as Pinocchio's ``rnea(q, q̇, 0)``), else from ``coriolis`` and ``gravity``."""
    if hasattr(robot, "bias"):
        return robot.bias(q, dq)
    return robot.coriolis(q, dq) @ dq + robot.gravity(q)


class Wrapper(Pytree):
    """A model around another (``self.robot``) that changes one part and passes the rest through:
    dynamics, kinematics and the task error are the wrapped model's unless a subclass overrides them."""

    robot: RobotModel

    @property
    def n(self) -> int:
        return self.robot.n

    def mass(self, q):
        return self.robot.mass(q)

    def coriolis(self, q, dq):
        return self.robot.coriolis(q, dq)

    def gravity(self, q):
        return self.robot.gravity(q)

    def bias(self, q, dq):
        return bias(self.robot, q, dq)

    def potential(self, q):
        return potential_energy(self.robot, q)

    def forward_dynamics(self, q, dq, tau):
        return forward_dynamics(self.robot, q, dq, tau)

    def fk(self, q):
        return self.robot.fk(q)

    def jacobian(self, q):
        return self.robot.jacobian(q)

    def jacobian_dot(self, q, dq):
        return self.robot.jacobian_dot(q, dq)

    def task_error(self, X_r, X):
        return task_error(self.robot, X_r, X)


@pytree
class Armature(Wrapper):
    """A robot whose mass matrix carries the motors' reflected rotor inertia N² J_m on its diagonal
    (``armature`` [kg m²], one per joint): M(q) + diag(N² J_m). C, G and the kinematics are the
    wrapped model's (a constant diagonal adds nothing to Ṁ)."""

    robot: RobotModel
    armature: Vec  # (n,) [kg m²]

    def mass(self, q):
        return self.robot.mass(q) + jnp.diag(self.armature)

    def forward_dynamics(self, q, dq, tau):
        return inv(self.mass(q)) @ (tau - bias(self.robot, q, dq))


@pytree
class Framed(Wrapper):
    """A robot whose task coordinates are expressed in the environment's frame (``frame``, an
    orthonormal d x d matrix whose first row is the wall's unit normal): X' = R P(q), J' = R J,
    J̇' = R J̇. The dynamics are the wrapped model's; so is the task error, which commutes with a
    rotation of the task coordinates (a position difference; log(exp(Rφ_r) exp(Rφ)ᵀ) = R log(exp(φ_r) exp(φ)ᵀ)).
    With it the contact code keeps the paper's convention, the wall along the first task axis
    (Sec. 5.1), for a plane of any orientation."""

    robot: RobotModel
    frame: TaskMat  # (d, d), first row the wall's unit normal

    def fk(self, q):
        return self.frame @ self.robot.fk(q)

    def jacobian(self, q):
        return self.frame @ self.robot.jacobian(q)

    def jacobian_dot(self, q, dq):
        return self.frame @ self.robot.jacobian_dot(q, dq)


def wall_frame(normal) -> np.ndarray:
    """An orthonormal d x d matrix with first row the unit ``normal`` (d = its length) and det +1:
    the other rows are the task axes least parallel to it, Gram-Schmidt orthogonalised in order."""
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    d = n.shape[0]
    rows = [n]
    skip = int(np.argmax(np.abs(n)))
    for k in range(d):
        if k == skip:
            continue
        v = np.eye(d)[k]
        for r in rows:
            v = v - (v @ r) * r
        rows.append(v / np.linalg.norm(v))
    R = np.stack(rows)
    if d > 1 and np.linalg.det(R) < 0:
        R[-1] = -R[-1]
    return R
