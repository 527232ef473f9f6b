"""The definitions behind ``metrics.json`` (all SI units).

Windows (documented in docs/metrics.md):

- *free space*: samples with the controller in free mode on every axis and t >= 2 s;
- *contact*: samples in contact mode at least 0.5 s after the latest contact entry;
- observer and actuator metrics: t >= 1 s.

RMS of a vector error is $\\sqrt{\\mathrm{mean}_k \\|e_k\\|^2}$. Samples after a divergence
are NaN and are left out; a metric whose window is empty is ``None``.
"""

from __future__ import annotations

import numpy as np

FREE_AFTER_S = 2.0
CONTACT_SETTLE_S = 0.5
OBSERVER_AFTER_S = 1.0

#: metric name -> (unit, description)
METRICS: dict[str, tuple[str, str]] = {
    "rms_pos_err_free_m": ("m", "RMS of |X_r - X| over free-space samples, t >= 2 s"),
    "rms_pos_err_x_free_m": ("m", "RMS of x_r - x over free-space samples, t >= 2 s"),
    "rms_pos_err_y_free_m": ("m", "RMS of y_r - y over free-space samples, t >= 2 s"),
    "rms_force_err_contact_N": ("N", "RMS of F_d - F_e along x, contact samples >= 0.5 s after entry"),
    "max_abs_force_err_contact_N": ("N", "max |F_d - F_e| along x, same window"),
    "rms_y_err_contact_m": ("m", "RMS of y_r - y, same window"),
    "peak_contact_force_N": ("N", "largest measured contact force"),
    "contact_time_s": ("s", "time spent in contact mode"),
    "contact_entries": ("-", "number of contact entries"),
    "rms_vel_obs_err_rad_s": ("rad/s", "RMS of |q̇ - x̂2|, t >= 1 s"),
    "rms_current_obs_err_A": ("A", "RMS of |I - x̂3|, t >= 1 s"),
    "max_abs_voltage_V": ("V", "max |u_i|, t >= 1 s"),
    "max_abs_current_A": ("A", "max |I_i|, t >= 1 s"),
    "rms_voltage_step_V": ("V", "RMS of |u_k - u_(k-1)| sample to sample, t >= 1 s (chatter)"),
    "saturated_fraction": ("-", "fraction of samples, t >= 1 s, with some |u_i| at the voltage limit (0 without a limit)"),
    "max_abs_nn1_N": ("N", "max |Ŵ1^T φ1| (how much controller network 1 contributes)"),
    "max_abs_nn2_V": ("V", "max |Ŵ2^T φ2| (how much controller network 2 contributes)"),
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


def contact_windows(t, contact_x, settle=CONTACT_SETTLE_S):
    """Mask of contact samples at least ``settle`` s after the latest entry, and the entry times."""
    c = contact_x > 0.5
    entries = np.flatnonzero(c & ~np.concatenate([[False], c[:-1]]))
    t_entry = np.full_like(t, np.inf)
    idx = np.searchsorted(entries, np.arange(len(t)), side="right") - 1
    has = idx >= 0
    t_entry[has] = t[entries[idx[has]]]
    return c & (t - t_entry >= settle), t[entries]


def compute(sig: dict, diverged: bool = False, diverged_at_s: float | None = None, voltage_limit: float = 0.0) -> dict:
    """Metrics of one run from its recorded signals (numpy arrays, see engine.SIGNALS).

    ``voltage_limit`` [V] (``actuator.voltage_limit``; 0 = none) defines ``saturated_fraction``."""
    t = np.asarray(sig["t"])
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    valid = np.isfinite(np.asarray(sig["q"])).all(axis=1)
    contact = np.nan_to_num(np.asarray(sig["contact"]))
    free = (contact < 0.5).all(axis=1) & (t >= FREE_AFTER_S) & valid
    in_c, entries = contact_windows(t, contact[:, 0])
    in_c &= valid
    late = (t >= OBSERVER_AFTER_S) & valid
    E = sig["X_r"] - sig["X"]
    F_err = sig["F_d"][:, 0] - sig["F_e"][:, 0]
    out = {
        "rms_pos_err_free_m": _rms_norm(E, free),
        "rms_pos_err_x_free_m": _rms_norm(E[:, 0], free),
        "rms_pos_err_y_free_m": _rms_norm(E[:, 1], free),
        "rms_force_err_contact_N": _rms_norm(F_err, in_c),
        "max_abs_force_err_contact_N": _max_abs(F_err, in_c),
        "rms_y_err_contact_m": _rms_norm(E[:, 1], in_c),
        "peak_contact_force_N": _max_abs(sig["F_e"][:, 0], valid),
        "contact_time_s": float(np.sum((contact[:, 0] > 0.5) & valid) * dt),
        "contact_entries": int(len(entries)),
        "rms_vel_obs_err_rad_s": _rms_norm(sig["dq"] - sig["dq_hat"], late),
        "rms_current_obs_err_A": _rms_norm(sig["i"] - sig["i_hat"], late),
        "max_abs_voltage_V": _max_abs(sig["u"], late),
        "max_abs_current_A": _max_abs(sig["i"], late),
        "rms_voltage_step_V": _rms_norm(np.diff(sig["u"], axis=0, prepend=sig["u"][:1]), late),
        "saturated_fraction": float(np.mean(np.any(np.abs(sig["u"][late]) >= voltage_limit * (1 - 1e-9), axis=1))) if voltage_limit > 0 and late.any() else 0.0,
        "max_abs_nn1_N": _max_abs(sig["nn1"], valid),
        "max_abs_nn2_V": _max_abs(sig["nn2"], valid),
        "diverged": bool(diverged),
        "diverged_at_s": None if not diverged or diverged_at_s is None or not np.isfinite(diverged_at_s) else float(diverged_at_s),
    }
    return out
