"""Gains designed from the nominal model: ``controller.design = "auto"`` (docs/own-arm.md).

The paper gives one set of gains for one arm (Table 1). On another arm they can diverge within 0.1 s
(two 1 kg rods: the velocity loop K_c1 / m is 3x faster than on the paper's arm). The rules below
place three loops apart, from what the controller is told of the plant (``plant.nominal.*``, the
sample period), never from the actual plant:

1. **Current loop** (Eqs. 63-70): L di/dt = u - R i - ... under u = -K_c2 z2 - rho_c2 sat(z2/eps2) has its
   pole at (R + K_c2 + rho_c2/eps2)/L. It is sampled: placed at ``CURRENT_POLE_DT`` / dt = 1.5/dt
   (the hand designs that run sit at 0.74-2.0/dt: case1 1.46, puma3 1.6, panda 1.25-2.0; the Panda
   chattered at 26 V RMS at 2.7/dt), with rho_c2 = 2 V and eps2 = 1 A inside that sum, so
   K_c2 = 1.5 L/dt - R - rho_c2/eps2 (at least ``K_C2_MIN``).
2. **Task velocity loop** (Eqs. 49-55): z1 is a task velocity error pushed by K_c1 z1 through Jᵀ; along
   task axis k the arm answers with its apparent mass m_k = 1 / (J M0⁻¹ Jᵀ)_kk at q(0) (M0 with the
   rotors' N² J_m, in the wall's frame). K_c1,k = w_v m_k with w_v = (1.5/dt) / ``SEPARATION``, a decade
   below the current loop (150 rad/s at 1 ms; paper arm: 250-375 rad/s with Table 1's 500 N s/m; the
   hand designs of puma3, planar3 and the Panda 64-415 rad/s; the light rods diverge at 375-900). The
   robust term's gain inside its boundary layer adds to K_c1: rho_c1 / eps1 = w_v min_k m_k, and rho_c1
   is small (``RHO_C1``, 2 N: the term switches on the observer's velocity estimate, and 20 N chattered
   at 38 V RMS on planar3).
3. **Position loop** (Eq. 42): Lambda = w_v / ``POSITION_SEPARATION`` (20 1/s at 1 ms) in free space and
   on the tangential axes in contact; the normal's Lambda_contact keeps its value (the force loop's).
   **Observer** (Eq. 27): a triple pole at ``OMEGA_O`` = 40 rad/s (g = 3w, 3w², w³; the corrected
   default, D3), lowered to 0.1/dt for slow sampling: above the position loop and below the velocity
   loop (the estimate is model-based between injections).
4. **Baselines**: ``baselines.lambda_ref``, the apparent mass along the wall normal for which the
   hybrid/force loops are designed, is m along the normal at q(0) (as the Panda's preset sets by hand).

Keys the scenario sets itself are kept (:func:`anic.scenario.resolve.resolve` passes only the others);
the designed keys are recorded in ``controller.designed`` and marked by ``anic config``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .parts import nominal

__all__ = ["DESIGNED", "apparent_masses", "design"]

CURRENT_POLE_DT = 1.5  # the current loop's pole times dt
SEPARATION = 10.0  # the current loop's pole over the task velocity loop's: a decade
POSITION_SEPARATION = 7.5  # the task velocity loop over the position loop Lambda
RHO_C1 = 2.0  # N
RHO_C2 = 2.0  # V
EPS2 = 1.0  # A: the current loop's boundary layer
K_C2_MIN = 0.5  # V/A
OMEGA_O = 40.0  # rad/s: the observer's triple pole

#: the keys ``controller.design = "auto"`` computes
DESIGNED = (
    "controller.Lambda_free",
    "controller.Lambda_contact",
    "controller.K_c1",
    "controller.K_c2",
    "controller.rho_c1",
    "controller.rho_c2",
    "controller.layer_gain1",
    "controller.layer_gain2",
    "observer.gains",
    "baselines.lambda_ref",
)


def apparent_masses(cfg: dict[str, Any]) -> np.ndarray:
    """m_k = 1 / (J M0⁻¹ Jᵀ)_kk at ``initial.q`` [kg, or kg m² on an orientation axis], per task axis
    in the wall's frame (axis 0 the normal), from the nominal arm with its rotors' N² J_m."""
    nom = nominal(cfg)
    q0 = np.asarray(cfg["initial.q"], float)
    M = np.asarray(nom.robot.mass(q0), float)
    J = np.asarray(nom.robot.jacobian(q0), float)
    return 1.0 / np.diag(J @ np.linalg.solve(M, J.T))


def _r(x) -> Any:
    """Four significant digits (a design rule is not more precise; the printed scenario stays readable)."""
    return [_r(v) for v in x] if isinstance(x, list | tuple | np.ndarray) else float(f"{float(x):.4g}")


def design(cfg: dict[str, Any]) -> dict[str, Any]:
    """The designed value of every key of :data:`DESIGNED` for the resolved scenario ``cfg``
    (the rules of this module's docstring)."""
    dt = float(cfg["simulation.dt"])
    L = np.asarray(cfg["plant.nominal.L"], float)
    R = np.asarray(cfg["plant.nominal.R"], float)
    m = apparent_masses(cfg)
    w_v = CURRENT_POLE_DT / dt / SEPARATION  # the task velocity loop [rad/s]
    K_c2 = np.maximum(CURRENT_POLE_DT * L / dt - R - RHO_C2 / EPS2, K_C2_MIN)
    w_o = min(OMEGA_O, 0.1 / dt)
    lam = w_v / POSITION_SEPARATION
    d = len(m)
    out = {
        "controller.Lambda_free": [lam] * d,
        "controller.Lambda_contact": [cfg["controller.Lambda_contact"][0]] + [lam] * (d - 1),  # the normal's kept
        "controller.K_c1": w_v * m,
        "controller.K_c2": K_c2,
        "controller.rho_c1": RHO_C1,
        "controller.rho_c2": RHO_C2,
        "controller.layer_gain1": w_v * m.min(),
        "controller.layer_gain2": RHO_C2 / EPS2,
        "observer.gains": [3.0 * w_o, 3.0 * w_o**2, w_o**3],
        "baselines.lambda_ref": m[0],
    }
    return {k: _r(v) for k, v in out.items()}
