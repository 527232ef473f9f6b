"""The contact laws reproduce the releases they came from: every preset's 50 s metrics and signals under
``controller.force_law = "robust"`` and ``"stiffness"`` against those the flags of 0.9.0 selected
(``tests/golden/contact_laws.json``, recorded from 0.9.0 itself, where the law was woven through one
function and chosen by ``fixes.robust_force_loop`` / ``fixes.force_mode_rule``).

Bit for bit (every recorded signal's SHA-256, every metric ``==``) where JAX is the version that
recorded them; with another JAX, whose compiler may fuse and round differently, the metrics to
1e-6 relative. A refactor of the controller's room that moves a single rounding fails here."""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import jax
import jaxlib
import numpy as np
import pytest

from conftest import cached_run

GOLDEN = json.loads((Path(__file__).parent / "golden" / "contact_laws.json").read_text())
SAME_JAX = (GOLDEN["jax"], GOLDEN["jaxlib"]) == (jax.__version__, jaxlib.__version__)
#: what 0.13 added (D31's position integral, D16's leakage 1, D29's withdraw lead, the health rule's force and
#: position bounds) switched off: the laws and the verdict as 0.9.0 had them
BEFORE_013 = {
    "controller.position_integral": 0.0,
    "controller.delta_W1": 0.01,
    "controller.delta_W2": 0.01,
    "simulation.force_err_fraction": 1.0,
    "simulation.position_err_max": 0.0,
}
LAWS = {"robust": {**BEFORE_013, "controller.withdraw_lead": 0.0}, "stiffness": {**BEFORE_013, "controller.force_law": "stiffness"}}


def digest(a) -> str:
    return hashlib.sha256(np.ascontiguousarray(np.asarray(a, dtype=np.float64)).tobytes()).hexdigest()[:16]


@pytest.mark.slow
@pytest.mark.parametrize("key", list(GOLDEN["runs"]))
def test_a_law_reproduces_the_release_it_came_from(key):
    preset, law = key.split("/")
    want = GOLDEN["runs"][key]
    res = cached_run(preset, LAWS[law])
    for name, value in want["metrics"].items():
        got = res.metrics[name]
        if isinstance(value, float) and math.isfinite(value) and not SAME_JAX:
            assert got == pytest.approx(value, rel=1e-6, abs=1e-12), name
        else:
            assert got == value, name
    if SAME_JAX:
        changed = [name for name, h in want["signals"].items() if digest(res.signals[name]) != h]
        assert not changed, f"signals that moved: {changed}"
        assert set(res.signals) == set(want["signals"])


def test_the_golden_set_covers_both_laws_on_every_listed_preset():
    runs = GOLDEN["runs"]
    presets = {k.split("/")[0] for k in runs}
    assert presets >= {"case1", "case2", "case3", "case1_realistic", "case1_payload", "puma3", "planar3"}
    assert all(f"{p}/{law}" in runs for p in presets for law in LAWS)
