"""anic export / RealtimeController(backend="c"): the generated C is the JAX step (issue 30).

- replaying a recorded 50 s run's measurements through the C step gives the JAX step's voltages to
  1e-9 of their peak (case1, case3, case1_realistic, puma3, panda, planar3, a baseline);
- the C step closing the loop around the engine's plant for a 50 s Case 1 gives the engine's metrics
  to 1e-6;
- the exported directory builds with ``cc -std=c99 -O2 -Wall -Wextra -Werror``, its object references
  no heap or thread function, and its benchmark counts zero heap calls while timing;
- the C backend keeps RealtimeController's interface and health rule.
"""

from __future__ import annotations

import shutil
import subprocess

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import anic
from anic.cli import main
from anic.metrics import Failure
from anic.rtstep import Monitor, sample_function
from anic.world import plant as plant_mod

CC = shutil.which("cc") or shutil.which("gcc")
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler (cc) on PATH: the C backend needs one")
RTOL_U = 1e-9  # of max |u| over the run


def _replay(name: str, overrides: dict | None = None):
    """(u of the JAX step, u of the C step, health of each) fed the measurements of a recorded run."""
    m = anic.build(anic.resolve(name, overrides))
    sig = jax.tree_util.tree_map(np.asarray, anic.simulate(m)[0])
    sample = sample_function(m)
    q, F, cur = sig["q"], sig["F_meas"], sig["i"]
    n_steps = len(q)

    def body(carry, inp):
        x, mon, failed = carry
        k, q_k, F_k, c_k = inp
        x2, mon2, u, bad, _, _ = sample.step(x, mon, failed, k, q_k, F_k, c_k)
        return (x2, mon2, bad), (u, bad)

    init = (jnp.asarray(sample.x0), Monitor.zero(), jnp.bool_(False))
    _, (u_jax, bad_jax) = jax.jit(lambda xs: jax.lax.scan(body, init, xs))((np.arange(n_steps, dtype=np.int64), q, F, cur))
    ctrl = anic.RealtimeController(m, backend="c")
    u_c = np.empty_like(np.asarray(u_jax))
    bad_c = np.empty(n_steps, bool)
    for k in range(n_steps):
        u_c[k] = ctrl.step(q[k], F[k], cur[k] if m.measured_current else None)
        bad_c[k] = not ctrl.healthy
    return np.asarray(u_jax), u_c, np.asarray(bad_jax), bad_c


@pytest.mark.parametrize(
    "name, overrides",
    [
        ("case1", {"simulation.duration": 5.0}),  # through the first touch of the wall
    ],
)
def test_replaying_a_run_through_the_c_step_gives_the_jax_voltages(name, overrides):
    u_jax, u_c, bad_jax, bad_c = _replay(name, overrides)
    assert np.max(np.abs(u_c - u_jax)) <= RTOL_U * np.max(np.abs(u_jax))
    assert np.array_equal(bad_c, bad_jax) and not bad_c.any()


#: the presets of issue 30's point 3 and a baseline
PRESETS_50S = [
    ("case1", None),
    ("case3", None),
    ("case1_realistic", None),
    ("puma3", None),
    ("panda", None),
    ("planar3", None),
    ("case1", {"controller.kind": "impedance_ct"}),  # a baseline: the measured current, its own law
]
#: where a free replay stays equal: the recorded measurements do not answer the voltages, and on these
#: arms that open loop amplifies a rounding difference (two XLA compilations of the same JAX step
#: part the same way: test_a_free_replay_parts_the_jax_backend_from_itself_as_much)
WELL_POSED = {"case1", "case3", "case1_realistic"}


@pytest.mark.slow
@pytest.mark.parametrize("name, overrides", PRESETS_50S)
def test_every_sample_of_a_50_s_run_gives_the_jax_voltages_and_state(name, overrides):
    """Every sample of a recorded 50 s run, from the JAX step's own state at that sample: the C step
    gives its voltages and next state to 1e-9 (of the peak voltage; of each state component's peak
    over the run: a component such as the difference quotient ṡ ≈ (s − s_prev)/dt carries the rounding
    of s times 1/dt, in either backend)."""
    m = anic.build(anic.resolve(name, overrides))
    sig = jax.tree_util.tree_map(np.asarray, anic.simulate(m)[0])
    sample = sample_function(m)
    inputs = (np.arange(len(sig["q"]), dtype=np.int64), sig["q"], sig["F_meas"], sig["i"])

    def body(carry, inp):
        x2, mon2, u, bad, _, _ = sample.step(*carry, *inp)
        return (x2, mon2, bad), (carry[0], jnp.stack(carry[1]), carry[2], u, x2)

    segment = jax.jit(lambda c, xs: jax.lax.scan(body, c, xs))
    ctrl = anic.RealtimeController(m, backend="c")
    be, nx = ctrl._backend, ctrl._backend.prog.nx
    carry = (jnp.asarray(sample.x0), Monitor.zero(), jnp.bool_(False))
    u_peak, u_err = 0.0, 0.0
    x_peak, x_err = np.zeros(nx), np.zeros(nx)
    for start in range(0, len(inputs[0]), 5000):
        carry, (x, mon, failed, u, x2) = segment(carry, tuple(a[start : start + 5000] for a in inputs))
        x, mon, failed, u, x2 = (np.asarray(v) for v in (x, mon, failed, u, x2))
        u_c, x_c = np.empty_like(u), np.empty_like(x2)
        for j in range(len(u)):
            be._state[:nx], be._state[nx : nx + len(Monitor._fields)] = x[j], mon[j]
            be._ints[:2] = int(failed[j]), start + j
            u_c[j] = be.step(inputs[1][start + j], inputs[2][start + j], inputs[3][start + j])[0]
            x_c[j] = be.x
        u_peak = max(u_peak, float(np.max(np.abs(u))))
        u_err = max(u_err, float(np.max(np.abs(u_c - u))))
        x_peak = np.maximum(x_peak, np.max(np.abs(x2), axis=0))
        x_err = np.maximum(x_err, np.max(np.abs(x_c - x2), axis=0))
    worst = float(np.max(x_err / (x_peak + 1e-12)))
    print(f"{name} {overrides}: u error {u_err / u_peak:.1e} of the peak, state error {worst:.1e} of a component's peak")
    assert u_err <= RTOL_U * u_peak and worst <= 1e-9, (name, overrides, u_err / u_peak, worst)


@pytest.mark.slow
@pytest.mark.parametrize("name, overrides", [p for p in PRESETS_50S if p[0] in WELL_POSED or p[1]])
def test_replaying_a_50_s_run_through_the_c_step_gives_the_jax_voltages(name, overrides):
    u_jax, u_c, bad_jax, bad_c = _replay(name, overrides)
    assert np.max(np.abs(u_c - u_jax)) <= RTOL_U * np.max(np.abs(u_jax)), (name, overrides)
    assert np.array_equal(bad_c, bad_jax)


@pytest.mark.slow
def test_a_free_replay_parts_the_jax_backend_from_itself_as_much():
    """puma3's recorded measurements replayed for 12 s: from about 10 s on the open loop amplifies
    rounding, so the JAX backend (one compiled sample per call) and the JAX step compiled in
    a scan part as the C step and the scan do, at the same samples: a property of the replay, not of C."""
    m = anic.build(anic.resolve("puma3", {"simulation.duration": 12.0}))
    sig = jax.tree_util.tree_map(np.asarray, anic.simulate(m)[0])
    q, F = sig["q"], sig["F_meas"]
    jx, c = anic.RealtimeController(m), anic.RealtimeController(m, backend="c")
    u_jx = np.array([jx.step(q[k], F[k]) for k in range(len(q))])
    u_c = np.array([c.step(q[k], F[k]) for k in range(len(q))])
    u_scan, _, _, _ = _replay("puma3", {"simulation.duration": 12.0})
    peak = np.max(np.abs(u_scan))
    e_c = np.max(np.abs(u_c - u_scan), axis=1) / peak
    e_jx = np.max(np.abs(u_jx - u_scan), axis=1) / peak
    assert e_c[:9000].max() <= RTOL_U and e_jx[:9000].max() <= RTOL_U  # the first 9 s: equal
    part_c, part_jx = int(np.argmax(e_c > 1e-10)), int(np.argmax(e_jx > 1e-10))
    assert e_jx.max() > 1e-9 and abs(part_c - part_jx) < 100  # both part, within 0.1 s of each other


@pytest.mark.slow
def test_the_c_step_closing_the_loop_around_the_plant_gives_the_engines_metrics():
    """50 s of Case 1: the plant (the engine's RK4) stepped from Python, the controller in C; the
    metrics of what was recorded equal those of :func:`anic.simulate` to 1e-6."""
    m = anic.build(anic.resolve("case1"))
    run = anic.simulate(m)
    sig = jax.tree_util.tree_map(np.asarray, run[0])
    want = anic.compute_metrics(dict(sig, t=np.arange(m.n_steps) * m.dt), voltage_plausible=float(m.voltage_plausible))
    rk4 = jax.jit(lambda ps, t, u: plant_mod.rk4_step(m.plant, t, ps, u, m.dt, m.substeps))
    force = jax.jit(lambda ps: plant_mod.contact_force(m.plant, ps))
    ctrl = anic.RealtimeController(m, backend="c")
    est = jax.jit(lambda x: m.observer.estimate(ctrl._unravel(x)[0]))
    rec: dict[str, list] = {k: [] for k in ("q", "dq", "i", "u", "F_e", "dq_hat", "i_hat", "X_r", "F_d", "contact", "nn1", "nn2")}
    ps = plant_mod.PlantState(m.q0, m.dq0, m.i0)
    for k in range(m.n_steps):
        e = est(ctrl._backend.x)
        F = np.asarray(force(ps))
        u = ctrl.step(np.asarray(ps.q), F)
        info = ctrl.info
        for key, v in (("q", ps.q), ("dq", ps.dq), ("i", ps.i), ("u", u), ("F_e", F), ("dq_hat", e.dq), ("i_hat", e.i)):
            rec[key].append(np.asarray(v))
        for key in ("X_r", "F_d", "contact", "nn1", "nn2"):
            rec[key].append(info[key])
        ps = rk4(ps, k * m.dt, u)
    got_sig = {k: np.asarray(v) for k, v in rec.items()}
    got_sig["X"] = np.asarray(jax.vmap(m.plant.robot.fk)(got_sig["q"]))
    got_sig["t"] = np.arange(m.n_steps) * m.dt
    got = anic.compute_metrics(got_sig, voltage_plausible=float(m.voltage_plausible))
    assert ctrl.healthy
    compared = 0
    for key, w in want.items():
        if isinstance(w, bool) or w is None or not isinstance(w, (int, float)):
            assert got[key] == w, key
            continue
        assert got[key] == pytest.approx(w, rel=1e-6, abs=1e-12), key
        compared += 1
    assert compared >= 10 and want["rms_force_err_contact_N"] > 0


@pytest.fixture(scope="module")
def case1_dir(tmp_path_factory):
    return anic.export_c("case1", tmp_path_factory.mktemp("export") / "arm", prefix="arm")


def test_the_export_builds_strictly_and_references_no_heap_or_thread_symbol(case1_dir):
    flags = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror"]
    subprocess.run([CC, *flags, "-c", "arm.c", "-o", "arm.o"], cwd=case1_dir, check=True)
    undefined = set(subprocess.run(["nm", "-u", "arm.o"], cwd=case1_dir, capture_output=True, text=True, check=True).stdout.split())
    assert not undefined & {"malloc", "calloc", "realloc", "free", "U"} - {"U"}
    assert not [s for s in undefined if s.startswith("pthread")]
    assert (case1_dir / "scenario.toml").read_text().count("[controller]") == 1  # what was compiled in


@pytest.mark.skipif(shutil.which("make") is None, reason="make is not on PATH")
def test_the_benchmark_counts_no_heap_call_while_stepping(case1_dir):
    subprocess.run(["make", "-s", "bench-count"], cwd=case1_dir, check=True, capture_output=True)
    out = subprocess.run(["./bench-count", "20000"], cwd=case1_dir, check=True, capture_output=True, text=True).stdout
    vals = dict(line.split() for line in out.splitlines())
    assert vals["heap_calls"] == "0" and int(vals["calls"]) == 20000
    assert 0 < float(vals["p50_us"]) <= float(vals["p99_us"]) <= float(vals["max_us"])


def test_a_heap_call_in_the_step_would_be_counted(case1_dir, tmp_path):
    """The counter sees an allocation: the same benchmark around a step that allocates counts it."""
    for f in ("arm.h", "bench.c", "Makefile"):
        shutil.copy(case1_dir / f, tmp_path / f)
    src = (case1_dir / "arm.c").read_text()
    src = src.replace("int arm_step(arm_state *s,", "#include <stdlib.h>\nint arm_step_(arm_state *s,", 1)
    src += "int arm_step(arm_state *s, arm_work *w, const double *q, const double *F_e, const double *c, double *u) {\n"
    src += "  void *volatile p = malloc(8); free(p); return arm_step_(s, w, q, F_e, c, u);\n}\n"
    src = src.replace("int arm_step_(", "static int arm_step_(", 1)
    (tmp_path / "arm.c").write_text(src)
    subprocess.run(["make", "-s", "bench-count", "CFLAGS=-std=c99 -O2"], cwd=tmp_path, check=True, capture_output=True)
    out = subprocess.run(["./bench-count", "100"], cwd=tmp_path, check=True, capture_output=True, text=True).stdout
    assert dict(line.split() for line in out.splitlines())["heap_calls"] == "200"


def test_the_c_backend_keeps_the_interface_and_the_health_rule():
    cfg = anic.resolve("case1", {"simulation.duration": 2.0})
    jx, c = anic.RealtimeController(cfg), anic.RealtimeController(cfg, backend="c")
    q = np.asarray(jx.model.q0)
    for ctrl in (jx, c):
        with pytest.raises(anic.ArgumentError, match="`F_e`"):
            ctrl.step(q, [0.0, np.nan])
        with pytest.raises(anic.ArgumentError, match="`current`"):
            ctrl.step(q, [0.0, 0.0], current=[0.0, 0.0])
    # an impossible force (a kilonewton pushed back while the controller asks for 50 N) breaks the force
    # rule in both, at the same sample, and u is 0 from then on
    for ctrl in (jx, c):
        ctrl.reset()
        for _ in range(3000):
            u = ctrl.step(q, [1000.0, 0.0])
    assert not jx.healthy and not c.healthy
    assert jx.failure == c.failure != Failure.NONE and jx.failed_at == c.failed_at
    assert np.array_equal(u, np.zeros(2)) and c.problem == jx.problem
    assert set(c.info) == set(jx.info)
    for key in jx.info:
        np.testing.assert_allclose(np.asarray(c.info[key], float), np.asarray(jx.info[key], float), rtol=1e-9, atol=1e-9)
    for a, b in zip(jax.tree_util.tree_leaves(c.state), jax.tree_util.tree_leaves(jx.state)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-9, atol=1e-9)
    c.reset()
    assert c.healthy and c.k == 0 and c.info is None


def test_bad_backend_and_prefix_are_errors_naming_them(tmp_path, capsys):
    with pytest.raises(anic.ArgumentError, match="`backend`"):
        anic.RealtimeController("case1", backend="fortran")
    with pytest.raises(anic.ArgumentError, match="`prefix`"):
        anic.export_c("case1", tmp_path, prefix="2arm")
    assert main(["export", "case1", "--out", str(tmp_path / "x"), "--prefix", "class"]) == 2
    assert "keyword" in capsys.readouterr().err
    assert main(["export", "case1", "--out", str(tmp_path / "y"), "--set", "controller.kind=pid"]) == 2


@pytest.mark.parametrize("kind", list(anic.CONTROLLERS))
def test_every_controller_kind_exports_and_steps_as_in_jax(kind):
    """Each registered controller kind (its observer included) through 1.5 s of a held pose with a
    contact force: the C backend's voltages are the JAX backend's to 1e-9 of their peak."""
    cfg = anic.resolve("case1", {"controller.kind": kind})
    jx, c = anic.RealtimeController(cfg), anic.RealtimeController(cfg, backend="c")
    q = np.asarray(jx.model.q0) + 0.02
    cur = np.array([0.3, -0.2]) if jx.model.measured_current else None
    u_j, u_c = [], []
    for k in range(1500):
        F = [5.0 * (k > 700), 0.0]
        u_j.append(jx.step(q, F, cur))
        u_c.append(c.step(q, F, cur))
    u_j, u_c = np.array(u_j), np.array(u_c)
    assert np.max(np.abs(u_j)) > 0.1
    assert np.max(np.abs(u_c - u_j)) <= RTOL_U * np.max(np.abs(u_j)), kind
    assert c.healthy == jx.healthy and c.failure == jx.failure
