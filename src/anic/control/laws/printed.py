"""The contact law as printed: Eq. (44) with Λ_contact in contact, the mode of D13."""

from __future__ import annotations

import jax.numpy as jnp

from ..._pytree import pytree
from ..contact_mode import update_mode
from ..controller import ContactLaw, Sample


@pytree
class PrintedLaw(ContactLaw):
    """ẑ1 = Ẋ_ref - Jx̂2 + Λ E* with Λ = Λ_contact in contact and Λ_free in free space (Eq. 44), K1 = K_c1
    and the measured F_e fed forward in α (Eq. 50). The paper leaves the switch open; the mode here is
    latched on the told wall (:func:`~anic.control.contact_mode.update_mode`: entered on F_e > 0 with
    x_r >= x_e, left when x_r < x_e; D13). No parameters, no state."""

    def init(self, d):
        return ()

    def mode(self, p, s, ls, r: Sample):
        i = r.i
        contact, entered = update_mode(s.contact, i.F_e, i.X_r, p.wall)
        return ls, r.replace(X_r=i.X_r, dX_r=i.dX_r, contact=contact, entered=entered)

    def sliding(self, p, s, ls, r: Sample):
        Lam = jnp.where(r.in_c, p.Lambda_contact, p.Lambda_free)
        z1 = (r.dX_ref - r.dXh) + Lam * r.E_star
        return ls, r.replace(z1=z1, K1=p.K_c1, F_fed=r.i.F_e, z1_robust=z1, dXc=r.dXh, K_hat=jnp.full_like(r.i.F_d, p.wall.K_e))

    def update(self, p, s, ls, r):
        return ls
