"""The MuJoCo twin of the paper's two-link arm: an independent simulator to wire
:class:`anic.RealtimeController` to. It models the two-joint planar arm of Sec. 5 only (a URDF arm
is refused with a one-line error; n-joint chains are checked against MuJoCo in the tests instead).

Needs the optional extra: ``pip install 'anic[mujoco]'``. A 1 kHz loop (docs/mujoco-check.md)::

    from anic.twin import MujocoArm
    arm = MujocoArm("case1")                     # the scenario's *actual* plant, wall and disturbances
    ctrl = anic.RealtimeController("case1")
    for k in range(arm.n_steps):
        u = ctrl.step(arm.q, arm.contact_force())  # measured q [rad], F_e [N] (task axes) -> u [V]
        arm.step(u)                                # one control period, u held (ZOH)

or :func:`closed_loop`, which runs that loop and returns the recorded signals and the same metrics
as ``anic run``.

Mapping (checked in ``tests/test_mujoco.py``):

* The arm moves in the world x-z plane; the task space X = (x, y) is world (x, z); gravity is
  ``(0, 0, -g)``. Both hinge axes are ``(0, -1, 0)``, so a positive joint angle turns +x toward +z,
  and ``qpos = q``. Point masses at the link tips (``diaginertia = eps``, default 1e-12 kg m², which
  MuJoCo needs; M changes by at most 2 eps). Viscous friction is the joint ``damping``; the
  tanh-smoothed Coulomb friction and the torque disturbance τ_d(t) enter through ``mjcb_passive``.
* Motor ``"user"``: a ``general`` actuator whose activation is the armature current I, with
  dI/dt = (u - R I - K_B q̇ - u_e(t)) / L from ``mjcb_act_dyn`` and torque K_T I (``actearly`` off:
  the torque uses the current at the start of each RK4 stage, as :mod:`anic.world.plant` does). Motor
  ``"dcmotor"``: MuJoCo's own dcmotor with the current scaled by c = K_T / K_B (see
  :func:`current_scale`), for the plant check only (no u_e).
* The wall: a plane at x = x_e + r facing -x and a frictionless (``condim = 1``) sphere of radius r
  (``tip_radius``, 1 cm) at the tip, so the sphere's centre, the end effector, touches at x = x_e.
  MuJoCo's soft contact with a constant impedance d (``solimp = d d ...``) and direct
  ``solref = (-k, -b)`` has the static stiffness k / ((1 - d) A) and damping b / ((1 - d) A), A the
  tip body's ``body_invweight0``; k and b are set so that these are ``environment.K_e`` and
  ``environment.B_e``. ``impedance`` is d: small (1e-3) is a spring like :mod:`anic.world.contact`; MuJoCo's
  default softness is d ≈ 0.9, where the contact force follows the motors' push (D25's negative
  finding; docs/results.md).
* :meth:`MujocoArm.contact_force` is what a force sensor at the tip reads: the force the arm exerts
  on the wall, in task axes (+x into the wall), from ``mj_contactForce``.

MuJoCo's callbacks are global: :meth:`MujocoArm.step` sets this arm's callbacks before each step
(two arms can be stepped alternately) and :meth:`close` unsets them.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ArgumentError, ConfigError
from .metrics import compute, health_config
from .realtime import RealtimeController
from .scenario.build import build as build_model
from .scenario.resolve import resolve
from .world.contact import KelvinVoigt
from .world.robots.planar2 import Planar2

TIP_RADIUS_M = 0.01

#: MuJoCo's own defaults for a contact: solref (time constant [s], damping ratio), solimp
#: (d0, d_width, width [m], midpoint, power), friction (sliding, torsional, rolling)
MUJOCO_SOLREF = (0.02, 1.0)
MUJOCO_SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)
MUJOCO_FRICTION = (1.0, 0.005, 0.0001)


@dataclass(frozen=True)
class TwinContact:
    """How the twin's wall contact is made in MuJoCo (both geoms get the same parameters).

    - *calibrated* (``solref`` None, the default): a constant impedance ``impedance`` = d
      (``solimp = d d 0.001 0.5 2``) and a direct ``solref = (-k, -b)`` chosen so that the contact's
      static stiffness and damping are the scenario's ``environment.K_e`` [N/m] and ``environment.B_e``
      [N s/m] (a Kelvin–Voigt wall; module docstring);
    - *raw* (``solref`` given): ``solref`` and ``solimp`` passed to MuJoCo as they are, in its own
      parameterisation (positive: time constant [s] and damping ratio; negative: -stiffness,
      -damping), nothing calibrated: the walls MuJoCo users build (:meth:`mujoco_default`, :meth:`soft`);
    - ``condim`` 1 (frictionless) or 3 (sliding friction ``friction[0]``); ``friction`` is MuJoCo's
      (sliding, torsional, rolling) triple.
    """

    impedance: float = 0.001
    solref: tuple[float, float] | None = None
    solimp: tuple[float, ...] = MUJOCO_SOLIMP
    friction: tuple[float, float, float] = MUJOCO_FRICTION
    condim: int = 1

    def __post_init__(self):
        if not 0.0 < self.impedance < 1.0:
            raise ArgumentError("impedance", f"MuJoCo's contact impedance must be in (0, 1), got {self.impedance!r}")
        if self.condim not in (1, 3):
            raise ArgumentError("condim", f"the twin's wall takes condim 1 (frictionless) or 3 (sliding friction), got {self.condim!r}")
        if self.solref is not None and len(self.solref) != 2:
            raise ArgumentError("solref", f"MuJoCo's solref is two numbers, got {self.solref!r}")
        if len(self.solimp) != 5:
            raise ArgumentError("solimp", f"MuJoCo's solimp is five numbers (d0, d_width, width, midpoint, power), got {self.solimp!r}")

    @classmethod
    def mujoco_default(cls, friction: bool = False) -> TwinContact:
        """MuJoCo's fully default contact: solref (0.02, 1), default solimp; frictionless or with its
        default friction (condim 3)."""
        return cls(solref=MUJOCO_SOLREF, condim=3 if friction else 1)

    @classmethod
    def soft(cls, timeconst: float = 0.18, friction: bool = False) -> TwinContact:
        """A wall made soft the way MuJoCo users make one: a longer solref time constant (0.18 s),
        damping ratio 1, default solimp."""
        return cls(solref=(timeconst, 1.0), condim=3 if friction else 1)

    @property
    def calibrated(self) -> bool:
        return self.solref is None

    def attributes(self) -> str:
        """The geom attributes of the contact (solref only when raw: the calibrated one is set after compiling)."""
        if self.calibrated:
            d = _f(self.impedance)
            solimp = f"{d} {d} 0.001 0.5 2"
        else:
            solimp = " ".join(_f(x) for x in self.solimp)
        out = f'condim="{self.condim}" solimp="{solimp}" friction="{" ".join(_f(x) for x in self.friction)}"'
        if not self.calibrated:
            assert self.solref is not None
            out += f' solref="{_f(self.solref[0])} {_f(self.solref[1])}"'
        return out


def _mujoco():
    try:
        import mujoco
    except ImportError as e:  # pragma: no cover - exercised only without the extra
        raise ImportError("anic.world.twin needs MuJoCo: pip install 'anic[mujoco]'") from e
    return mujoco


def _f(x) -> str:
    return repr(float(x))


def current_scale(plant, motor: str = "user") -> np.ndarray:
    """Factor c with MuJoCo's activation = c x our armature current (1 for ``motor="user"``)."""
    if motor == "dcmotor":
        return np.asarray(plant.motor.K_T, float) / np.asarray(plant.motor.K_B, float)
    return np.ones(2)


def mjcf(
    plant,
    motor: str = "user",
    timestep: float = 1e-3,
    eps: float = 1e-12,
    wall: bool = True,
    tip_radius: float = TIP_RADIUS_M,
    contact: TwinContact | None = None,
) -> str:
    """The MJCF text of the arm of ``plant`` (a :class:`anic.world.plant.PlantParams`), with the wall
    plane and the tip sphere if ``wall`` (contact disabled otherwise), in contact as ``contact`` says
    (default: the calibrated spring of :class:`TwinContact`)."""
    contact = contact or TwinContact()
    r, mo = plant.robot, plant.motor
    Fv = np.asarray(plant.viscous, float)
    if motor == "user":
        acts = "\n".join(
            f'    <general name="motor{j + 1}" joint="j{j + 1}" dyntype="user" gaintype="fixed" '
            f'gainprm="{_f(mo.K_T[j])}" biastype="none" actearly="false"/>'
            for j in range(2)
        )
    elif motor == "dcmotor":
        c = current_scale(plant, motor)
        acts = "\n".join(
            f'    <dcmotor name="motor{j + 1}" joint="j{j + 1}" motorconst="{_f(mo.K_B[j])} {_f(mo.K_B[j])}" '
            f'resistance="{_f(mo.R[j] / c[j])}" inductance="{_f(mo.L[j] / c[j])} 0"/>'
            for j in range(2)
        )
    else:
        raise ValueError(f"motor must be 'user' or 'dcmotor', got {motor!r}")
    inertia = f"{_f(eps)} {_f(eps)} {_f(eps)}"
    c_attr = contact.attributes()
    if wall:
        flag = ""
        x_plane = float(plant.environment.x_e) + tip_radius
        plane = f'    <geom name="wall" type="plane" size="0 0 1" pos="{_f(x_plane)} 0 0" zaxis="-1 0 0" {c_attr}/>\n'
        tip = f'        <geom name="tip" type="sphere" size="{_f(tip_radius)}" pos="{_f(r.l2)} 0 0" mass="0" {c_attr}/>\n'
    else:
        flag, plane, tip = '\n    <flag contact="disable"/>\n  ', "", ""
    return f"""<mujoco model="anic-planar2">
  <compiler inertiafromgeom="false"/>
  <option timestep="{_f(timestep)}" integrator="RK4" gravity="0 0 {_f(-r.g)}">{flag}</option>
  <worldbody>
{plane}    <body name="link1">
      <joint name="j1" type="hinge" axis="0 -1 0" damping="{_f(Fv[0])}"/>
      <inertial pos="{_f(r.l1)} 0 0" mass="{_f(r.m1)}" diaginertia="{inertia}"/>
      <body name="link2" pos="{_f(r.l1)} 0 0">
        <joint name="j2" type="hinge" axis="0 -1 0" damping="{_f(Fv[1])}"/>
        <inertial pos="{_f(r.l2)} 0 0" mass="{_f(r.m2)}" diaginertia="{inertia}"/>
{tip}      </body>
    </body>
  </worldbody>
  <actuator>
{acts}
  </actuator>
</mujoco>
"""


def build(
    plant,
    motor: str = "user",
    timestep: float = 1e-3,
    eps: float = 1e-12,
    wall: bool = True,
    tip_radius: float = TIP_RADIUS_M,
    contact: TwinContact | None = None,
):
    """Compile :func:`mjcf` (``actearly`` off) and, with a calibrated wall (:class:`TwinContact`), set
    the contact's ``solref`` so that its static stiffness and damping are the plant's K_e [N/m] and
    B_e [N s/m]."""
    contact = contact or TwinContact()
    mujoco = _mujoco()
    mujoco.set_mjcb_act_dyn(None)  # compiling runs the model once: another arm's callbacks would fail on it
    mujoco.set_mjcb_passive(None)
    m = mujoco.MjModel.from_xml_string(mjcf(plant, motor, timestep, eps, wall, tip_radius, contact))
    m.actuator_actearly[:] = 0
    if wall and contact.calibrated:
        A = float(m.body_invweight0[m.body("link2").id, 0])
        scale = (1.0 - contact.impedance) * A
        for name in ("wall", "tip"):
            m.geom_solref[m.geom(name).id] = (-float(plant.environment.K_e) * scale, -float(plant.environment.B_e) * scale)
    return m


def current_callback(plant, disturbance: bool = True):
    """``mjcb_act_dyn`` for ``motor="user"``: dI/dt = (u - R I - K_B q̇ - u_e(t)) / L (Eq. 8)."""
    L, R, KB = (np.asarray(getattr(plant.motor, k), float) for k in ("L", "R", "K_B"))
    u_e = _wave(plant.disturbance, "u") if disturbance else (lambda t: np.zeros(2))

    def act_dyn(m, d, i):
        j = m.actuator_actadr[i]
        return (d.ctrl[i] - R[i] * d.act[j] - KB[i] * d.actuator_velocity[i] - u_e(d.time)[i]) / L[i]

    return act_dyn


def passive_callback(plant):
    """``mjcb_passive``: the tanh-smoothed Coulomb friction and the torque disturbance τ_d(t) [N m]."""
    Fc = np.asarray(plant.coulomb, float)
    vs = float(plant.v_smooth)
    tau_d = _wave(plant.disturbance, "tau")

    def passive(m, d):
        d.qfrc_passive[:] -= Fc * np.tanh(d.qvel / vs) + tau_d(d.time)

    return passive


def _wave(dist, which: str) -> Callable[[float], np.ndarray]:
    a, b, w = (np.asarray(getattr(dist, f"{which}_{k}"), float) for k in ("cos", "sin", "freq"))
    s = float(dist.scale)
    return lambda t: s * (a * np.cos(w * t) + b * np.sin(w * t))


class MujocoArm:
    """The scenario's actual arm, motors, friction, disturbances and wall, simulated by MuJoCo.

    ``source`` is a preset, a TOML path or a resolved scenario (dict); ``overrides`` dotted keys.
    ``contact`` (:class:`TwinContact`) says how the wall's contact is made in MuJoCo: by default the
    calibrated spring with impedance ``impedance`` = d (module docstring). The state starts at
    ``initial.q``, ``initial.dq``, ``initial.current``; one :meth:`step` is ``simulation.dt``
    (``simulation.substeps`` RK4 steps of MuJoCo). The drive's limits, the sensors' models and the
    control delay of the scenario are not modelled (the controller's side applies the voltage
    limit).
    """

    def __init__(
        self,
        source: str | Path | dict = "case1",
        overrides: dict[str, Any] | None = None,
        *,
        impedance: float = 0.001,
        contact: TwinContact | None = None,
        tip_radius: float = TIP_RADIUS_M,
    ):
        contact = contact or TwinContact(impedance=impedance)
        self.contact = contact
        mujoco = _mujoco()
        self._mj = mujoco
        self.config = source if isinstance(source, dict) else resolve(source, overrides)
        self.plant = build_model(self.config).plant
        if not isinstance(self.plant.robot, Planar2):
            raise ConfigError(
                "robot.urdf" if self.config["robot.urdf"] else "environment.normal",
                "the MuJoCo twin (anic.twin) models the paper's two-link planar arm with the wall along x only; "
                "use it with such a scenario",
            )
        env = self.plant.environment
        if contact.calibrated and (type(env) is not KelvinVoigt or float(env.mu) != 0.0):
            raise ConfigError(
                "environment.model" if type(env) is not KelvinVoigt else "environment.mu",
                f"the twin's calibrated wall is MuJoCo's spring-damper matched to a frictionless Kelvin-Voigt wall (K_e, B_e); "
                f"this scenario's is {type(env).__name__}{' with surface friction' if type(env) is KelvinVoigt else ''}: "
                "pass TwinContact(solref=..., solimp=..., friction=...) for MuJoCo's own contact instead",
            )
        cfg = self.config
        self.dt = float(cfg["simulation.dt"])
        self.n_steps = int(round(cfg["simulation.duration"] / self.dt))
        self.substeps = int(cfg["simulation.substeps"])
        self.model = build(self.plant, "user", self.dt / self.substeps, tip_radius=tip_radius, contact=contact)
        self.data = mujoco.MjData(self.model)
        self._act = current_callback(self.plant)
        self._passive = passive_callback(self.plant)
        self._tip_geom = self.model.geom("tip").id
        self._wall = self.model.geom("wall").id
        self.reset()

    def reset(self) -> None:
        """Back to the scenario's initial state at t = 0."""
        mj, d, cfg = self._mj, self.data, self.config
        mj.mj_resetData(self.model, d)
        d.qpos[:] = cfg["initial.q"]
        d.qvel[:] = cfg["initial.dq"]
        d.act[:] = cfg["initial.current"]
        self._install()
        mj.mj_forward(self.model, d)

    def _install(self) -> None:
        self._mj.set_mjcb_act_dyn(self._act)
        self._mj.set_mjcb_passive(self._passive)

    def close(self) -> None:
        """Unset MuJoCo's global callbacks."""
        self._mj.set_mjcb_act_dyn(None)
        self._mj.set_mjcb_passive(None)

    @property
    def t(self) -> float:
        return float(self.data.time)

    @property
    def q(self) -> np.ndarray:
        """Joint positions [rad]."""
        return self.data.qpos.copy()

    @property
    def dq(self) -> np.ndarray:
        """Joint velocities [rad/s]."""
        return self.data.qvel.copy()

    @property
    def current(self) -> np.ndarray:
        """Armature currents [A]."""
        return self.data.act.copy()

    def tip(self) -> np.ndarray:
        """End-effector position X = (world x, world z) [m]."""
        p = self.data.geom_xpos[self._tip_geom]  # the tip sphere's centre
        return np.array([p[0], p[2]])

    def contact_force(self) -> np.ndarray:
        """The force the arm exerts on the wall, in task axes [N] (+x into the wall): what a force
        sensor at the tip reads (after the latest :meth:`step` or :meth:`reset`)."""
        mj, m, d = self._mj, self.model, self.data
        f = np.zeros(3)
        c6 = np.zeros(6)
        for i in range(d.ncon):
            con = d.contact[i]
            mj.mj_contactForce(m, d, i, c6)
            world = con.frame.reshape(3, 3).T @ c6[:3]  # the force on geom2, from geom1, in world axes
            f += world if con.geom2 == self._wall else -world  # on the wall
        return np.array([f[0], f[2]])

    def step(self, u) -> None:
        """Apply the armature voltages ``u`` [V] for one control period (zero-order hold)."""
        u = np.asarray(u, dtype=np.float64)
        if u.shape != (2,) or not np.isfinite(u).all():
            raise ArgumentError("u", f"expected 2 finite voltages, got {u.tolist()}")
        self._install()
        self.data.ctrl[:] = u
        for _ in range(self.substeps):
            self._mj.mj_step(self.model, self.data)
        self._mj.mj_forward(self.model, self.data)  # contacts and forces at the new state


def closed_loop(
    source: str | Path | dict = "case1",
    overrides: dict[str, Any] | None = None,
    *,
    impedance: float = 0.001,
    contact: TwinContact | None = None,
    controller=None,
    log: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Run ``RealtimeController`` against :class:`MujocoArm` at the scenario's sample period for its
    duration, or until the controller's health rule stops it (``metrics["stopped"]`` says why).
    Returns ``{"signals", "metrics", "loop_us"}``: the recorded signals (the names of
    :data:`anic.SIGNALS` the loop has), the metrics of :func:`anic.compute_metrics` on them, and the
    p50 / p99 time of one loop iteration [µs]. ``controller`` is a :class:`anic.RealtimeController`
    (default: one for the same scenario); ``contact`` the wall's contact in MuJoCo (default: the
    calibrated spring at impedance ``impedance``, :class:`TwinContact`)."""
    arm = MujocoArm(source, overrides, impedance=impedance, contact=contact)
    cfg = arm.config
    ctrl = controller or RealtimeController(cfg)
    ctrl.reset()
    n = arm.n_steps
    own = tuple(k for k in ctrl.model.controller.signals() if np.shape(ctrl.model.q0) == (2,))
    names = ("q", "dq", "i", "dq_hat", "i_hat", "X", "F_e", "u", "X_r", "F_d", "F_ref", "contact")
    rec = {k: np.full((n, 2), np.nan) for k in names}
    info_keys = ("X_r", "F_d", "F_ref", "contact", *own)
    loop = np.zeros(n)
    say = log or (lambda s: None)
    try:
        for k in range(n):
            est = ctrl.model.observer.estimate(ctrl.state[0])  # the observer's estimate at sample k (recorded, not timed)
            rec["dq_hat"][k], rec["i_hat"][k] = np.asarray(est.dq), np.asarray(est.i)
            t0 = time.perf_counter()
            q, F = arm.q, arm.contact_force()
            u = ctrl.step(q, F, arm.current) if ctrl.model.measured_current else ctrl.step(q, F)
            rec["q"][k], rec["dq"][k], rec["i"][k], rec["X"][k], rec["F_e"][k], rec["u"][k] = q, arm.dq, arm.current, arm.tip(), F, u
            arm.step(u)
            loop[k] = time.perf_counter() - t0
            info = ctrl.info
            assert info is not None  # set by step
            for key in info_keys:
                if key not in rec:
                    rec[key] = np.full((n, *np.shape(info[key])), np.nan)
                rec[key][k] = info[key]
            if k % 5000 == 4999:
                say(f"t = {arm.t:.1f} s")
            if not ctrl.healthy:
                break
    finally:
        arm.close()
    rec["t"] = np.arange(n) * arm.dt
    diverged = ctrl.problem is not None and ctrl.problem.startswith("diverged")
    metrics = compute(
        rec,
        diverged,
        None if ctrl.failed_at is None else ctrl.failed_at * arm.dt,
        **health_config(cfg),
    )
    metrics["stopped"] = ctrl.problem  # the controller's health rule stopped the loop (RealtimeController.problem), or None
    return {
        "signals": rec,
        "metrics": metrics,
        "loop_us": (float(np.percentile(loop[: k + 1], 50) * 1e6), float(np.percentile(loop[: k + 1], 99) * 1e6)),
    }
