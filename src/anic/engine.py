"""The fixed-step closed loop: sampling, zero-order hold, RK4 substeps, ``lax.scan``, ``vmap``.

One control period of length dt, at t_k = k dt:

1. sensors: q(t_k) and F_e(t_k), the environment block's force at the actual end-effector state;
2. reference X_r, Ẋ_r, F_d at t_k;
3. the controller block (:class:`anic.control.blocks.Controller`; the ANIC, Eqs. 41-71, by default)
   from q, F_e and the observer's estimate of t_k -> u_k;
4. the observer block (the NAO, Eqs. 27-34, by default) steps from (q, u_k, F_e) to t_{k+1};
5. plant (Eqs. 7-8) RK4 over [t_k, t_{k+1}] with u_k held, ``substeps`` steps.

A whole run is one jit-compiled ``lax.scan`` in float64 (outer scan over blocks of
``weights_every`` samples, at whose ends the network weights are stored). Steps 2-3 are
:func:`update`, which :class:`anic.RealtimeController` calls alone on a real arm. Divergence
is detected inside the loop: the first sample whose new state is non-finite or whose
physical states or u exceed ``max_state`` in magnitude freezes the states, sets
``diverged`` and records the time; recorded signals after it are NaN.

What is recorded: the common core of :data:`SIGNALS` and, under their own names, the outputs each
block declares in its ``SIGNALS`` (:func:`signal_table`); the network weights come from the blocks'
``weights`` methods, every ``weights_every`` samples.
:func:`simulate_batch` runs the same function under ``vmap`` over stacked models, and
:func:`simulate_metrics_batch` the same loop keeping metrics instead of time series (the
Monte Carlo loop); there is no second implementation.

Layout choices that only cut kernel launches on CPU (the values are the same): a single run
(:func:`_run`) carries its states packed into one vector and evaluates step 2, a function of
time only, for all samples before the loop; the Monte Carlo loop (:func:`_run_metrics`)
carries the state pytree, one select per leaf for the divergence hold, and evaluates step 2
inside the loop, so that its memory is O(batch) (docs/performance.md).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

from . import metrics as met
from ._pytree import Pytree, pytree, static
from ._setup import configure, on_release
from ._types import Scalar, Vec
from .control import reference as ref_mod
from .control.blocks import CORE_OUTPUTS, ControlInputs, Controller, Observer, ObserverInputs
from .world import drive
from .world import plant as plant_mod
from .world import sensors as sens

#: Inner-loop unroll factor of the time scan (measured fastest on a 2-core CPU, see docs/performance.md).
UNROLL = 1


@pytree
class Model(Pytree):
    """Everything a run needs, immutable: parameters as leaves, sizes and flags static."""

    plant: plant_mod.PlantParams
    observer: Observer  # an observer block (anic.control.blocks.Observer): the NAO or a baseline's
    controller: Controller  # a controller block (anic.control.blocks.Controller): the ANIC or a baseline
    reference: ref_mod.Reference
    sensors: sens.SensorParams
    actuator: drive.ActuatorParams
    q0: Vec  # [rad]
    dq0: Vec  # [rad/s]
    i0: Vec  # [A]
    dt: Scalar  # [s]
    max_state: Scalar
    voltage_plausible: Scalar = 0.0  # [V]: without a voltage limit, a larger |u| does not regulate (metrics, realtime; 0: unchecked)
    force_err_fraction: Scalar = met.FORCE_ERR_FRACTION  # [-] the force rule's share of |F_d| (realtime; 0: unchecked)
    position_err_max: Scalar = met.POSITION_ERR_MAX_M  # [m] the position rule's bound in free space (realtime; 0: unchecked)
    n_steps: int = static(default=50000)
    substeps: int = static(default=1)
    weights_every: int = static(default=50)
    true_states: bool = static(default=False)
    measured_current: bool = static(default=False)  # controller gets the true I (a current sensor), x̂2 from the observer


#: The common core of the recorded signals: name -> (unit, description). Vector signals have one
#: column per joint (suffix _1, _2, ... in tables) or per task axis (:data:`TASK_SIGNALS`, suffixes
#: of :func:`task_axis_names`). Each block adds its own (``SIGNALS`` of the controller and the
#: observer); :func:`signal_table` gives a model's whole set.
SIGNALS: dict[str, tuple[str, str]] = {
    "t": ("s", "time of the sample"),
    "q": ("rad", "joint positions (actual)"),
    "dq": ("rad/s", "joint velocities (actual)"),
    "i": ("A", "armature currents (actual)"),
    "q_hat": ("rad", "observer x̂1"),
    "dq_hat": ("rad/s", "observer x̂2 (estimated joint velocities)"),
    "i_hat": ("A", "observer x̂3 (estimated currents; a lumped acceleration as printed)"),
    "X": ("m", "end-effector position (actual)"),
    "dX": ("m/s", "end-effector velocity (actual)"),
    "X_hat": ("m", "end-effector position from x̂1 (observed)"),
    "dX_hat": ("m/s", "end-effector velocity J(q) x̂2 (observed)"),
    "X_r": ("m", "reference position"),
    "dX_r": ("m/s", "reference velocity"),
    "F_e": ("N", "contact force (actual)"),
    "F_meas": ("N", "contact force as measured by the controller (noise, filter; = F_e when ideal)"),
    "F_d": ("N", "desired contact force"),
    "F_ref": ("N", "force reference used by the controller"),
    "u": ("V", "armature voltages applied (after limits and delay)"),
    "contact": ("-", "controller mode per task axis (1 = contact)"),
}


#: The core signals with one value per task axis, in the wall's frame (the others are per joint).
TASK_SIGNALS = frozenset({"X", "dX", "X_hat", "dX_hat", "X_r", "dX_r", "F_e", "F_meas", "F_d", "F_ref", "contact"})


def task_axis_names(d: int) -> list[str]:
    """Names of the ``d`` task axes in the wall's frame: the normal ``n`` (into the wall), the
    tangents ``t1``, ``t2``; a pose task (d = 6) adds the rotation-vector components ``rn``,
    ``rt1``, ``rt2``. In the paper's unturned two-link setup n is its x and t1 its y."""
    pos = ["n", "t1", "t2"]
    if d == 6:
        return pos + ["r" + a for a in pos]
    if d <= 3:
        return pos[:d]
    raise ValueError(f"a task of {d} coordinates has no axis names; anic's tasks have 1-3 (position) or 6 (pose)")


def task_signals(m: Model) -> frozenset[str]:
    """The names among :func:`signal_table` that are per task axis: the core's and the blocks' own."""
    return TASK_SIGNALS | m.controller.task_signals() | m.observer.task_signals()


def signal_table(m: Model) -> dict[str, tuple[str, str]]:
    """Every signal a run of ``m`` records: the core :data:`SIGNALS`, then the controller's and the
    observer's own (their ``SIGNALS``). A block output may not reuse another signal's name."""
    table = dict(SIGNALS)
    for block in (m.controller, m.observer):
        for name, meta in block.signals().items():
            if name in table:
                raise ValueError(f"{type(block).__name__} records {name!r}, a name the loop already records; rename it")
            table[name] = meta
    return table


class State(NamedTuple):
    """The states of a run (a pytree; it unpacks as ``ps, os_, cs, aux``)."""

    plant: plant_mod.PlantState
    observer: Any  # the observer block's state
    controller: Any  # the controller block's state
    aux: dict  # F_filt: the force filter's output [N]; u_queue: the drive's queue of delayed voltages [V]


class LoopCarry(NamedTuple):
    """What the time loop carries from sample to sample."""

    k: Any  # the sample index (int64)
    state: Any  # the run's :class:`State`, or (:func:`_run`) the same packed into one vector
    diverged: Any  # bool: a sample has broken the divergence rule (the states are held since)
    t_div: Any  # [s] the time of that sample (NaN until then)


class Run(NamedTuple):
    """What :func:`simulate` returns (it unpacks as ``signals, weights, diverged, diverged_at_s, final``)."""

    signals: dict  # name -> (n_steps, ...) array (:func:`signal_table`)
    weights: dict  # the blocks' network weights every ``weights_every`` samples, and their times "t" [s]
    diverged: Any  # bool
    diverged_at_s: Any  # [s], NaN if it did not diverge
    final: dict  # the final plant, observer and controller states


def init_state(m: Model) -> State:
    """Initial (plant, observer, controller, auxiliary) states of a run.

    The auxiliary state holds the force-filter output and the queue of delayed voltages."""
    n = m.q0.shape[0]
    return State(
        plant=plant_mod.PlantState(m.q0, m.dq0, m.i0),
        observer=m.observer.init(m.q0),
        controller=m.controller.init(n),
        aux=dict(F_filt=jnp.zeros(n), u_queue=jnp.zeros((m.actuator.delay_samples, n))),
    )


#: Core signals recorded inside the loop (before the blocks' own); the others of SIGNALS are derived after it.
_RAW = ("q", "dq", "i", "q_hat", "dq_hat", "i_hat", "F_e", "F_meas", "F_ref", "u", "contact")
#: Signals of step 2, evaluated before the loop (:func:`references`).
_REF = ("X_r", "dX_r", "F_d")


def _raw_names(m: Model) -> tuple[str, ...]:
    """The names recorded inside the loop: the core, then the controller's and the observer's own."""
    return _RAW + tuple(m.controller.signals()) + tuple(m.observer.signals())


def weights_of(m: Model, os_, cs) -> dict:
    """The blocks' network weights to record (:meth:`~anic.control.blocks.Controller.weights`)."""
    return {**m.observer.weights(os_), **m.controller.weights(cs)}


def references(m: Model, t):
    """Step 2 at sample time t: ``(X_r, Ẋ_r, F_d)``. A function of time only, so :func:`_run`
    evaluates it for all samples at once before the loop."""
    X_r, dX_r = ref_mod.position_velocity(m.reference, t)
    return X_r, dX_r, ref_mod.desired_force(m.reference, t, X_r.shape[0])


def update(m: Model, k, os_, cs, q_m, F_m, refs=None, x2=None, x3=None):
    """The software side of sample k (steps 2-3 and the command of step 4): from the measured
    q [rad] and F_e [N], the controller's voltage u [V] (after the drive's limit) and its outputs.
    ``x2``, ``x3`` replace the observer's x̂2, x̂3 (true-state ablations, a current sensor)."""
    X_r, dX_r, F_d = references(m, k * m.dt) if refs is None else refs
    est = m.observer.estimate(os_)
    x2 = est.dq if x2 is None else x2
    x3 = est.i if x3 is None else x3
    inputs = ControlInputs(X_r=X_r, dX_r=dX_r, F_d=F_d, q=q_m, dq_hat=x2, i_hat=x3, F_e=F_m, dt=m.dt)
    cs2, u_cmd, out = m.controller.step(cs, inputs)
    return cs2, drive.saturate(m.actuator, u_cmd), dict(out, X_r=X_r, dX_r=dX_r, F_d=F_d)


def nominal_robot(m: Model):
    """The arm model the observer and the controller know (the plant's when the observer holds none)."""
    return getattr(m.observer, "robot", m.plant.robot)


def state_inputs(m: Model, ps):
    """``(x2, x3)`` for :func:`update`: the true q̇ and I that replace the observer's x̂2, x̂3 in a
    true-state ablation, the true I for a controller with a current sensor, else None (the estimates)."""
    x2 = ps.dq if m.true_states else None
    x3 = ps.i if (m.true_states or m.measured_current) else None
    return x2, x3


def delayed(m: Model, queue, u_cmd):
    """The drive's delay of ``actuator.delay_samples``: ``(u applied now, the new queue)``."""
    if not m.actuator.delay_samples:
        return u_cmd, queue
    queue = jnp.concatenate([queue, u_cmd[None]])
    return queue[0], queue[1:]


def control_step(m: Model, k, ps, os_, cs, aux, refs=None):
    """One sample of the closed loop (steps 1-5 above). Returns new states, u and the record.

    ``refs`` are :func:`references` at t_k if already evaluated."""
    t = k * m.dt
    X = m.plant.robot.fk(ps.q)
    F_e = plant_mod.contact_force(m.plant, ps)
    q_m, F_m, F_filt = sens.measure(m.sensors, aux["F_filt"], k, ps.q, F_e, m.dt)
    x2, x3 = state_inputs(m, ps)
    cs2, u_cmd, out = update(m, k, os_, cs, q_m, F_m, refs, x2=x2, x3=x3)
    u, queue = delayed(m, aux["u_queue"], u_cmd)
    os2, obs_out = m.observer.step(os_, ObserverInputs(q=q_m, u=u, F_e=F_m, dt=m.dt))
    ps2 = plant_mod.rk4_step(m.plant, t, ps, u, m.dt, m.substeps)
    est = m.observer.estimate(os_)
    rec = dict(
        q=ps.q,
        dq=ps.dq,
        i=ps.i,
        q_hat=est.q,
        dq_hat=est.dq,
        i_hat=est.i,
        X=X,
        F_e=F_e,
        F_meas=F_m,
        u=u,
        **{k_: out[k_] for k_ in ("X_r", "dX_r", "F_d", *CORE_OUTPUTS, *m.controller.signals())},
        **{k_: obs_out[k_] for k_ in m.observer.signals()},
    )
    return ps2, os2, cs2, dict(F_filt=F_filt, u_queue=queue), u, rec


def _healthy(m: Model, state, u, flat=None):
    """The divergence rule (:func:`anic.metrics.bounded`) on the loop's state: True while the state is
    finite and the physical states, the estimate and u are within ``m.max_state``. ``state`` starts
    with the plant's and the observer's states; ``flat``: the whole state packed into one vector, if the
    caller has it."""
    ps, os_ = state[0], state[1]
    est = m.observer.estimate(os_)
    return met.bounded(state if flat is None else flat, [ps.q, ps.dq, ps.i, est.q, est.dq, est.i, u], m.max_state)


def derived_signals(m: Model, raw: dict, t):
    """Add the signals computed from recorded ones (X, dX, X_hat, dX_hat, t), vectorised over time;
    returns them in the order of :func:`signal_table`."""
    r_act = m.plant.robot
    r0 = nominal_robot(m)
    sig = dict(raw)
    sig["t"] = t
    sig["X"] = jax.vmap(r_act.fk)(raw["q"])
    sig["dX"] = jax.vmap(lambda q, dq: r_act.jacobian(q) @ dq)(raw["q"], raw["dq"])
    sig["X_hat"] = jax.vmap(r0.fk)(raw["q_hat"])
    sig["dX_hat"] = jax.vmap(lambda q, dq: r0.jacobian(q) @ dq)(raw["q"], raw["dq_hat"])
    return {k: sig[k] for k in signal_table(m)}


def _advance(m: Model, k, carried, div, t_div, refs, unravel=None):
    """One sample with the divergence hold. Returns the new carried state, the divergence flag
    and time, the record of sample k and whether that sample is valid.

    From the first bad sample on the states are held. How the state is carried is a layout
    choice (the values are the same): with ``unravel``, packed into one vector, so that the hold
    is one select (fewest kernels: best for one run); without, as the (plant, observer,
    controller, aux) pytree with one select per leaf, fused with its producer (best under
    ``vmap``, where packing copies become the larger cost; docs/performance.md)."""
    ps, os_, cs, aux = unravel(carried) if unravel is not None else carried
    ps2, os2, cs2, aux2, u, rec = control_step(m, k, ps, os_, cs, aux, refs)
    new: Any = State(ps2, os2, cs2, aux2)
    if unravel is not None:
        new = ravel_pytree(new)[0]
        bad = (~div) & (~_healthy(m, (ps2, os2), u, flat=new))
    else:
        bad = (~div) & (~_healthy(m, new, u))
    keep = div | bad
    new = jax.tree_util.tree_map(lambda old, x: jnp.where(keep, old, x), carried, new)
    t_div = jnp.where(bad, k * m.dt, t_div)
    return new, keep, t_div, rec, ~keep


def _carry0(m: Model) -> LoopCarry:
    """The initial loop carry."""
    return LoopCarry(k=jnp.zeros((), jnp.int64), state=init_state(m), diverged=jnp.array(False), t_div=jnp.array(jnp.nan))


def _start(m: Model, n_samples: int, block: int):
    """Initial loop carry and the references of every sample."""
    carry0 = _carry0(m)
    # the references depend on time only: evaluate them for every sample before the loop
    k_all = jnp.arange(n_samples, dtype=jnp.int64)
    refs = jax.vmap(lambda k: references(m, k * m.dt))(k_all)
    refs = jax.tree_util.tree_map(lambda a: a.reshape((n_samples // block, block) + a.shape[1:]), refs)
    return carry0, refs


def _run(m: Model) -> Run:
    B = m.weights_every
    n_blocks = -(-m.n_steps // B)
    carry0, refs = _start(m, n_blocks * B, B)
    x0, unravel = ravel_pytree(carry0.state)
    carry0 = carry0._replace(state=x0)

    names = _raw_names(m)

    def sample(carry: LoopCarry, refs):
        x2, keep, t_div, rec, _ = _advance(m, carry.k, carry.state, carry.diverged, carry.t_div, refs, unravel)
        return LoopCarry(carry.k + 1, x2, keep, t_div), rec

    # the record's layout (name, shape), from the shapes of one sample (abstract: no computation)
    rec_shapes = jax.eval_shape(sample, carry0, jax.tree_util.tree_map(lambda a: a[0, 0], refs))[1]
    sizes = [(name, rec_shapes[name].shape) for name in names]

    def inner(carry: LoopCarry, refs):
        carry, rec = sample(carry, refs)
        return carry, jnp.concatenate([jnp.ravel(rec[name]) for name in names])

    def outer(carry: LoopCarry, refs):
        carry, recs = jax.lax.scan(inner, carry, refs, length=B, unroll=UNROLL)
        _, os_, cs, _ = unravel(carry.state)
        return carry, (recs, weights_of(m, os_, cs))

    _, os_, cs, _ = unravel(carry0.state)
    carry, (flat, weights) = jax.lax.scan(outer, carry0, refs, length=n_blocks)
    flat = flat.reshape((n_blocks * B, -1))[: m.n_steps]
    t = jnp.arange(m.n_steps) * m.dt
    # samples at and after a divergence are NaN (the states were frozen there)
    after = (carry.diverged & (t >= carry.t_div))[:, None]
    flat = jnp.where(after, jnp.nan, flat)
    raw, i0 = {}, 0
    for name, a in zip(_REF, refs):
        raw[name] = jnp.where(after, jnp.nan, a.reshape((n_blocks * B,) + a.shape[2:])[: m.n_steps])
    for name, shape in sizes:
        size = int(np.prod(shape))
        raw[name] = flat[:, i0 : i0 + size].reshape((m.n_steps,) + shape)
        i0 += size
    # prepend the initial weights (all zero, Table 1) so the weight history starts at t = 0
    w0 = weights_of(m, os_, cs)
    weights = {k: jnp.concatenate([w0[k][None], w]) for k, w in weights.items()}
    weights["t"] = (jnp.arange(0, n_blocks + 1) * B) * m.dt
    ps_f, os_f, cs_f, _ = unravel(carry.state)
    final = dict(plant=ps_f, observer=os_f, controller=cs_f)
    return Run(derived_signals(m, raw, t), weights, carry.diverged, carry.t_div, final)


def _run_metrics(m: Model):
    """The same loop as :func:`_run`, but it keeps no time series: the metrics of
    :mod:`anic.metrics` are accumulated inside the loop (``metrics.online_*``), so the memory
    of a batch does not grow with the duration (the references, too, are evaluated inside the
    loop, not for all samples before it). Returns a dict of scalar metrics."""
    carry0 = _carry0(m)
    n = m.q0.shape[0]

    def body(carry, _):
        loop, acc = carry
        x2, keep, t_div, rec, valid = _advance(m, loop.k, loop.state, loop.diverged, loop.t_div, None)
        acc = met.online_update(acc, rec, loop.k * m.dt, valid, m.actuator.voltage_limit if m.actuator.limit_voltage else 0.0)
        return (LoopCarry(loop.k + 1, x2, keep, t_div), acc), None

    (loop, acc), _ = jax.lax.scan(body, (carry0, met.online_init(n)), None, length=m.n_steps)
    out = met.online_finalize(acc, m.dt, m.reference.X0.shape[0])  # the task's d (not n: d < n on a redundant arm)
    out["diverged"], out["diverged_at_s"] = loop.diverged, loop.t_div
    return out


_run_jit = jax.jit(_run)
_run_batch_jit = jax.jit(jax.vmap(_run))
_run_metrics_batch_jit = jax.jit(jax.vmap(_run_metrics))
_COMPILED: dict[Any, Any] = {}
on_release(_COMPILED.clear)  # dropped with JAX's caches near the memory-map limit (anic._setup)


def compiled(m: Model):
    """``(fn, fresh)``: :func:`simulate`'s program compiled for ``m``'s structure and leaf shapes
    (cached: models that differ only in their numbers share it), and whether it was compiled now."""
    configure()
    leaves, tree = jax.tree_util.tree_flatten(m)
    key = (tree, tuple((np.shape(x), np.dtype(x.dtype).str) for x in leaves))
    if key not in _COMPILED:
        _COMPILED[key] = _run_jit.lower(m).compile()
        return _COMPILED[key], True
    return _COMPILED[key], False


def simulate(m: Model) -> Run:
    """Run one closed loop. Returns a :class:`Run`, ``(signals, weights, diverged, diverged_at_s, final)``,
    of JAX arrays (see :func:`signal_table` for names and units). Calls :func:`anic.configure`."""
    configure()
    return _run_jit(m)


def simulate_batch(models: Model) -> Run:
    """Run a batch of models stacked along a leading axis (same static structure, :func:`stack`) under
    vmap: a :class:`Run` whose arrays have the batch axis first."""
    configure()
    return _run_batch_jit(models)


def simulate_metrics_batch(models: Model):
    """Metrics only (no time series) of a batch of stacked models, computed inside the loop:
    a dict of arrays of shape (B,). Memory stays O(B), whatever the duration."""
    configure()
    return _run_metrics_batch_jit(models)


def stack(models: list[Model]) -> Model:
    """Stack models of identical structure along a new leading axis for :func:`simulate_batch` and
    :func:`simulate_metrics_batch`. Done in NumPy (host arrays, as :mod:`anic.scenario.build` makes the
    leaves): the same leaves, dtypes and structure as stacking device arrays leaf by leaf, 20x faster,
    which a Monte Carlo study pays per chunk."""
    return jax.tree_util.tree_map(lambda *xs: np.stack([np.asarray(x) for x in xs]), *models)
