"""An MJCF twin of :class:`anic.plant.PlantParams` (two-link arm + DC motors) for ``test_mujoco.py``.

Mapping (see ``docs/mujoco-check.md``):

* The arm moves in the world x-z plane; our task-space X = (x, y) is world (x, z); gravity
  is ``(0, 0, -g)``. Both hinge axes are ``(0, -1, 0)``, so a positive joint angle turns +x
  toward +z, and ``qpos = q`` with q = 0 meaning the link lies along +x.
* Point masses at the link tips: link 1's body carries ``m1`` at ``(l1, 0, 0)``, link 2's body
  (whose joint sits at link 1's tip) carries ``m2`` at ``(l2, 0, 0)``. MuJoCo rejects a body
  with zero rotational inertia, so each gets ``diaginertia = eps`` (default 1e-12 kg m^2),
  which changes M by at most 2 eps. No geoms, contact disabled (there is no wall).
* Viscous friction F_v q̇ is the joint ``damping`` (explicit under RK4).
* Motor, ``motor="user"``: a ``general`` actuator with ``dyntype="user"`` whose activation is
  the armature current I; the callback of :func:`current_callback` returns
  ``(u - R I - K_B l̇) / L`` with l̇ = q̇ (gear 1), and ``gainprm = K_T`` gives the torque
  K_T I. ``actearly="false"``, so the force uses the current at the start of the RK4 stage,
  as ours does. This represents K_T ≠ K_B directly.
* Motor, ``motor="dcmotor"``: MuJoCo's own ``dcmotor`` with one motor constant K. Ours maps
  onto it exactly by scaling the current: with c = K_T / K_B and I' = c I,
  ``(L/c) İ' = u - (R/c) I' - K_B q̇`` and ``τ = K_B I'``, i.e. K = K_B, R' = R K_B/K_T,
  L' = L K_B/K_T. ``current_scale`` returns c; compare ``act / c`` with our I. ``actearly``
  (dcmotor's default is true) is switched off on the compiled model, as above.
"""

from __future__ import annotations

import mujoco
import numpy as np


def _f(x) -> str:
    return repr(float(x))


def current_scale(p, motor: str) -> np.ndarray:
    """Factor c with MuJoCo's activation = c * our armature current."""
    if motor == "dcmotor":
        return np.asarray(p.motor.K_T, float) / np.asarray(p.motor.K_B, float)
    return np.ones(2)


def mjcf(p, motor: str = "user", timestep: float = 1e-3, eps: float = 1e-12) -> str:
    """The MJCF text of the arm of ``p`` (a :class:`anic.plant.PlantParams`)."""
    r, mo = p.robot, p.motor
    Fv = np.asarray(p.viscous, float)
    if motor == "user":
        acts = "\n".join(
            f'    <general name="motor{j + 1}" joint="j{j + 1}" dyntype="user" gaintype="fixed" '
            f'gainprm="{_f(mo.K_T[j])}" biastype="none" actearly="false"/>'
            for j in range(2)
        )
    elif motor == "dcmotor":
        c = current_scale(p, motor)
        acts = "\n".join(
            f'    <dcmotor name="motor{j + 1}" joint="j{j + 1}" motorconst="{_f(mo.K_B[j])} {_f(mo.K_B[j])}" '
            f'resistance="{_f(mo.R[j] / c[j])}" inductance="{_f(mo.L[j] / c[j])} 0"/>'
            for j in range(2)
        )
    else:
        raise ValueError(motor)
    inertia = f"{_f(eps)} {_f(eps)} {_f(eps)}"
    return f"""<mujoco model="anic-planar2">
  <option timestep="{_f(timestep)}" integrator="RK4" gravity="0 0 {_f(-r.g)}">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <body name="link1">
      <joint name="j1" type="hinge" axis="0 -1 0" damping="{_f(Fv[0])}"/>
      <inertial pos="{_f(r.l1)} 0 0" mass="{_f(r.m1)}" diaginertia="{inertia}"/>
      <body name="link2" pos="{_f(r.l1)} 0 0">
        <joint name="j2" type="hinge" axis="0 -1 0" damping="{_f(Fv[1])}"/>
        <inertial pos="{_f(r.l2)} 0 0" mass="{_f(r.m2)}" diaginertia="{inertia}"/>
      </body>
    </body>
  </worldbody>
  <actuator>
{acts}
  </actuator>
</mujoco>
"""


def build(p, motor: str = "user", timestep: float = 1e-3, eps: float = 1e-12) -> mujoco.MjModel:
    """Compile :func:`mjcf`; switch ``actearly`` off (torque from the current at stage start)."""
    m = mujoco.MjModel.from_xml_string(mjcf(p, motor, timestep, eps))
    m.actuator_actearly[:] = 0
    return m


def current_callback(p):
    """``mjcb_act_dyn`` for ``motor="user"``: dI/dt = (u - R I - K_B q̇) / L (our Eq. 8, u_e = 0)."""
    L = np.asarray(p.motor.L, float)
    R = np.asarray(p.motor.R, float)
    KB = np.asarray(p.motor.K_B, float)

    def act_dyn(m, d, i):
        j = m.actuator_actadr[i]
        return (d.ctrl[i] - R[i] * d.act[j] - KB[i] * d.actuator_velocity[i]) / L[i]

    return act_dyn
