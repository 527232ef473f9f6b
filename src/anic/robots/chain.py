"""A serial chain of n revolute joints in JAX, from a robot description (issue 11, point 1).

The model of the :mod:`anic.robots.base` interface for the chain from the root to one end-effector
frame, in float64, jit- and vmap-able. Joint i turns about the unit axis a_i (in its own frame) at
the fixed placement (R_i, p_i) from the frame of joint i-1 (the root for i = 1); the moving body of
joint i has mass m_i, centre of mass c_i and rotational inertia I_i about it (both in the joint's
frame; the bodies of fixed joints are merged in). With the world frames T_i(q) of the joints:

    M(q) = Σ_i m_i J_ci^T J_ci + J_ωi^T (R_i I_i R_i^T) J_ωi          (the sum over bodies, = CRBA)
    G(q) = -Σ_i m_i J_ci^T g,   V(q) = -Σ_i m_i g·c_i(q)
    C(q, q̇)_jk = Σ_l ½ (∂M_jk/∂q_l + ∂M_jl/∂q_k - ∂M_kl/∂q_j) q̇_l      (Christoffel, Ṁ - 2C skew)

with J_ci[:, j] = a_j × (c_i - o_j), J_ωi[:, j] = a_j for j ≤ i (world axes a_j and origins o_j).
The task position is the end-effector frame's origin, all three coordinates or the components named
by ``task_axes``; J is the matching rows of the linear geometric Jacobian, J̇ its directional
derivative along q̇ (``jax.jvp``).

:func:`load_robot` builds one from a URDF with Pinocchio (``pin`` on PyPI) as the parser; the
dynamics are evaluated here, in JAX, not by Pinocchio (``tests/test_chain.py`` checks them against
it at 1e-8).
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from .._pytree import pytree, static

AXES = {"x": 0, "y": 1, "z": 2}


def _rotation(axis, angle):
    """Rodrigues: the rotation by ``angle`` about the unit ``axis``."""
    a = axis
    K = jnp.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return jnp.eye(3) + jnp.sin(angle) * K + (1.0 - jnp.cos(angle)) * (K @ K)


@pytree
class Chain:
    """n revolute joints; arrays stacked per joint (see the module docstring). SI units."""

    R: object  # (n, 3, 3) fixed rotation of joint i's frame in joint i-1's
    p: object  # (n, 3) its origin [m]
    axis: object  # (n, 3) unit joint axis in joint i's frame
    mass_: object  # (n,) [kg]
    com: object  # (n, 3) centre of mass in joint i's frame [m]
    inertia: object  # (n, 3, 3) about the centre of mass, joint i's axes [kg m²]
    R_ee: object  # (3, 3) end-effector frame in the last joint's
    p_ee: object  # (3,) [m]
    g: object  # (3,) gravity in the root frame [m/s²]
    task_axes: tuple = static((0, 1, 2))
    names: tuple = static(())

    @property
    def n(self) -> int:
        return int(np.shape(self.mass_)[0])

    # --- kinematics -----------------------------------------------------------------
    def frames(self, q):
        """World rotations (n, 3, 3) and origins (n, 3) of the joint frames, after each joint's turn."""
        Rw, pw = jnp.eye(3), jnp.zeros(3)
        Rs, ps = [], []
        for i in range(self.n):
            pw = pw + Rw @ self.p[i]
            Rw = Rw @ self.R[i] @ _rotation(self.axis[i], q[i])
            Rs.append(Rw)
            ps.append(pw)
        return jnp.stack(Rs), jnp.stack(ps)

    def _ee(self, q):
        Rs, ps = self.frames(q)
        return Rs, ps, ps[-1] + Rs[-1] @ self.p_ee

    def fk(self, q):
        """Task position X [m]: the end-effector origin's ``task_axes`` components."""
        return self._ee(q)[2][jnp.array(self.task_axes)]

    def _geometric(self, Rs, ps, point, upto):
        """Linear (3, n) and angular (3, n) Jacobians of ``point`` moved by joints 0..upto."""
        a = jnp.einsum("nij,nj->ni", Rs, self.axis)  # world axes
        lin = jnp.cross(a, point[None, :] - ps)
        mask = (jnp.arange(self.n) <= upto)[:, None]
        return jnp.where(mask, lin, 0.0).T, jnp.where(mask, a, 0.0).T

    def jacobian(self, q):
        """J(q) = ∂X/∂q (the linear geometric Jacobian's ``task_axes`` rows)."""
        Rs, ps, x = self._ee(q)
        Jv, _ = self._geometric(Rs, ps, x, self.n - 1)
        return Jv[jnp.array(self.task_axes)]

    def jacobian_dot(self, q, dq):
        """J̇(q, q̇) = d/dt J(q(t)) (forward-mode derivative along q̇)."""
        return jax.jvp(self.jacobian, (q,), (dq,))[1]

    # --- dynamics -------------------------------------------------------------------
    def _bodies(self, q):
        Rs, ps = self.frames(q)
        c = ps + jnp.einsum("nij,nj->ni", Rs, self.com)  # world centres of mass
        return Rs, ps, c

    def mass(self, q):
        """M(q) [kg m²]: Σ over bodies of m J_cᵀJ_c + J_ωᵀ (R I Rᵀ) J_ω."""
        Rs, ps, c = self._bodies(q)
        M = jnp.zeros((self.n, self.n))
        for i in range(self.n):
            Jv, Jw = self._geometric(Rs, ps, c[i], i)
            Iw = Rs[i] @ self.inertia[i] @ Rs[i].T
            M = M + self.mass_[i] * Jv.T @ Jv + Jw.T @ Iw @ Jw
        return M

    def coriolis(self, q, dq):
        """C(q, q̇) [kg m²/s] in the Christoffel form of ∂M/∂q."""
        dM = jax.jacfwd(self.mass)(q)  # dM[j, k, l] = ∂M_jk/∂q_l
        return 0.5 * (jnp.einsum("jkl,l->jk", dM, dq) + jnp.einsum("jlk,l->jk", dM, dq) - jnp.einsum("klj,l->jk", dM, dq))

    def gravity(self, q):
        """G(q) = ∂V/∂q [N m]."""
        Rs, ps, c = self._bodies(q)
        G = jnp.zeros(self.n)
        for i in range(self.n):
            Jv, _ = self._geometric(Rs, ps, c[i], i)
            G = G - self.mass_[i] * Jv.T @ self.g
        return G

    def potential(self, q):
        """V(q) = -Σ m_i g·c_i [J]."""
        return -jnp.sum(self.mass_ * (self._bodies(q)[2] @ self.g))


def _task_axes(task_axes) -> tuple:
    if task_axes is None:
        return (0, 1, 2)
    bad = [a for a in task_axes if a not in AXES]
    if bad or not task_axes or len(set(task_axes)) != len(task_axes):
        raise ValueError(f"task_axes must be distinct names among 'x', 'y', 'z', got {list(task_axes)!r}")
    return tuple(AXES[a] for a in task_axes)


def load_robot(path: str | Path, end_effector: str, *, gravity=(0.0, 0.0, -9.81), task_axes=None) -> Chain:
    """The chain from the root of the URDF at ``path`` to the link (or frame) ``end_effector``.

    ``gravity`` [m/s²] is in the root frame; ``task_axes`` (e.g. ``["x", "y"]``) picks the task
    coordinates of the end-effector origin (default all three). Only revolute and continuous joints
    may move on the path; fixed joints are merged; joints off the path are ignored. Needs ``pin``
    (Pinocchio) to parse the file. Raises ``ValueError`` naming what is wrong.
    """
    try:
        import pinocchio as pin
    except ImportError as e:  # pragma: no cover
        raise ImportError("load_robot parses URDF with Pinocchio: pip install pin") from e
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"robot description {str(path)!r} does not exist")
    model = pin.buildModelFromUrdf(str(path))
    if not model.existFrame(end_effector):
        names = sorted({f.name for f in model.frames if f.name != "universe"})
        raise ValueError(f"end_effector {end_effector!r} is not a link or frame of {path.name}; it has {names}")
    frame = model.frames[model.getFrameId(end_effector)]
    parent = frame.parentJoint if hasattr(frame, "parentJoint") else frame.parent
    chain = [j for j in model.supports[parent] if j != 0]
    if not chain:
        raise ValueError(f"end_effector {end_effector!r} is not moved by any joint of {path.name}")
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))  # the motion subspaces S of the joints
    R, p, axis, m, com, inertia, names = [], [], [], [], [], [], []
    for j in chain:
        jm = model.joints[j]
        short = jm.shortname()
        if not short.startswith(("JointModelR", "JointModelRevolute")) or jm.nv != 1:
            raise ValueError(f"joint {model.names[j]!r} of {path.name} is {short}: only revolute and continuous joints are supported")
        S = np.asarray(data.joints[j].S, float).reshape(6, -1)[:, 0]
        if np.linalg.norm(S[:3]) > 1e-12 or np.linalg.norm(S[3:]) < 1e-12:
            raise ValueError(f"joint {model.names[j]!r} of {path.name} is not a pure rotation")
        ax = S[3:]
        pl = model.jointPlacements[j]
        R.append(np.asarray(pl.rotation, float))
        p.append(np.asarray(pl.translation, float))
        axis.append(ax / np.linalg.norm(ax))
        Y = model.inertias[j]
        m.append(float(Y.mass))
        com.append(np.asarray(Y.lever, float))
        inertia.append(np.asarray(Y.inertia, float))
        names.append(model.names[j])
    pe = frame.placement
    return Chain(R=np.stack(R), p=np.stack(p), axis=np.stack(axis), mass_=np.asarray(m), com=np.stack(com),
                 inertia=np.stack(inertia), R_ee=np.asarray(pe.rotation, float), p_ee=np.asarray(pe.translation, float),
                 g=np.asarray(gravity, float), task_axes=_task_axes(task_axes), names=tuple(names))
