"""The 0.5 release's contact law (D25): Λ_x lowered by an online estimate of the wall's stiffness, the
force error integrated, the contact velocity corrected toward the measured position, the mode
following the arm."""

from __future__ import annotations

import jax.numpy as jnp

from ..._pytree import Pytree, pytree
from ..._types import Scalar, TaskVec
from ..contact_mode import constrained_axes, update_mode
from ..controller import ContactLaw, Sample
from .common import K_PRIOR, contact_velocity


@pytree
class StiffnessState(Pytree):
    k_num: TaskVec  # running mean of F_e p while pressing [N m]
    k_den: TaskVec  # running mean of p² [m²]
    f_int: TaskVec  # integral of the force error since the latest entry [N s]
    X_prev: TaskVec  # the measured task position at the previous sample [m]
    v_corr: TaskVec  # the contact velocity's correction (common.contact_velocity) [m/s]


@pytree
class StiffnessLaw(ContactLaw):
    """Along the constrained axis in contact, with p = x - x_e and running means over τ_K::

        K̂_e = (⟨F_e p⟩ + w0 K_e,nom) / (⟨p²⟩ + w0)
        ẑ1,x = Ẋ_ref,x - (Jx̂2 + c)_x + Λ_x min(1, K_e,nom/K̂_e) (e_f + k_I ∫e_f)
        c' = ((x_k - x_(k-1))/dt - Jx̂2 - c) / τ_v

    (a softer wall than told lowers the gain; a stiffer one keeps Λ_x). K1 = K_c1, F_e fed forward. The
    mode follows the arm (:func:`~anic.control.contact_mode.update_mode` with X, Ẋ_r, F_d)."""

    tau_stiffness: Scalar  # τ_K [s]
    force_integral: Scalar  # k_I [1/s]
    tau_velocity: Scalar  # τ_v [s] (0: no correction)

    def init(self, d):
        z = jnp.zeros(d)
        return StiffnessState(k_num=z, k_den=z, f_int=z, X_prev=z, v_corr=z)

    def mode(self, p, s, ls, r: Sample):
        i = r.i
        contact, entered = update_mode(s.contact, i.F_e, i.X_r, p.wall, r.X, i.dX_r, i.F_d)
        return ls, r.replace(X_r=i.X_r, dX_r=i.dX_r, contact=contact, entered=entered)

    def estimate(self, p, ls: StiffnessState):
        """K̂_e per task axis [N/m]."""
        return (ls.k_num + K_PRIOR * p.wall.K_e) / (ls.k_den + K_PRIOR)

    def sliding(self, p, s, ls: StiffnessState, r: Sample):
        i, in_c = r.i, r.in_c
        K_hat = self.estimate(p, ls)
        scale = jnp.minimum(p.wall.K_e / K_hat, 1.0)  # only ever lowered: a softer wall keeps Λ_x
        dXc, v_corr = contact_velocity(self.tau_velocity, ls.X_prev, ls.v_corr, s.contact, r.X, r.dXh, in_c, i.dt)
        f_int = jnp.where(in_c & (r.entered < 0.5), ls.f_int + i.dt * (r.F_ref - i.F_e), 0.0)
        Lam = jnp.where(in_c, p.Lambda_contact * scale, p.Lambda_free)
        z1 = (r.dX_ref - dXc) + Lam * (r.E_star + jnp.where(in_c, self.force_integral * f_int, 0.0))
        ls = ls.replace(f_int=f_int, v_corr=v_corr)
        return ls, r.replace(z1=z1, K1=p.K_c1, F_fed=i.F_e, z1_robust=z1, dXc=dXc, K_hat=K_hat)

    def update(self, p, s, ls: StiffnessState, r: Sample):
        """The running means of F_e p and p² (τ_K) while the arm presses (F_e > 0, p > 0); held otherwise."""
        F_e = r.i.F_e
        pen = constrained_axes(r.X) * (r.X - p.wall.x_e)
        pressing = (F_e > 0) & (pen > 0)
        a = r.i.dt / self.tau_stiffness
        num = jnp.where(pressing, ls.k_num + a * (F_e * pen - ls.k_num), ls.k_num)
        den = jnp.where(pressing, ls.k_den + a * (pen * pen - ls.k_den), ls.k_den)
        return ls.replace(k_num=num, k_den=den, X_prev=r.X)
