"""Learning that stays bounded (issue 29, point 4; D16): over 500 s the force error in contact and the
voltage chatter of the last 100 s are at most 1.5x those of 10-110 s on case1 and puma3, the controller
networks' weights stay bounded (leakage δ_W = 1: ‖Ŵ‖ ≤ √N sup‖ẑ‖ / δ_W), and puma3's RMS voltage step of
every joint over the last 100 s is at most 0.5 V (0.12, δ_W = 0.01: 1.45 V, the controller networks'
drift)."""

from __future__ import annotations

import numpy as np
import pytest

import anic

LONG = {"simulation.duration": 500.0}


def _window(r, a, b):
    s = r.signals
    t = np.asarray(s["t"])
    w = (t >= a) & (t < b)
    c = w & (np.asarray(s["contact"])[:, 0] > 0.5)
    e = np.asarray(s["F_d"])[c, 0] - np.asarray(s["F_e"])[c, 0]
    du = np.diff(np.asarray(s["u"]), axis=0, prepend=np.asarray(s["u"])[:1])[w]
    return float(np.sqrt(np.mean(e**2))), float(np.sqrt(np.mean(np.sum(du**2, axis=1)))), np.sqrt(np.mean(du**2, axis=0))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["case1", "puma3"])
def test_500_s_of_learning_stay_bounded(name):
    r = anic.run(name, LONG)
    assert not r.metrics["not_regulating"], r.metrics["regulation_problems"]
    f_early, chat_early, _ = _window(r, 10.0, 110.0)
    f_late, chat_late, per_joint = _window(r, 400.0, 500.0)
    assert f_late <= 1.5 * f_early and chat_late <= 1.5 * chat_early, (f_early, f_late, chat_early, chat_late)
    for key in ("W1", "W2"):  # the controller networks: no drift over the second half
        W = np.asarray(r.weights[key])
        norms = np.linalg.norm(W.reshape(len(W), -1), axis=1)
        half = len(norms) // 2
        assert norms[-1] <= 1.2 * norms[half:].max() + 1e-9 and norms.max() < 10.0, (key, norms[half], norms[-1])
    if name == "puma3":
        assert np.all(per_joint <= 0.5), per_joint
