"""The definitions behind ``metrics.json`` (all SI units).

Windows (documented in docs/metrics.md):

- *free space*: samples with the controller in free mode on every axis and t >= 2 s;
- *contact*: samples in contact mode at least 0.5 s after the latest contact entry;
- observer and actuator metrics: t >= 1 s.

RMS of a vector error is $\\sqrt{\\mathrm{mean}_k \\|e_k\\|^2}$. Samples after a divergence
are NaN and are left out; a metric whose window is empty is ``None``.

The health rule (:class:`Failure`, :func:`bounded`, :func:`voltage_implausible`, :func:`force_lost`,
:func:`position_lost`) is owned here, once, for the three that judge a run: the loop's divergence (``engine._healthy``),
:func:`regulation_problems` (``not_regulating``) and :class:`anic.RealtimeController`.
"""

from __future__ import annotations

from enum import IntEnum

import jax
import jax.numpy as jnp
import numpy as np

FREE_AFTER_S = 2.0
CONTACT_SETTLE_S = 0.5
OBSERVER_AFTER_S = 1.0
#: the force rule's default (``simulation.force_err_fraction``): a force error RMS in contact above this share of
#: the desired force's mean magnitude does not regulate [-]
FORCE_ERR_FRACTION = 0.2
#: the position rule's default (``simulation.position_err_max``): a free-space position error RMS above it does
#: not regulate [m]
POSITION_ERR_MAX_M = 0.05
#: the real-time rules' windows (anic.rtstep.Monitor): the longest memory of the running means of the force
#: error² in contact and of |X_r - X|² in free space [s], and how long each mean is accumulated before it is judged [s]
FORCE_WINDOW_S = 2.0
POSITION_WINDOW_S = 2.0
FORCE_JUDGED_AFTER_S = 0.5
POSITION_JUDGED_AFTER_S = 1.0

#: names of anic 0.5 -> the names of the wall's frame they became (0.6; messages point from the old to the new)
RENAMED = {
    "rms_pos_err_x_free_m": "rms_pos_err_n_free_m",
    "rms_pos_err_y_free_m": "rms_pos_err_t1_free_m",
    "rms_y_err_contact_m": "rms_pos_err_t_contact_m",
}

#: metric name -> (unit, description)
METRICS: dict[str, tuple[str, str]] = {
    "rms_pos_err_free_m": ("m", "RMS of |X_r - X| over free-space samples, t >= 2 s (the position part of a pose task)"),
    "rms_orient_err_free_rad": (
        "rad",
        "pose task only: RMS of |φ_r - φ| (rotation vectors from the initial orientation; the orientation error to second order), same window",
    ),
    "rms_pos_err_n_free_m": ("m", "RMS of the position error along the wall's normal n (the paper's x), free-space samples, t >= 2 s"),
    "rms_pos_err_t1_free_m": ("m", "the same along the first tangential axis t1 of the wall's frame (the paper's y)"),
    "rms_pos_err_t2_free_m": ("m", "the same along the second tangential axis t2 (a spatial task; null for a planar one)"),
    "rms_force_err_contact_N": ("N", "RMS of F_d - F_e along the wall normal (x in Sec. 5), contact samples >= 0.5 s after entry"),
    "max_abs_force_err_contact_N": ("N", "max |F_d - F_e| along the wall normal, same window"),
    "rms_pos_err_t_contact_m": (
        "m",
        "RMS of the position error along the wall (every tangential position axis: t1, t2; y_r - y for the paper's arm), contact window",
    ),
    "peak_contact_force_N": ("N", "largest measured contact force"),
    "contact_time_s": ("s", "time spent in contact mode"),
    "contact_entries": ("-", "number of contact entries"),
    "rms_vel_obs_err_rad_s": ("rad/s", "RMS of |q̇ - x̂2|, t >= 1 s"),
    "rms_current_obs_err_A": ("A", "RMS of |I - x̂3|, t >= 1 s"),
    "max_abs_voltage_V": ("V", "max |u_i|, t >= 1 s"),
    "max_abs_current_A": ("A", "max |I_i|, t >= 1 s"),
    "rms_voltage_step_V": ("V", "RMS of |u_k - u_(k-1)| sample to sample, t >= 1 s (chatter)"),
    "saturated_fraction": ("-", "fraction of samples, t >= 1 s, with some |u_i| at the voltage limit (0 without a limit)"),
    "max_abs_nn1_N": ("N", "max |Ŵ1^T φ1| (how much controller network 1 contributes; null for a controller without it)"),
    "max_abs_nn2_V": ("V", "max |Ŵ2^T φ2| (how much controller network 2 contributes; null for a controller without it)"),
    "mean_abs_F_d_contact_N": ("N", "mean |F_d| along the wall normal over the contact window (what the force error is compared with)"),
    "not_regulating": (
        "-",
        "true if the run diverged, its force error RMS in contact exceeds simulation.force_err_fraction (0.2) of the desired force (mean |F_d|), its free-space position error RMS exceeds simulation.position_err_max (0.05 m), or, without an actuator limit, |u| exceeded simulation.voltage_plausible after 1 s (regulation_problems says which)",
    ),
    "regulation_problems": ("-", "why the run does not regulate: a list of one-line reasons (empty when it does)"),
    "diverged": ("-", "true if the run left the finite/bounded region"),
    "diverged_at_s": ("s", "time of divergence, or null"),
}


def _rms_norm(e, mask):
    e = e[mask]
    if e.ndim == 1:
        e = e[:, None]
    e = e[np.all(np.isfinite(e), axis=1)]
    return float(np.sqrt(np.mean(np.sum(e**2, axis=1)))) if len(e) else None


def _max_abs(x, mask):
    x = np.abs(x[mask])
    x = x[np.isfinite(x)]
    return float(x.max()) if x.size else None


def _mean_abs(x, mask):
    x = np.abs(x[mask])
    x = x[np.isfinite(x)]
    return float(x.mean()) if x.size else None


# --------------------------------------------------------------------------- the health rule


class Failure(IntEnum):
    """Why a run or a real-time loop does not regulate, one member per rule, in the order of precedence
    (the first that applies is reported)."""

    NONE = 0
    #: a state non-finite, or a physical state, an estimate or u beyond ``simulation.max_state`` (:func:`bounded`)
    DIVERGED = 1
    #: without an actuator limit, some |u| beyond ``simulation.voltage_plausible`` after the first
    #: :data:`OBSERVER_AFTER_S` (:func:`voltage_implausible`)
    VOLTAGE = 2
    #: the force error's RMS in contact, from :data:`CONTACT_SETTLE_S` after the entry, beyond
    #: ``simulation.force_err_fraction`` of the desired force's mean magnitude (:func:`force_lost`)
    FORCE_LOST = 3
    #: the position error's RMS in free space beyond ``simulation.position_err_max`` (:func:`position_lost`)
    POSITION_LOST = 4


def bounded(state, values, max_state):
    """The divergence rule: True while every leaf of ``state`` (a pytree, or the same state packed into
    one vector) is finite and every entry of ``values`` (a sequence of arrays: the physical states, the
    estimates, u) is within ±``max_state``; a NaN fails the bound too. JAX arrays in, a JAX bool out."""
    leaves = jax.tree_util.tree_leaves(state)
    if len(leaves) == 1:
        finite = jnp.all(jnp.isfinite(leaves[0]))
    else:
        finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(leaf)) for leaf in leaves]))
    return jnp.all(jnp.abs(jnp.concatenate(values)) <= max_state) & finite


def voltage_implausible(u_abs, voltage_plausible, limited):
    """The voltage rule: True where a voltage magnitude ``u_abs`` [V] exceeds ``voltage_plausible`` [V]
    on a drive without a voltage limit (``limited`` False; a limited drive cannot be judged by it, and
    ``voltage_plausible`` 0 switches the rule off). The caller applies the window (t >=
    :data:`OBSERVER_AFTER_S`). Element-wise over Python, NumPy or JAX numbers."""
    return (voltage_plausible > 0) & (not limited) & (u_abs > voltage_plausible)


def force_lost(err_rms, F_d_mean, fraction=FORCE_ERR_FRACTION):
    """The force rule: True where the force error's RMS in contact ``err_rms`` [N] exceeds ``fraction``
    (``simulation.force_err_fraction``, 0.2; 0 switches the rule off) of the mean magnitude of the
    desired force ``F_d_mean`` [N] over the same window: a force 20 % off its target is not regulated.
    Python, NumPy or JAX numbers."""
    return (fraction > 0) & (err_rms > fraction * F_d_mean)


def position_lost(err_rms, bound=POSITION_ERR_MAX_M):
    """The position rule: True where the free-space position error's RMS ``err_rms`` [m] exceeds
    ``bound`` [m] (``simulation.position_err_max``, 0.05 m; 0 switches the rule off). Python, NumPy or
    JAX numbers."""
    return (bound > 0) & (err_rms > bound)


def failure(healthy_state, voltage, force, position=False):
    """The :class:`Failure` code (a JAX integer) of one sample from its verdicts: ``healthy_state``
    (:func:`bounded`), ``voltage`` (:func:`voltage_implausible`), ``force`` (:func:`force_lost`),
    ``position`` (:func:`position_lost`), in that order of precedence."""
    return jnp.select(
        [~healthy_state, voltage, force, position],
        [int(Failure.DIVERGED), int(Failure.VOLTAGE), int(Failure.FORCE_LOST), int(Failure.POSITION_LOST)],
        int(Failure.NONE),
    )


def health_config(cfg: dict) -> dict:
    """The keyword arguments of :func:`compute` and :func:`regulation_problems` a scenario ``cfg`` sets:
    its voltage limit and the bounds of the health rule (``simulation.voltage_plausible``,
    ``simulation.force_err_fraction``, ``simulation.position_err_max``)."""
    return {
        "voltage_limit": float(cfg.get("actuator.voltage_limit", 0.0) or 0.0),
        "voltage_plausible": float(cfg.get("simulation.voltage_plausible", 0.0) or 0.0),
        "force_err_fraction": float(cfg.get("simulation.force_err_fraction", FORCE_ERR_FRACTION)),
        "position_err_max": float(cfg.get("simulation.position_err_max", POSITION_ERR_MAX_M)),
    }


def contact_windows(t, contact_x, settle=CONTACT_SETTLE_S):
    """Mask of contact samples at least ``settle`` s after the latest entry, and the entry times."""
    c = contact_x > 0.5
    entries = np.flatnonzero(c & ~np.concatenate([[False], c[:-1]]))
    t_entry = np.full_like(t, np.inf)
    idx = np.searchsorted(entries, np.arange(len(t)), side="right") - 1
    has = idx >= 0
    t_entry[has] = t[entries[idx[has]]]
    return c & (t - t_entry >= settle), t[entries]


def position_axes(d: int) -> int:
    """How many leading task coordinates are positions: 3 of a pose task's 6, else all."""
    return 3 if d == 6 else d


def task_kind(d: int) -> tuple[int, bool, bool]:
    """``(P, pose, spatial)`` of a task of ``d`` coordinates (``d`` the task's, never the joint count
    n: a redundant arm has d < n): P position axes, whether it has an orientation part (a pose task)
    and whether it has a second tangential axis t2 (three position coordinates). The one place every
    metric asks what the task is (issue 31)."""
    P = position_axes(d)
    return P, P < d, P >= 3


def task_lacks(d: int) -> frozenset[str]:
    """The metrics a task of ``d`` coordinates does not have (None in every run of it, by design)."""
    _, pose, spatial = task_kind(d)
    return frozenset(k for k, has in (("rms_orient_err_free_rad", pose), ("rms_pos_err_t2_free_m", spatial)) if not has)


def empty_window_hint(key: str) -> str:
    """Why a metric's window can be empty in a run, in words (for the studies' messages)."""
    if key.endswith("_contact_N") or key.endswith("_contact_m"):
        return (
            f"no sample in contact {CONTACT_SETTLE_S:g} s after an entry: the reference must reach the wall "
            "(environment.x_e) and stay there long enough within simulation.duration"
        )
    if "_free_" in key:
        return (
            f"no free-space sample at t >= {FREE_AFTER_S:g} s: simulation.duration must exceed {FREE_AFTER_S:g} s with the arm off the wall"
        )
    return f"no sample at t >= {OBSERVER_AFTER_S:g} s (simulation.duration), or a controller that has no such output"


def regulation_problems(
    m: dict,
    voltage_plausible: float = 0.0,
    voltage_limit: float = 0.0,
    force_err_fraction: float = FORCE_ERR_FRACTION,
    position_err_max: float = POSITION_ERR_MAX_M,
) -> list[str]:
    """Why a run with metrics ``m`` does not regulate (an empty list when it does), by the health rule:
    it diverged (the loop's :func:`bounded`); its force error RMS in contact exceeds
    ``force_err_fraction`` of the desired force (mean |F_d|; :func:`force_lost`); its free-space position
    error RMS exceeds ``position_err_max`` [m] (:func:`position_lost`); or, without an actuator limit
    (``voltage_limit`` 0), some |u| after 1 s exceeded ``voltage_plausible`` [V] (0: unchecked;
    :func:`voltage_implausible`). :func:`health_config` gives the arguments a scenario sets."""

    def num(k):
        v = m.get(k)
        return None if v is None or v != v else float(v)

    out = []
    if m.get("diverged"):
        at = num("diverged_at_s")
        out.append("it diverged" + (f" at t = {at:.3f} s" if at is not None else ""))
    f, fd = num("rms_force_err_contact_N"), num("mean_abs_F_d_contact_N")
    if f is not None and fd is not None and force_lost(f, fd, force_err_fraction):
        out.append(
            f"its force error RMS in contact, {f:.3g} N, exceeds {force_err_fraction:g} of the desired force {fd:.3g} N "
            f"(simulation.force_err_fraction)"
        )
    x = num("rms_pos_err_free_m")
    if x is not None and position_lost(x, position_err_max):
        out.append(
            f"its free-space position error RMS, {x * 1e3:.3g} mm, exceeds simulation.position_err_max = {position_err_max * 1e3:g} mm"
        )
    u = num("max_abs_voltage_V")
    if u is not None and voltage_implausible(u, voltage_plausible, voltage_limit > 0):
        out.append(f"it commanded {u:.3g} V, beyond simulation.voltage_plausible = {voltage_plausible:g} V")
    return out


def compute(
    sig: dict,
    diverged: bool = False,
    diverged_at_s: float | None = None,
    voltage_limit: float = 0.0,
    voltage_plausible: float = 0.0,
    force_err_fraction: float = FORCE_ERR_FRACTION,
    position_err_max: float = POSITION_ERR_MAX_M,
) -> dict:
    """Metrics of one run from its recorded signals (numpy arrays, see engine.SIGNALS).

    ``voltage_limit`` [V] (``actuator.voltage_limit``; 0 = none) defines ``saturated_fraction``;
    ``voltage_plausible`` [V], ``force_err_fraction`` [-] and ``position_err_max`` [m] (the scenario's
    ``simulation.*``; :func:`health_config`) are the bounds of ``not_regulating``
    (:func:`regulation_problems`)."""
    t = np.asarray(sig["t"])
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    valid = np.isfinite(np.asarray(sig["q"])).all(axis=1)
    contact = np.nan_to_num(np.asarray(sig["contact"]))
    free = (contact < 0.5).all(axis=1) & (t >= FREE_AFTER_S) & valid
    in_c, entries = contact_windows(t, contact[:, 0])
    in_c &= valid
    late = (t >= OBSERVER_AFTER_S) & valid
    E = sig["X_r"] - sig["X"]
    P, pose, spatial = task_kind(E.shape[1])
    F_err = sig["F_d"][:, 0] - sig["F_e"][:, 0]
    out = {
        "rms_pos_err_free_m": _rms_norm(E[:, :P], free),
        "rms_orient_err_free_rad": _rms_norm(E[:, P:], free) if pose else None,
        "rms_pos_err_n_free_m": _rms_norm(E[:, 0], free),
        "rms_pos_err_t1_free_m": _rms_norm(E[:, 1], free),
        "rms_pos_err_t2_free_m": _rms_norm(E[:, 2], free) if spatial else None,
        "rms_force_err_contact_N": _rms_norm(F_err, in_c),
        "max_abs_force_err_contact_N": _max_abs(F_err, in_c),
        "rms_pos_err_t_contact_m": _rms_norm(E[:, 1:P], in_c),
        "peak_contact_force_N": _max_abs(sig["F_e"][:, 0], valid),
        "contact_time_s": float(np.sum((contact[:, 0] > 0.5) & valid) * dt),
        "contact_entries": int(len(entries)),
        "rms_vel_obs_err_rad_s": _rms_norm(sig["dq"] - sig["dq_hat"], late),
        "rms_current_obs_err_A": _rms_norm(sig["i"] - sig["i_hat"], late),
        "max_abs_voltage_V": _max_abs(sig["u"], late),
        "max_abs_current_A": _max_abs(sig["i"], late),
        "rms_voltage_step_V": _rms_norm(np.diff(sig["u"], axis=0, prepend=sig["u"][:1]), late),
        "saturated_fraction": float(np.mean(np.any(np.abs(sig["u"][late]) >= voltage_limit * (1 - 1e-9), axis=1)))
        if voltage_limit > 0 and late.any()
        else 0.0,
        "max_abs_nn1_N": _max_abs(sig["nn1"], valid) if "nn1" in sig else None,
        "max_abs_nn2_V": _max_abs(sig["nn2"], valid) if "nn2" in sig else None,
        "mean_abs_F_d_contact_N": _mean_abs(sig["F_d"][:, 0], in_c),
        "diverged": bool(diverged),
        "diverged_at_s": None if not diverged or diverged_at_s is None or not np.isfinite(diverged_at_s) else float(diverged_at_s),
    }
    problems = regulation_problems(out, voltage_plausible, voltage_limit, force_err_fraction, position_err_max)
    out["not_regulating"] = bool(problems)
    out["regulation_problems"] = problems
    return out


# --- the same metrics, accumulated inside the compiled loop (Monte Carlo studies) ---------
# Each is a running sum / count / max over the same windows as :func:`compute`; a test
# (tests/test_metrics.py) checks that both give the same numbers on the same run.

ONLINE_KEYS = (
    "rms_pos_err_free_m",
    "rms_orient_err_free_rad",
    "rms_pos_err_n_free_m",
    "rms_pos_err_t1_free_m",
    "rms_pos_err_t2_free_m",
    "rms_force_err_contact_N",
    "max_abs_force_err_contact_N",
    "rms_pos_err_t_contact_m",
    "peak_contact_force_N",
    "contact_time_s",
    "contact_entries",
    "rms_vel_obs_err_rad_s",
    "rms_current_obs_err_A",
    "max_abs_voltage_V",
    "max_abs_current_A",
    "rms_voltage_step_V",
    "saturated_fraction",
    "max_abs_nn1_N",
    "max_abs_nn2_V",
    "mean_abs_F_d_contact_N",
)


def online_init(n: int) -> dict:
    z = jnp.zeros(())
    names = [
        "free_n",
        "free_e2",
        "free_o2",
        "free_n2",
        "free_t12",
        "free_t22",
        "c_n",
        "c_f2",
        "c_fmax",
        "c_t2",
        "peak_F",
        "contact_n",
        "entries",
        "valid_n",
        "late_n",
        "v2",
        "i2",
        "umax",
        "imax",
        "du2",
        "sat_n",
        "nn1",
        "nn2",
        "c_fd",
    ]
    acc = {k: z for k in names}
    acc.update(prev_contact=z, t_entry=jnp.asarray(jnp.inf), u_prev=jnp.zeros(n), first=jnp.ones(()))
    return acc


def online_update(acc: dict, rec: dict, t, valid, voltage_limit=0.0) -> dict:
    """Fold sample ``rec`` (the record of one loop step) at time t into the accumulators."""
    v = valid.astype(jnp.float64)
    c = rec["contact"][0] > 0.5
    entered = c & (acc["prev_contact"] < 0.5)
    t_entry = jnp.where(entered, t, acc["t_entry"])
    E = rec["X_r"] - rec["X"]
    P, _, spatial = task_kind(E.shape[0])
    F_err = rec["F_d"][0] - rec["F_e"][0]
    free = v * ((jnp.all(rec["contact"] < 0.5)) & (t >= FREE_AFTER_S))
    win = v * (c & (t - t_entry >= CONTACT_SETTLE_S))
    late = v * (t >= OBSERVER_AFTER_S)
    du = jnp.where(acc["first"] > 0.5, 0.0, jnp.sum((rec["u"] - acc["u_prev"]) ** 2))
    sat = jnp.where(voltage_limit > 0, jnp.any(jnp.abs(rec["u"]) >= voltage_limit * (1 - 1e-9)), False)
    mx = lambda a, x, w: jnp.where(w > 0, jnp.maximum(a, x), a)
    return dict(
        free_n=acc["free_n"] + free,
        free_e2=acc["free_e2"] + free * jnp.sum(E[:P] ** 2),
        free_o2=acc["free_o2"] + free * jnp.sum(E[P:] ** 2),
        free_n2=acc["free_n2"] + free * E[0] ** 2,
        free_t12=acc["free_t12"] + free * E[1] ** 2,
        free_t22=acc["free_t22"] + free * (E[2] ** 2 if spatial else 0.0),
        c_n=acc["c_n"] + win,
        c_f2=acc["c_f2"] + win * F_err**2,
        c_fd=acc["c_fd"] + win * jnp.abs(rec["F_d"][0]),
        c_fmax=mx(acc["c_fmax"], jnp.abs(F_err), win),
        c_t2=acc["c_t2"] + win * jnp.sum(E[1:P] ** 2),
        peak_F=mx(acc["peak_F"], rec["F_e"][0], v),
        contact_n=acc["contact_n"] + v * c,
        entries=acc["entries"] + v * entered,
        valid_n=acc["valid_n"] + v,
        late_n=acc["late_n"] + late,
        v2=acc["v2"] + late * jnp.sum((rec["dq"] - rec["dq_hat"]) ** 2),
        i2=acc["i2"] + late * jnp.sum((rec["i"] - rec["i_hat"]) ** 2),
        umax=mx(acc["umax"], jnp.max(jnp.abs(rec["u"])), late),
        imax=mx(acc["imax"], jnp.max(jnp.abs(rec["i"])), late),
        du2=acc["du2"] + late * du,
        sat_n=acc["sat_n"] + late * sat,
        # a controller without these networks (a baseline) has no such output: NaN, as compute's None
        nn1=mx(acc["nn1"], jnp.max(jnp.abs(rec["nn1"])), v) if "nn1" in rec else jnp.full((), jnp.nan),
        nn2=mx(acc["nn2"], jnp.max(jnp.abs(rec["nn2"])), v) if "nn2" in rec else jnp.full((), jnp.nan),
        prev_contact=c.astype(jnp.float64),
        t_entry=t_entry,
        u_prev=rec["u"],
        first=jnp.zeros(()),
    )


def online_finalize(acc: dict, dt, d: int = 2) -> dict:
    """Metrics from the accumulators (NaN where :func:`compute` gives None) of a task of ``d``
    coordinates (:func:`task_kind`; the task's d, not the joint count)."""
    _, pose, spatial = task_kind(d)
    rms = lambda s, n: jnp.where(n > 0, jnp.sqrt(s / jnp.maximum(n, 1)), jnp.nan)
    mx = lambda a, n: jnp.where(n > 0, a, jnp.nan)
    return {
        "rms_pos_err_free_m": rms(acc["free_e2"], acc["free_n"]),
        "rms_orient_err_free_rad": jnp.where(pose, rms(acc["free_o2"], acc["free_n"]), jnp.nan),
        "rms_pos_err_n_free_m": rms(acc["free_n2"], acc["free_n"]),
        "rms_pos_err_t1_free_m": rms(acc["free_t12"], acc["free_n"]),
        "rms_pos_err_t2_free_m": jnp.where(spatial, rms(acc["free_t22"], acc["free_n"]), jnp.nan),
        "rms_force_err_contact_N": rms(acc["c_f2"], acc["c_n"]),
        "max_abs_force_err_contact_N": mx(acc["c_fmax"], acc["c_n"]),
        "rms_pos_err_t_contact_m": rms(acc["c_t2"], acc["c_n"]),
        "peak_contact_force_N": mx(acc["peak_F"], acc["valid_n"]),
        "contact_time_s": acc["contact_n"] * dt,
        "contact_entries": acc["entries"],
        "rms_vel_obs_err_rad_s": rms(acc["v2"], acc["late_n"]),
        "rms_current_obs_err_A": rms(acc["i2"], acc["late_n"]),
        "max_abs_voltage_V": mx(acc["umax"], acc["late_n"]),
        "max_abs_current_A": mx(acc["imax"], acc["late_n"]),
        "rms_voltage_step_V": rms(acc["du2"], acc["late_n"]),
        "saturated_fraction": jnp.where(acc["late_n"] > 0, acc["sat_n"] / jnp.maximum(acc["late_n"], 1), 0.0),
        "max_abs_nn1_N": acc["nn1"],
        "max_abs_nn2_V": acc["nn2"],
        "mean_abs_F_d_contact_N": jnp.where(acc["c_n"] > 0, acc["c_fd"] / jnp.maximum(acc["c_n"], 1), jnp.nan),
    }
