"""The worked examples of docs/architecture.md, run: a new controller, a new contact model and a new
study, each one piece of code and its registration, nothing else of the package edited.

The blocks between the ``# --- example:`` markers are quoted verbatim in docs/architecture.md (a
test below checks that the page still quotes this code)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import anic
from conftest import call_cli

DOC = Path(__file__).resolve().parents[1] / "docs" / "architecture.md"
SHORT = {"simulation.duration": 6.0}

# --- example: controller
from typing import ClassVar  # noqa: E402

from anic.scenario.registry import CONTROLLERS, ControllerEntry  # noqa: E402
from anic.scenario.schema import Field  # noqa: E402
from anic.world.robots.base import task_error  # noqa: E402


@anic.pytree
class TaskPD(anic.Controller):
    """A task-space PD with gravity compensation through a proportional current loop:

        F = K_p e + K_d ė,  I_ref = K_T0⁻¹ (Jᵀ F + G0(q)),  u = R0 I_ref + K_B0 x̂2 + k_I (I_ref − x̂3)

    with e = X_r − X, ė = Ẋ_r − J x̂2 (no force control: it never enters contact mode)."""

    robot: object  # the nominal arm (the Nominal view's)
    motor: object  # the nominal motors
    K_p: float  # [N/m]
    K_d: float  # [N s/m]
    k_I: float  # [V/A]

    SIGNALS: ClassVar[dict[str, tuple[str, str]]] = {"F_task": ("N", "the task-space force K_p e + K_d ė")}

    def init(self, n):
        return jnp.zeros(())  # no state

    def step(self, state, inputs):
        r, i = self.robot, inputs
        J = r.jacobian(i.q)
        F = self.K_p * task_error(r, i.X_r, r.fk(i.q)) + self.K_d * (i.dX_r - J @ i.dq_hat)
        I_ref = (J.T @ F + r.gravity(i.q)) / self.motor.K_T
        u = self.motor.R * I_ref + self.motor.K_B * i.dq_hat + self.k_I * (I_ref - i.i_hat)
        return state, u, {"contact": jnp.zeros_like(i.F_d), "F_ref": i.F_d, "F_task": F}


TASK_PD = ControllerEntry(
    name="task_pd",
    doc="a task-space PD with gravity compensation (the worked example)",
    observer="nao",
    reads=("task_pd.",),
    fields={
        "task_pd.K_p": Field(2000.0, "N/m", "task stiffness K_p"),
        "task_pd.K_d": Field(200.0, "N s/m", "task damping K_d"),
        "task_pd.k_I": Field(10.0, "V/A", "current-loop gain k_I"),
    },
    tune=("task_pd.K_p*=[0.3, 3]", "task_pd.K_d*=[0.3, 3]"),
    make=lambda nom, keys: TaskPD(
        nom.robot, nom.motor, np.float64(keys["task_pd.K_p"]), np.float64(keys["task_pd.K_d"]), np.float64(keys["task_pd.k_I"])
    ),
)
# --- end

# --- example: environment
from anic.scenario.registry import ENVIRONMENTS, EnvironmentEntry  # noqa: E402


@anic.pytree
class CubicWall(anic.Environment):
    """A hardening one-sided spring along the normal: F_e = K_3 p³ for p = x − x_e > 0, else 0 [N];
    stored energy K_3 p⁴ / 4, no dissipation."""

    x_e: float  # [m]
    K_3: float  # [N/m³]

    def force(self, X, dX):
        p = jnp.maximum(X[0] - self.x_e, 0.0)
        return jnp.zeros_like(X).at[0].set(self.K_3 * p**3)

    def energy(self, X):
        return 0.25 * self.K_3 * jnp.maximum(X[0] - self.x_e, 0.0) ** 4

    def dissipation(self, X, dX):
        return jnp.zeros(())

    def static_penetration(self, F):
        return (F / float(self.K_3)) ** (1.0 / 3.0)

    def stiffness_at(self, F):
        return 3.0 * float(self.K_3) * self.static_penetration(F) ** 2  # dF/dp = 3 K_3 p²


CUBIC = EnvironmentEntry(
    name="cubic",
    doc="a hardening spring F = K_3 p^3 (the worked example)",
    reads=("environment.x_e", "environment.K_3"),
    fields={"environment.K_3": Field(3.2e6, "N/m^3", "cubic stiffness: 50 N at 25 mm, as the paper's 2 kN/m wall")},
    make=lambda keys: CubicWall(np.float64(keys["environment.x_e"]), np.float64(keys["environment.K_3"])),
)
# --- end

# --- example: contact law
from anic.control.contact_mode import update_mode_measured  # noqa: E402
from anic.scenario.registry import FORCE_LAWS, ForceLawEntry  # noqa: E402


@anic.pytree
class PIState:
    low_time: jax.Array  # how long the normal force has been below F_off [s]
    I_f: jax.Array  # (d,) the force integral ∫ e_f dt since the latest entry [N s]


@anic.pytree
class ForcePILaw(anic.ContactLaw):
    """Along the normal in contact, a PI on the force error where Eq. (44) has Λ E*:

        ẑ1,n = Ẋ_ref,n − ẋ̂_n + k_f (e_f + k_i ∫e_f dt),   e_f = F_ref − F_e

    entered and left on the measured force (D29's rule: no wall position used); Eq. (44) elsewhere."""

    k_f: float  # [m/(N s)]
    k_i: float  # [1/s]
    contact_force_on: float  # [N]
    contact_force_off: float  # [N]
    contact_lost_time: float  # [s]

    SIGNALS: ClassVar[dict[str, tuple[str, str]]] = {"I_f": ("N s", "the force integral ∫ e_f dt along the normal")}
    TASK_SIGNALS: ClassVar[frozenset[str]] = frozenset({"I_f"})

    def init(self, d):
        return PIState(low_time=jnp.zeros(()), I_f=jnp.zeros(d))

    def mode(self, p, s, ls, r):
        i = r.i
        on, off, lost = self.contact_force_on, self.contact_force_off, self.contact_lost_time
        contact, entered, _, low = update_mode_measured(s.contact, i.F_e, i.X_r, r.X, i.dX_r, ls.low_time, on, off, lost, i.dt)
        return ls.replace(low_time=low), r.replace(X_r=i.X_r, dX_r=i.dX_r, contact=contact, entered=entered)

    def sliding(self, p, s, ls, r):
        e_f = r.F_ref - r.i.F_e
        I_f = jnp.where(r.in_c & (r.entered < 0.5), ls.I_f + r.i.dt * e_f, 0.0)
        z1 = r.dX_ref - r.dXh + jnp.where(r.in_c, self.k_f * (e_f + self.k_i * I_f), p.Lambda_free * r.E_star)
        K_hat = jnp.full_like(e_f, p.wall.K_e)
        return ls.replace(I_f=I_f), r.replace(z1=z1, K1=p.K_c1, F_fed=r.i.F_e, z1_robust=z1, dXc=r.dXh, K_hat=K_hat)

    def update(self, p, s, ls, r):
        return ls

    def outputs(self, ls, r):
        return {"I_f": ls.I_f}


_MODE_KEYS = ("controller.contact_force_on", "controller.contact_force_off", "controller.contact_lost_time")
FORCE_PI_LAW = ForceLawEntry(
    name="pi",
    doc="a PI on the force error in Eq. (44), the mode from the measured force (the worked example)",
    reads=("pi_law.", *_MODE_KEYS),
    fields={"pi_law.k_f": Field(0.1, "m/(N s)", "admittance gain k_f"), "pi_law.k_i": Field(20.0, "1/s", "integral rate k_i")},
    make=lambda keys: ForcePILaw(*(np.float64(keys[k]) for k in ("pi_law.k_f", "pi_law.k_i", *_MODE_KEYS))),
)
# --- end

# --- example: study
import argparse  # noqa: E402

from anic import cli  # noqa: E402
from anic.studies import batch, store  # noqa: E402


def sweep(source, key, values, *, out, overrides=None, log=print):
    """One key set to each of ``values`` (no perturbation), simulated in one batched call; writes
    ``sweep.json`` (the metrics per value) into ``out`` and returns them."""
    base = anic.resolve(source, overrides)
    draws = [batch.prepare(base, [], 0, 0, overrides={key: v}) for v in values]
    batch.check_draws(draws, "swept values", log, f"choose values of {key} that the scenario accepts")
    rows = batch.simulate([d.model for d in draws], width=len(values))
    rows = [r if r is not None else batch.invalid_row(d.reason) for r, d in zip(rows, draws)]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    store.atomic_write(out / "sweep.json", json.dumps(store.no_nan({"key": key, "values": values, "rows": rows}), indent=1))
    return rows


def _sweep_args(sp: argparse.ArgumentParser) -> None:
    cli.scenario_args(sp, variant=False)
    sp.add_argument("--key", required=True, help="the scenario key to sweep")
    sp.add_argument("--values", required=True, type=lambda s: [float(x) for x in s.split(",")], help="comma-separated values")
    sp.add_argument("--out", required=True, help="output directory")


def _sweep_cmd(a: argparse.Namespace) -> int:
    overrides = dict(anic.scenario.resolve.parse_override(t) for t in a.set)
    rows = sweep(a.scenario, a.key, a.values, out=a.out, overrides=overrides, log=lambda m: cli._log(f"sweep: {m}"))
    print(json.dumps([{"value": v, "force_rms_N": r["rms_force_err_contact_N"]} for v, r in zip(a.values, rows)]))
    return 0


SWEEP = cli.Command("sweep one scenario key over a list of values (the worked example)", _sweep_args, _sweep_cmd)
# --- end


@pytest.fixture
def registered():
    """The example blocks and the subcommand registered for one test, and removed after it."""
    CONTROLLERS.register(TASK_PD)
    ENVIRONMENTS.register(CUBIC)
    FORCE_LAWS.register(FORCE_PI_LAW)
    cli.COMMANDS["sweep"] = SWEEP
    try:
        yield
    finally:
        CONTROLLERS.unregister("task_pd")
        ENVIRONMENTS.unregister("cubic")
        FORCE_LAWS.unregister("pi")
        del cli.COMMANDS["sweep"]


def test_a_new_controller_is_one_class_and_its_registration(registered):
    cfg = anic.resolve("case1", {**SHORT, "controller.kind": "task_pd", "task_pd.K_p": 1500.0})
    res = anic.run(config=cfg)
    s, m = res.signals, res.metrics
    assert not m["diverged"] and isinstance(res.model.controller, TaskPD)
    # its own output is recorded under its name, and is what its law says on the recorded signals
    F = 1500.0 * (s["X_r"] - s["X"]) + 200.0 * (s["dX_r"] - s["dX_hat"])
    np.testing.assert_allclose(s["F_task"], F, rtol=1e-9, atol=1e-9)
    assert m["max_abs_nn1_N"] is None and "W1" not in res.weights and "W_o" in res.weights  # no networks of its own; the NAO's
    # every command knows it: the schema's choices, compare's entries, tune's default space, anic config
    from anic.studies.compare import entries
    from anic.studies.tune import default_keys

    assert "task_pd" in entries() and default_keys(cfg)[0] == list(TASK_PD.tune)
    rc, out, _ = call_cli(["config", "case1", "--set", "controller.kind=task_pd"])
    assert rc == 0 and 'kind = "task_pd"' in out and "K_p = 2000.0  # [N/m] task stiffness K_p" in out
    # a misspelt name gets a did-you-mean, and the factory may read only the keys it declared
    with pytest.raises(anic.ConfigError, match="did you mean 'task_pd'"):
        anic.resolve("case1", {"controller.kind": "task_dp"})
    nosy = ControllerEntry(
        name="nosy", doc="reads the actual wall", observer="nao", reads=("task_pd.",), make=lambda nom, keys: keys["environment.K_e"]
    )
    CONTROLLERS.register(nosy)
    try:
        with pytest.raises(KeyError, match="reads 'environment.K_e', which its registration does not declare"):
            anic.build({**cfg, "controller.kind": "nosy"})
    finally:
        CONTROLLERS.unregister("nosy")


def test_a_new_contact_model_is_one_class_and_its_registration(registered):
    cfg = anic.resolve("case1", {**SHORT, "environment.model": "cubic"})
    res = anic.run(config=cfg)
    s = res.signals
    p = np.maximum(s["X"][:, 0] - 1.3, 0.0)
    assert p.max() > 0.01 and not res.metrics["diverged"]  # it presses the wall ...
    np.testing.assert_allclose(s["F_e"][:, 0], 3.2e6 * p**3, rtol=1e-9, atol=1e-9)  # ... which pushes back by its own law
    assert res.metrics["rms_force_err_contact_N"] < 5.0  # the ANIC regulates it (told nothing of it)
    # the plant's energy balance covers it, through the block's energy and dissipation
    from test_plant import BALANCE_RTOL, _run, _x0

    plant = anic.build({**cfg, "environment.x_e": 0.0}).plant
    r = _run(plant, _x0())
    dE = r["E"][-1] - r["E0"]
    assert r["pen"].max() > 0.01 and abs(dE - (r["S"] - r["D"] + r["C"])) < BALANCE_RTOL * r["throughput"]
    # the validation of the path holds the arm where this model holds F_max = 50 N: at its static penetration
    from anic.scenario.validate import _x_wall

    assert _x_wall(cfg) == pytest.approx(1.3 + (50.0 / 3.2e6) ** (1 / 3), rel=1e-12)
    # and the controllers are told its local stiffness where it holds F_d (3 K_3 p² = 6 kN/m), not its law
    assert cfg["controller.K_e_nominal"] == pytest.approx(3.0 * 3.2e6 * (50.0 / 3.2e6) ** (2 / 3), rel=1e-12)


def test_a_new_contact_law_is_one_class_and_its_registration(registered):
    cfg = anic.resolve("case1", {**SHORT, "controller.force_law": "pi", "pi_law.k_i": 30.0})
    res = anic.run(config=cfg)
    s, m = res.signals, res.metrics
    assert isinstance(res.model.controller.law, ForcePILaw) and not m["diverged"]
    assert m["contact_time_s"] > 1.0 and m["rms_force_err_contact_N"] < 2.0  # it regulates the paper's wall
    # its own output is recorded (per task axis) and is what its law says on the recorded signals
    e_f, inside = s["F_ref"][:, 0] - s["F_meas"][:, 0], s["contact"][:, 0] > 0.5
    I_f, held = np.zeros(len(e_f)), 0.0
    for k in range(len(e_f)):
        held = held + 1e-3 * e_f[k] if inside[k] and k > 0 and inside[k - 1] else 0.0
        I_f[k] = held
    np.testing.assert_allclose(s["I_f"][:, 0], I_f, rtol=1e-9, atol=1e-12)
    assert np.all(s["I_f"][:, 1] == 0.0) and np.abs(I_f).max() > 1e-3
    # entered on the measured force: the first contact sample is the first with F_e >= contact_force_on
    first = int(np.argmax(inside))
    assert s["F_meas"][first, 0] >= 5.0 and np.all(s["F_meas"][:first, 0] < 5.0)
    # every command knows it: the schema's choices (with a did-you-mean), compare's entries, anic config
    from anic.studies.compare import entries

    assert "law_pi" in entries()
    rc, out, _ = call_cli(["config", "case1", "--set", "controller.force_law=pi"])
    assert rc == 0 and 'force_law = "pi"' in out and "k_f = 0.1  # [m/(N s)] admittance gain k_f" in out
    with pytest.raises(anic.ConfigError, match="did you mean 'pi'"):
        anic.resolve("case1", {"controller.force_law": "pii"})
    # and the law may read only the keys it declared
    nosy = ForceLawEntry(name="nosy", doc="reads the actual wall", reads=("pi_law.",), make=lambda keys: keys["environment.x_e"])
    FORCE_LAWS.register(nosy)
    try:
        with pytest.raises(KeyError, match="reads 'environment.x_e', which its registration does not declare"):
            anic.build({**cfg, "controller.force_law": "nosy"})
    finally:
        FORCE_LAWS.unregister("nosy")


def test_a_new_study_is_one_function_and_a_subcommand(registered, tmp_path):
    rc, out, err = call_cli(
        [
            "sweep",
            "case1",
            "--set",
            "simulation.duration=6.0",
            "--key",
            "environment.K_e",
            "--values",
            "1000,2000",
            "--out",
            str(tmp_path / "s"),
        ]
    )
    assert rc == 0, err
    rows = json.loads(out)
    assert [r["value"] for r in rows] == [1000.0, 2000.0] and all(r["force_rms_N"] is not None for r in rows)
    saved = json.loads((tmp_path / "s" / "sweep.json").read_text())
    one = anic.run("case1", {**SHORT, "environment.K_e": 2000.0}).metrics  # the same run alone (another compiled program)
    assert saved["rows"][1]["rms_pos_err_free_m"] == pytest.approx(one["rms_pos_err_free_m"], rel=1e-9)  # free space: to rounding
    assert saved["rows"][1]["rms_force_err_contact_N"] == pytest.approx(one["rms_force_err_contact_N"], abs=0.01)
    # the house's rule for bad draws applies to it too: all invalid -> exit 2, naming the key, nothing written
    rc, _, err = call_cli(["sweep", "case1", "--key", "environment.K_e", "--values=-1,-2", "--out", str(tmp_path / "bad")])
    assert rc == 2 and "`environment.K_e`" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "bad").exists()


def test_the_page_quotes_this_code():
    """docs/architecture.md shows these examples verbatim (so the page cannot drift from working code)."""
    page = DOC.read_text()
    here = Path(__file__).read_text()
    for name in ("controller", "environment", "contact law", "study"):
        code = re.search(rf"# --- example: {name}\n(.*?)# --- end\n", here, re.S).group(1)
        body = "\n".join(line for line in code.splitlines() if "# noqa" not in line).strip()
        assert body in page, f"docs/architecture.md no longer quotes the {name} example of {Path(__file__).name}"


def test_registered_blocks_are_pytrees_of_the_block_interfaces():
    """Every registered block is an instance of its interface and a JAX pytree (arrays as leaves)."""
    cfg = anic.resolve("case1")
    for name in anic.CONTROLLERS:
        m = anic.build({**cfg, "controller.kind": name})
        assert isinstance(m.controller, anic.Controller) and isinstance(m.observer, anic.Observer), name
        assert jax.tree_util.tree_leaves(m.controller) and jax.tree_util.tree_leaves(m.observer), name
        assert isinstance(m.plant.environment, anic.Environment)
    for name in anic.FORCE_LAWS:
        law = anic.build({**cfg, "controller.force_law": name}).controller.law
        assert isinstance(law, anic.ContactLaw) and type(law).__name__ != "ContactLaw", name
