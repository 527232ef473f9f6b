"""The environment as pure functions over explicit state: :func:`reset` and :func:`step`.

One step is one control period of the engine's loop (:mod:`anic.engine`), with the controller
block's voltage replaced by the agent's action (or added to it, ``residual=True``):

1. the observation of sample k: the measured q_m(t_k), F_m(t_k) (the scenario's sensor models:
   noise, quantisation, force filter) and the reference X_r, Ẋ_r, F_d at t_k;
2. u_k = action (``residual``: the controller block's voltage from the same measurements + action),
   clipped to the action bound, then the drive's limit (``actuator.voltage_limit``);
3. the drive's delay queue, the observer block's step with the applied voltage, the plant RK4 over
   [t_k, t_(k+1)] with u held (:func:`anic.world.plant.rk4_step`), the measurement of sample k + 1.

These are the engine's own functions (:func:`anic.engine.update`, :func:`anic.world.sensors.measure`,
the observer block's ``step``), so driving the environment with :class:`anic.RealtimeController`'s
voltages reproduces ``anic run`` (tests/test_gym.py).

**Reward** (:class:`Task`): the per-sample form of ``anic tune``'s objective (docs/tuning.md). Where
the tuner scores a run by sum_k w_k RMS_k / s_k, sample k is rewarded

    r_k = -(1/N) [ w_pos free_k |E_pos|² / s_pos²  +  w_orient free_k |E_rot|² / s_orient²
                   + w_force settled_k (F_d,n - F_e,n)² / s_force²
                   + w_volt late_k (max(0, max_j |u_j| / V_lim - 1) + saturated_k)
                   + w_chatter late_k |u_k - u_(k-1)|² / (1 V)² ]

with N the episode's samples, E = X_r - X (actual position, in the told wall's frame), F_e the actual
force, so that the return of a whole episode is minus the weighted mean squares of the tuner's terms.
The windows are the metrics' (docs/metrics.md) with the contact mode of D29's rule
(:func:`anic.control.contact_mode.update_mode_measured`, the ANIC's, with ``controller.contact_force_on``,
``_off``, ``contact_lost_time``) applied to the measurements and the reference, whatever drives the arm:
``free_k`` outside contact from t = 2 s, ``settled_k`` from 0.5 s after contact was entered, ``late_k``
from t = 1 s; in an episode shorter than 4 s the free and late windows start at T/2 instead
(:func:`window_starts`: a short episode is judged on its second half, it does not score 0). The
return is of order 1 at the success thresholds (an error of ``montecarlo.success_pos_m`` all episode
long returns -w_pos); ``Task.reward_scale`` multiplies every reward. A divergence (a non-finite state, or a state or u beyond ``simulation.max_state``)
ends the episode (``terminated``) with the tuner's penalty -P (2 - t/T), P = ``tune.divergence_penalty``;
the states are then held.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax.flatten_util import ravel_pytree

from .._pytree import Pytree, pytree, static
from .._types import Scalar, Vec
from ..control.blocks import ObserverInputs
from ..control.contact_mode import update_mode_measured
from ..engine import Model, _healthy, delayed, init_state, nominal_robot, references, state_inputs, update
from ..metrics import CONTACT_SETTLE_S, FREE_AFTER_S, OBSERVER_AFTER_S
from ..world import drive
from ..world import plant as plant_mod
from ..world import sensors as sens

__all__ = ["REWARD_TERMS", "EnvState", "Task", "observe", "reset", "rollout", "step", "window_starts"]

#: the parts of the reward, in the order :func:`step` returns them (``info["reward_terms"]``)
REWARD_TERMS = ("position", "orientation", "force", "voltage_excess", "chatter")


@pytree
class Task(Pytree):
    """The reward's constants and the action bound (module docstring); a leaf per number."""

    F_on: Scalar  # [N] contact is entered at this measured normal force (controller.contact_force_on)
    F_off: Scalar  # [N] ... and lost below this (controller.contact_force_off)
    t_lost: Scalar  # [s] ... for this long (controller.contact_lost_time)
    s_pos: Scalar  # [m] montecarlo.success_pos_m
    s_force: Scalar  # [N] montecarlo.success_force_N
    s_orient: Scalar  # [rad]
    w_pos: Scalar
    w_orient: Scalar
    w_force: Scalar
    w_volt: Scalar
    w_chatter: Scalar
    v_lim: Scalar  # [V] for the voltage-excess term (0: off)
    u_bound: Scalar  # [V] the action box: actuator.voltage_limit, else simulation.voltage_plausible
    penalty: Scalar  # tune.divergence_penalty
    duration: Scalar  # [s] T
    reward_scale: Scalar = 1.0  # every reward (and the divergence's penalty) is multiplied by it
    n_pos: int = static(default=2)  # position coordinates of the task (the rest: rotation vector)


@pytree
class EnvState(Pytree):
    """Everything one environment carries from a step to the next."""

    k: jax.Array  # sample index (int64)
    plant: plant_mod.PlantState
    observer: object
    controller: object
    aux: dict  # the force filter's state and the drive's delay queue (engine.init_state)
    q_m: Vec  # measured joint positions of sample k [rad]
    F_m: Vec  # measured force of sample k, told wall's frame [N]
    X: Vec  # the actual end-effector position of sample k, told wall's frame [m] (the reward's)
    F_e: Vec  # the actual contact force of sample k [N] (the reward's; F_m is what the sensor makes of it)
    refs: tuple  # the reference (X_r, Ẋ_r, F_d) of sample k
    contact: Vec  # the reward's contact mode per task axis (D29's rule on the measurements; 1 = contact)
    low_time: Scalar  # [s] how long the measured normal force has been below F_off
    t_entry: Scalar  # [s] when contact was last entered
    u_prev: Vec  # [V] the previous applied voltage (chatter term)
    done: jax.Array  # bool: the episode has ended (terminated or truncated)


def window_starts(duration):
    """``(t_free, t_late)`` [s]: where the reward's free-space and late (voltage) windows start in an
    episode of ``duration`` T: the metrics' 2 s and 1 s, but never after T/2, so that an episode shorter
    than the windows (T < 4 s) is judged on its second half instead of scoring 0 whatever the policy does."""
    half = 0.5 * duration
    return jnp.minimum(FREE_AFTER_S, half), jnp.minimum(OBSERVER_AFTER_S, half)


def _sample(m: Model, k, ps, F_filt):
    """What sample k holds before anything acts: the actual X and F_e, the measurements (and the force
    filter's new state), the reference."""
    X = m.plant.robot.fk(ps.q)
    F_e = m.plant.environment.force(X, m.plant.robot.jacobian(ps.q) @ ps.dq)
    q_m, F_m, F_filt = sens.measure(m.sensors, F_filt, k, ps.q, F_e, m.dt)
    return dict(X=X, F_e=F_e, q_m=q_m, F_m=F_m, refs=references(m, k * m.dt)), F_filt


def reset(m: Model) -> EnvState:
    """The state of sample 0: the scenario's initial plant, observer and controller states, measured."""
    ps, os_, cs, aux = init_state(m)
    k = jnp.zeros((), jnp.int64)
    sample, F_filt = _sample(m, k, ps, aux["F_filt"])
    return EnvState(
        k=k,
        plant=ps,
        observer=os_,
        controller=cs,
        aux=dict(aux, F_filt=F_filt),
        **sample,
        contact=jnp.zeros_like(sample["F_m"]),
        low_time=jnp.zeros(()),
        t_entry=jnp.asarray(jnp.inf),
        u_prev=jnp.zeros_like(ps.q),
        done=jnp.array(False),
    )


def observe(m: Model, s: EnvState, estimates: bool) -> dict:
    """The observation of sample k (module docstring, step 1), in the scenario's task coordinates (the
    told wall's frame turned back: what a force sensor on the arm and the TOML's reference give)."""
    X_r, dX_r, F_d = s.refs
    R = m.reference.frame
    back = (lambda v: v) if R is None else (lambda v: R.T @ v)
    obs = dict(q=s.q_m, F_e=back(s.F_m), X_r=back(X_r), dX_r=back(dX_r), F_d=back(F_d))
    if estimates:
        est = m.observer.estimate(s.observer)
        obs.update(q_hat=est.q, dq_hat=est.dq, i_hat=est.i)
    return obs


def step(m: Model, task: Task, s: EnvState, action, residual: bool = False):
    """One control period (module docstring). Returns ``(state, reward, terminated, truncated, u, u_model, terms)``:
    ``u`` [V] the voltage applied at sample k, ``u_model`` [V] the controller block's (zero unless ``residual``),
    ``terms`` the reward's parts in the order of :data:`REWARD_TERMS` (their sum is the reward, before a
    divergence's penalty)."""
    k, t = s.k, s.k * m.dt
    ps, os_, cs, aux = s.plant, s.observer, s.controller, s.aux
    X_r, dX_r, F_d = s.refs
    if residual:
        x2, x3 = state_inputs(m, ps)
        cs2, u_model, _ = update(m, k, os_, cs, s.q_m, s.F_m, s.refs, x2=x2, x3=x3)
    else:
        cs2, u_model = cs, jnp.zeros_like(ps.q)
    u_cmd = drive.saturate(m.actuator, jnp.clip(u_model + action, -task.u_bound, task.u_bound))
    u, queue = delayed(m, aux["u_queue"], u_cmd)
    os2, _ = m.observer.step(os_, ObserverInputs(q=s.q_m, u=u, F_e=s.F_m, dt=m.dt))
    ps2 = plant_mod.rk4_step(m.plant, t, ps, u, m.dt, m.substeps)
    sample2, F_filt2 = _sample(m, k + 1, ps2, aux["F_filt"])

    # reward of sample k (module docstring)
    E = X_r - s.X
    P = task.n_pos
    X_m = nominal_robot(m).fk(s.q_m)
    contact, entered, _, low_time = update_mode_measured(
        s.contact, s.F_m, X_r, X_m, dX_r, s.low_time, task.F_on, task.F_off, task.t_lost, m.dt
    )
    c = contact[0] > 0.5
    t_entry = jnp.where(entered[0] > 0.5, t, s.t_entry)
    t_free, t_late = window_starts(task.duration)
    free = jnp.all(contact < 0.5) & (t >= t_free)
    settled = c & (t - t_entry >= CONTACT_SETTLE_S)
    late = t >= t_late
    v_lim = jnp.maximum(task.v_lim, 1e-300)
    excess = jnp.maximum(0.0, jnp.max(jnp.abs(u)) / v_lim - 1.0) + jnp.any(jnp.abs(u) >= v_lim * (1 - 1e-9))
    excess = jnp.where(task.v_lim > 0, excess, 0.0)
    chatter = jnp.where(k > 0, jnp.sum((u - s.u_prev) ** 2), 0.0)
    n_steps = m.n_steps
    terms = (
        -jnp.stack(
            [
                task.w_pos * free * jnp.sum(E[:P] ** 2) / task.s_pos**2,
                task.w_orient * free * jnp.sum(E[P:] ** 2) / task.s_orient**2,
                task.w_force * settled * (F_d[0] - s.F_e[0]) ** 2 / task.s_force**2,
                late * task.w_volt * excess,
                late * task.w_chatter * chatter,
            ]
        )
        / n_steps
    )
    reward = jnp.sum(terms)

    new = EnvState(
        k=k + 1,
        plant=ps2,
        observer=os2,
        controller=cs2,
        aux=dict(F_filt=F_filt2, u_queue=queue),
        **sample2,
        contact=contact,
        low_time=low_time,
        t_entry=t_entry,
        u_prev=u,
        done=jnp.array(False),
    )
    healthy = _healthy(m, (ps2, os2), u, flat=ravel_pytree((ps2, os2, cs2))[0])
    terminated = ~healthy
    reward = jnp.where(terminated, reward - task.penalty * (2.0 - t / task.duration), reward) * task.reward_scale
    terms = terms * task.reward_scale
    new = jax.tree_util.tree_map(lambda old, x: jnp.where(terminated, old, x), s, new)  # a divergence holds the states
    truncated = (~terminated) & (k + 1 >= n_steps)
    new = new.replace(done=terminated | truncated)
    return new, reward, terminated, truncated, u, u_model, terms


def rollout(m: Model, task: Task, policy, params, n_steps: int | None = None, residual: bool = False, estimates: bool = False):
    """A whole episode in one ``lax.scan``: ``policy(params, obs) -> action`` [V] at every sample (``obs`` as
    :func:`observe` gives it), from :func:`reset`. Returns ``(rewards, terminated)``: the (n_steps,) rewards,
    0 after a divergence (whose sample carries the penalty), and whether one happened. Differentiable in
    ``params`` (``jax.grad`` of ``rewards.sum()``: the gradient through the plant, the observer and the
    controller; tests/test_gym.py checks it against finite differences) and batchable with ``jax.vmap``;
    no Python runs per step. ``n_steps`` defaults to the episode (``m.n_steps``)."""
    n = m.n_steps if n_steps is None else int(n_steps)

    def body(carry, _):
        s, ended = carry
        a = policy(params, observe(m, s, estimates))
        s2, r, term, _, _, _, _ = step(m, task, s, a, residual)
        return (s2, ended | term), jnp.where(ended, 0.0, r)

    (_, ended), rewards = jax.lax.scan(body, (reset(m), jnp.array(False)), None, length=n)
    return rewards, ended
