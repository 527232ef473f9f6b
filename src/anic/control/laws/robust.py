"""The default contact law (D28, D29): along the wall normal a bounded proportional force gain, a damping
K_n scheduled on a wall fit from the touch point, a force integral inside its Routh bound, the force-rate
feed-forward and a guarded approach while the force is lost; the mode from the measured force. No wall
position is used (docs/paper-deviations.md, D28a-g, D29)."""

from __future__ import annotations

import jax.numpy as jnp

from ..._pytree import Pytree, one_kernel, pytree
from ..._types import Scalar, TaskVec, Vec
from ...world.robots.base import RobotModel, inv
from ..contact_mode import constrained_axes, update_mode_measured
from ..controller import ContactLaw, Sample
from .common import K_PRIOR, contact_velocity

#: x_cap when no cap is active (a finite sentinel: the engine treats a non-finite state as divergence) [m]
NO_CAP = 1.0e30
#: the touch-point stiffness estimate is held above this share of K_e,nom: a damped wall the arm leaves pushes
#: less than at the touch point, and the fit would go to 0 or below (D28a) [-]
K_HAT_FLOOR = 0.05
#: the penetration from the touch point is floored at this, an encoder step at the tip, in the fit (D28a) [m]
PEN_MIN = 1.0e-4
#: prior weight of B = 0 in the wall's fit, as a squared velocity (1 mm/s) (D28a) [m²/s²]
B_PRIOR = 1.0e-6
#: prior weight of ĝ = 0 in the push-feedthrough estimate, as a squared push increment (D28g) [N²]
PUSH_PRIOR = 1.0e-2
#: ĝ is held below this in K_n's push-following factor (1 + P_f ĝ)/(1 − ĝ) (D28g) [-]
G_HAT_MAX = 0.98


@pytree
class RobustState(Pytree):
    low_time: Scalar  # how long the normal force has been below contact_force_off [s]
    x_cap: Scalar  # cap on the normal reference after a lost contact, NO_CAP when none [m]
    x_s: Scalar  # the touch point: the normal position at the latest sample with F_e < contact_force_off [m]
    F_s: Scalar  # the normal force measured there [N]
    F_d_prev: Scalar  # the normal F_d at the previous sample [N]
    wall_stats: Vec  # (5,) running means <Δx²>, <Δx v>, <v²>, <Δx ΔF>, <v ΔF> along the normal
    F_prev: Vec  # (2,) the measured normal F_e one and two samples back [N]
    push_stats: Vec  # (5,) running means <δF δP>, <δP²>, the previous push P, <δF>, <δP>
    f_int: TaskVec  # the force integral in newtons since the latest entry [N]
    X_prev: TaskVec  # the measured task position at the previous sample [m]
    v_corr: TaskVec  # the contact velocity's correction (common.contact_velocity) [m/s]


@pytree
class RobustLaw(ContactLaw):
    """Along the wall normal in contact (the other axes keep Eq. 44 with Λ), with the measured normal
    force F_n read as a binomial mean (D28f), w_f = clip(F_e/F_on, 0, 1) and e_f = F_ref - F_n::

        ẑ1,n = w_f (Ẋ_ref + Ḟ_d/K̂_e - ẋ_c + (G e_f + I)/K_n) + (1 - w_f)(v_search - ẋ_c)      (D28d)
        α's push along n: K_n ẑ1,n + Ŵ1ᵀφ1 + c F_n + (1 - c) F_ref                              (D28e)
        K_n = clip(2 ζ √((1 + P_f) K̂_e m_n) - β (1 + P_f) B̂_e, K_floor, K_c1),  P_f = G - c     (D28b)
        I = ∫ G k_f w_f e_f dt,  G k_f = κ K_n (1 + P_f) / m_n                                   (D28c)

    with K̂_e, B̂_e a fit ΔF = K Δx + B v from the touch point (D28a), K_floor raised by the push
    feedthrough ĝ the measured force shows (D28g), and ẋ_c the corrected contact velocity (D25). The mode
    comes from the measured force (D29, :func:`~anic.control.contact_mode.update_mode_measured`); after a
    loss the normal reference is capped and creeps in at ``search_speed``."""

    force_gain: Scalar  # G [N/N]
    force_feedthrough: Scalar  # c [-]
    damping_ratio: Scalar  # ζ_c [-] (0: K_n = K_contact)
    damping_credit: Scalar  # β [-]
    K_contact: Scalar  # K_n's floor [N s/m]
    integral_ratio: Scalar  # κ [-] (0: k_f = contact_integral)
    contact_integral: Scalar  # k_f when κ = 0 [1/s]
    force_rate_ff: Scalar  # share of Ḟ_d / K̂_e fed forward [-]
    tau_force_ramp: Scalar  # the force reference's ramp after an entry [s]
    push_following: Scalar  # share of ĝ raising K_n's floor [-]
    force_taps: Scalar  # 1, 2 or 3 forces in the binomial mean
    contact_force_on: Scalar  # F_on [N]
    contact_force_off: Scalar  # F_off [N]
    contact_lost_time: Scalar  # [s]
    search_speed: Scalar  # v_search [m/s]
    withdraw_lead: Scalar  # τ_w [s]: the withdraw test's lead (D29, 0.13)
    tau_stiffness: Scalar  # τ_K of the running means [s]
    tau_velocity: Scalar  # τ_v of the contact velocity [s]

    def init(self, d):
        z, s0 = jnp.zeros(d), jnp.zeros(())
        return RobustState(
            low_time=s0,
            x_cap=jnp.full((), NO_CAP),
            x_s=s0,
            F_s=s0,
            F_d_prev=s0,
            wall_stats=jnp.zeros(5),
            F_prev=jnp.zeros(2),
            push_stats=jnp.zeros(5),
            f_int=z,
            X_prev=z,
            v_corr=z,
        )

    def ramp_time(self, p):
        return self.tau_force_ramp

    # ------------------------------------------------------------------ mode (D29)

    def mode(self, p, s, ls: RobustState, r: Sample):
        """The mode from the measured force; a loss caps the normal reference where the arm is, from this
        sample on (the exit error is ~0), and the cap then creeps in (:meth:`capped_reference`)."""
        i, X = r.i, r.X
        X_r, dX_r, x_cap = self.capped_reference(ls, i.X_r, i.dX_r, i.dt)
        contact, entered, lost, low_time = update_mode_measured(
            s.contact,
            i.F_e,
            X_r,
            X,
            dX_r,
            ls.low_time,
            self.contact_force_on,
            self.contact_force_off,
            self.contact_lost_time,
            i.dt,
            self.withdraw_lead,
            self.contact_force_on / p.wall.K_e,  # h: the depth at which the told wall holds F_on
        )
        capped = (lost > 0.5) & (X_r >= X)  # lost is 1 only on the normal
        x_cap = jnp.where(lost[0] > 0.5, X[0], x_cap)
        X_r = jnp.where(capped, X, X_r)
        dX_r = jnp.where(capped, self.search_speed, dX_r)
        X_r, dX_r, contact, entered = one_kernel(X_r, dX_r, contact, entered)
        return ls.replace(low_time=low_time, x_cap=x_cap), r.replace(X_r=X_r, dX_r=dX_r, contact=contact, entered=entered)

    def capped_reference(self, ls: RobustState, X_r, dX_r, dt):
        """After the force was lost while the reference is still past the wall, x_ref = min(x_r, x_cap), the
        cap starting where the arm lost the force and moving in at ``search_speed``: the arm neither chases a
        reference into the void nor stops searching for a wall that comes back; the cap is dropped once x_r
        is behind it. ``(X_ref, Ẋ_ref, new cap)``."""
        cap = ls.x_cap + self.search_speed * dt
        active = (constrained_axes(X_r) > 0.5) & (X_r > cap)
        return jnp.where(active, cap, X_r), jnp.where(active, self.search_speed, dX_r), jnp.where(active[0], cap, NO_CAP)

    # ------------------------------------------------------------------ sliding (D28)

    def sliding(self, p, s, ls: RobustState, r: Sample):
        i, in_c = r.i, r.in_c
        K_w, B_w = self.wall_estimate(p, ls)
        dXc, v_corr = contact_velocity(self.tau_velocity, ls.X_prev, ls.v_corr, s.contact, r.X, r.dXh, in_c, i.dt)
        F_mean, F_hist = self.force_mean(s, ls, i.F_e, r.entered)
        K_n, Gk = self.normal_gains(p, i.q, K_w, B_w, self.push_feedthrough(ls))
        nc = in_c & (constrained_axes(i.F_e) > 0.5)
        F_n = jnp.asarray(i.F_e).at[0].set(F_mean)
        e_f = r.F_ref - F_n
        w_f = jnp.clip(
            i.F_e / self.contact_force_on, 0.0, 1.0
        )  # 1 while pressing at least F_on, 0 without force (raw: a loss is not delayed)
        # the integral in newtons, I = ∫ G k_f w_f e_f dt: bumpless when the schedule moves K_n, held without force
        f_int = jnp.where(nc & (r.entered < 0.5), ls.f_int + i.dt * Gk * w_f * e_f, 0.0)
        dF_d = jnp.where(s.started > 0.5, (i.F_d[0] - ls.F_d_prev) / i.dt, 0.0)
        force_law = r.dX_ref + self.force_rate_ff * dF_d / K_w - dXc + (self.force_gain * e_f + f_int) / K_n
        guard = self.search_speed - dXc  # a guarded approach while the force is below F_on (a bounce, a gap, the void)
        free = (r.dX_ref - dXc) + jnp.where(in_c, p.Lambda_contact, p.Lambda_free) * r.E_star
        z1 = jnp.where(nc, w_f * force_law + (1.0 - w_f) * guard, free)
        K1 = jnp.where(nc, K_n, p.K_c1)
        F_fed = jnp.where(nc, self.force_feedthrough * F_n + (1.0 - self.force_feedthrough) * r.F_ref, i.F_e)
        z1_robust = jnp.where(in_c, 0.0, z1)  # u_c1 acts along the free directions only (the normal is the only constrained axis)
        ls = ls.replace(f_int=f_int, v_corr=v_corr, F_prev=F_hist)
        return ls, r.replace(z1=z1, K1=K1, F_fed=F_fed, z1_robust=z1_robust, dXc=dXc, K_hat=jnp.full_like(i.F_d, K_w))

    def normal_gains(self, p, q, K_w, B_w, g_hat):
        """``(K_n [N s/m], G k_f [N/(m s)])``: the normal damping scheduled for a damping ratio ζ of the
        arm-on-wall mode, minus the credit for the wall's own damping (D28b), and the integral gain as a
        share κ of its Routh bound (D28c). Through a contact whose force follows the push (feedthrough ĝ)
        the arm's own normal motion sees only (1 − ĝ)/(1 + P_f ĝ) of K_n, so the floor K_contact is raised
        by the inverse and the arm keeps that damping (D28g)."""
        m_n = normal_mass(p.robot, q)
        gain = 1.0 + self.force_gain - self.force_feedthrough  # 1 + P_f: per K_e and B_e, the stiffness and damping the loop closes over
        g = jnp.minimum(self.push_following * g_hat, G_HAT_MAX)
        K_floor = jnp.minimum(self.K_contact * (1.0 + (gain - 1.0) * g) / (1.0 - g), p.K_c1[0])
        K_sched = jnp.clip(2.0 * self.damping_ratio * jnp.sqrt(gain * K_w * m_n) - self.damping_credit * gain * B_w, K_floor, p.K_c1[0])
        K_n = jnp.where(self.damping_ratio > 0, K_sched, self.K_contact)
        Gk = jnp.where(self.integral_ratio > 0, self.integral_ratio * K_n * gain / m_n, self.force_gain * self.contact_integral)
        return one_kernel(K_n, Gk)

    def force_mean(self, s, ls: RobustState, F_e, entered):
        """The normal force the loop reads: the binomial mean of the latest ``force_taps`` (1, 2, 3) measured
        normal forces, restarted at the first sample and at an entry (as the force reference's offset is);
        ``(mean [N], the history to keep)``. From two taps it has no gain at the Nyquist frequency, where a
        contact whose force follows the push closes its loop through the current loop's overshoot (D28f)."""
        fresh = (s.started < 0.5) | (entered[0] > 0.5)
        F0 = F_e[0]
        F1, F2 = (jnp.where(fresh, F0, ls.F_prev[k]) for k in (0, 1))
        taps = self.force_taps
        mean = jnp.where(taps >= 2.5, 0.25 * (F0 + 2.0 * F1 + F2), jnp.where(taps >= 1.5, 0.5 * (F0 + F1), F0))
        return mean, jnp.stack([F0, F1])

    def wall_estimate(self, p, ls: RobustState):
        """``(K̂_e [N/m], B̂_e [N s/m])`` along the normal: the least-squares fit ΔF = K Δx + B v over the running
        means of :meth:`update`, with weak priors K_e,nom (weight K_PRIOR m²) and 0 (weight B_PRIOR m²/s²);
        K̂_e >= K_HAT_FLOOR K_e,nom, B̂_e >= 0 (D28a)."""
        xx, xv, vv, xF, vF = (ls.wall_stats[k] for k in range(5))
        K0 = p.wall.K_e
        a11, a12, a22 = xx + K_PRIOR, xv, vv + B_PRIOR
        b1, b2 = xF + K_PRIOR * K0, vF
        det = a11 * a22 - a12 * a12
        return one_kernel(jnp.maximum((a22 * b1 - a12 * b2) / det, K_HAT_FLOOR * K0), jnp.maximum((a11 * b2 - a12 * b1) / det, 0.0))

    def push_feedthrough(self, ls: RobustState) -> Scalar:
        """ĝ in [0, 1], the share of a change of the commanded normal push that the measured force shows one
        sample later, cov(δF_k, δP_(k−1)) / (var δP + PUSH_PRIOR) (covariances: an entry's ramp moves both
        without any feedthrough): ≈ 0 on a spring (its force moves with the position, two integrations of the
        push away), ≈ B_e dt/m_n on a damper, ≈ MuJoCo's impedance d on its soft constraint (D28g)."""
        fp, pp, _, mF, mP = (ls.push_stats[k] for k in range(5))
        return jnp.clip((fp - mF * mP) / (pp - mP * mP + PUSH_PRIOR), 0.0, 1.0)

    # ------------------------------------------------------------------ update (D28a, D28g)

    def update(self, p, s, ls: RobustState, r: Sample):
        """The touch point, the wall fit's running means and the push feedthrough's, after the sample."""
        i, old = r.i, s.law  # the estimates of the previous sample (``ls`` already holds this sample's F_prev)
        x_s, F_s = self.touch_point(old, r.X, i.F_e)
        return ls.replace(
            x_s=x_s,
            F_s=F_s,
            wall_stats=self.wall_stats(old, r.X, r.dXc, i.F_e, r.in_c, i.dt),
            push_stats=self.push_stats(s, old, i.F_e, r.in_c, r.entered, i.dt),
            F_d_prev=i.F_d[0],
            X_prev=r.X,
        )

    def touch_point(self, ls: RobustState, X, F_e):
        """The normal position and force at the latest sample whose measured normal force was below F_off,
        where the arm last touched the surface before pressing; held while it presses (D28a)."""
        free = F_e[0] < self.contact_force_off
        return jnp.where(free, X[0], ls.x_s), jnp.where(free, F_e[0], ls.F_s)

    def wall_stats(self, ls: RobustState, X, v, F_e, in_c, dt):
        """Running means (τ_K) of Δx², Δx v, v², Δx ΔF, v ΔF along the normal, with Δx = x − x_s floored at
        PEN_MIN (pressing at or behind the touch point is a rigid contact), ΔF = F_e − F_s from the touch
        point and v the velocity ẑ1 uses, while in contact and pressing (F_e >= F_off); held otherwise."""
        dx = jnp.maximum(X[0] - ls.x_s, PEN_MIN)
        dF = F_e[0] - ls.F_s
        vn = v[0]
        on = in_c[0] & (F_e[0] >= self.contact_force_off)
        new = jnp.stack([dx * dx, dx * vn, vn * vn, dx * dF, vn * dF])
        return jnp.where(on, ls.wall_stats + (dt / self.tau_stiffness) * (new - ls.wall_stats), ls.wall_stats)

    def push_stats(self, s, ls: RobustState, F_e, in_c, entered, dt):
        """Running means (τ_K) of δF_k δP_(k−1) and δP_(k−1)², δF_k = F_k − F_(k−1) the measured normal force's
        step and δP_(k−1) = P_(k−1) − P_(k−2) the commanded normal push's (the ANIC's s_prev), while in contact
        and pressing, not at an entry (the push jumps there), and of δF_k and δP_(k−1); held otherwise. Slot 2
        keeps P_(k−1) (D28g)."""
        dF = F_e[0] - ls.F_prev[0]
        dP = s.s_prev[0] - ls.push_stats[2]
        on = (
            in_c[0] & (F_e[0] >= self.contact_force_off) & (ls.F_prev[0] >= self.contact_force_off) & (entered[0] < 0.5) & (s.started > 0.5)
        )
        a = dt / self.tau_stiffness
        new = jnp.stack([dF * dP, dP * dP, s.s_prev[0], dF, dP])
        upd = jnp.where(on, ls.push_stats + a * (new - ls.push_stats), ls.push_stats)
        return upd.at[2].set(s.s_prev[0])


def normal_mass(robot: RobotModel, q) -> Scalar:
    """m_n = 1 / (J M0⁻¹ Jᵀ)_nn: the nominal arm's apparent mass along the wall normal (the first task axis) [kg]."""
    j = robot.jacobian(q)[0]
    return 1.0 / jnp.sum(j[:, None] * inv(robot.mass(q)) * j[None, :])  # elementwise and a sum: fused, no dot kernels
