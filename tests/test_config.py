"""Scenario schema, presets, TOML round trip, overrides and the validation errors."""

from __future__ import annotations

import math
import tomllib

import pytest

from anic.errors import ConfigError
from anic.scenario.resolve import load_scenario, parse_override, resolve, to_toml
from anic.scenario.schema import FIXES, PRESETS, SCHEMA
from conftest import call_cli


def _flatten(d, prefix=""):
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _set(*items, source="case1"):
    """resolve() with ``--set``-style overrides, exactly as the command line does it."""
    return resolve(source, dict(parse_override(s) for s in items))


# --------------------------------------------------------------------------- schema and presets

REQUIRED = ["environment.x_e", "environment.K_e", "simulation.duration", "simulation.dt", "plant.actual.m1", "plant.actual.m2"]


@pytest.mark.parametrize("key", REQUIRED)
def test_required_keys_exist(key):
    assert key in SCHEMA
    f = SCHEMA[key]
    assert f.unit and f.doc
    for p in PRESETS:
        assert key in resolve(p)


def test_presets_resolve_to_full_configs():
    assert {"case1", "case2", "case3", "case1_realistic", "case1_payload"} <= set(PRESETS)
    cfgs = {p: resolve(p) for p in PRESETS}
    for p, cfg in cfgs.items():
        assert set(cfg) == set(SCHEMA), p
        # the paper: 50 s at a 0.001 s sample time in every case (Sec. 5.2); puma6's wrist motors need 0.5 ms
        assert cfg["simulation.duration"] == 50.0 and cfg["simulation.dt"] == (0.0005 if p == "puma6" else 0.001), p
        assert all(cfg[f"fixes.{k}"] is True for k in FIXES)
    assert cfgs["case1"]["force.amplitude"] == 0.0
    assert cfgs["case2"]["force.amplitude"] == 20.0
    assert cfgs["case3"]["reference.path"] == "lemniscate"
    # Case 2 is Case 1 with the time-varying force only
    diff = {k for k in SCHEMA if cfgs["case1"][k] != cfgs["case2"][k]}
    assert diff == {"force.amplitude"}


def test_resolve_returns_normalised_types():
    cfg = resolve("case1", {"simulation.duration": 2, "initial.q": [1, 2]})  # q2 = 0 is singular (validate.py)
    assert isinstance(cfg["simulation.duration"], float) and cfg["simulation.duration"] == 2.0
    assert cfg["initial.q"] == [1.0, 2.0] and all(isinstance(x, float) for x in cfg["initial.q"])
    assert isinstance(cfg["networks.nodes"], int)


# --------------------------------------------------------------------------- TOML round trip


@pytest.mark.parametrize("source,variant", [("case1", None), ("case2", None), ("case3", None), ("case1", "as_printed")])
def test_to_toml_lists_every_key_and_round_trips(tmp_path, source, variant):
    cfg = resolve(source, variant=variant)
    text = to_toml(cfg, version="9.9.9")
    data = tomllib.loads(text)
    assert data.pop("anic_version") == "9.9.9"
    assert set(_flatten(data)) == set(SCHEMA)
    for key in SCHEMA:  # every key is written literally, once, in its section
        assert f"\n{key.rpartition('.')[2]} = " in text
    path = tmp_path / "scenario.toml"
    path.write_text(text)
    assert resolve(path) == cfg
    # and without comments / version header too
    path.write_text(to_toml(cfg, comments=False))
    assert resolve(str(path)) == cfg


def test_round_trip_keeps_non_default_values_exactly(tmp_path):
    cfg = resolve(
        "case1",
        {
            "environment.x_e": 1.0 / 3.0,
            "initial.q": [math.pi / 7, -math.e],
            "networks.nodes": 7,
            "reference.path": "lemniscate",
            "fixes.w2_sign": False,
            "force.F_d": -12.5,
            "simulation.dt": 1e-06,
            "simulation.duration": 0.25,
            "simulation.max_state": 1e16,
        },
    )
    path = tmp_path / "c.toml"
    path.write_text(to_toml(cfg))
    back = resolve(path)
    assert back == cfg
    assert back["environment.x_e"] == 1.0 / 3.0 and back["fixes.w2_sign"] is False


# --------------------------------------------------------------------------- files, base, variants


def test_file_with_base_preset_and_one_override(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text('base = "case2"\n\n[environment]\nx_e = 1.25\n')
    cfg = resolve(path)
    assert cfg == resolve("case2", {"environment.x_e": 1.25})
    assert cfg["force.amplitude"] == 20.0 and cfg["environment.x_e"] == 1.25
    # precedence: schema <- preset <- file <- overrides
    assert resolve(path, {"environment.x_e": 1.1})["environment.x_e"] == 1.1


def test_file_without_base_starts_from_schema_defaults(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text("[force]\namplitude = 5.0\n")
    cfg = resolve(path)
    assert cfg["force.amplitude"] == 5.0
    assert {k for k in SCHEMA if cfg[k] != SCHEMA[k].default} == {"force.amplitude"}
    assert load_scenario(path) == {"force.amplitude": 5.0}


def test_variant_as_printed_turns_every_fix_off():
    """... selects the printed contact law and uses Table 1's observer network settings (D23), without the position
    integral (D31); nothing else changes."""
    from anic.scenario.resolve import NO_INTEGRAL, TABLE1_OBSERVER

    cfg = resolve("case1", variant="as_printed")
    assert FIXES and all(cfg[f"fixes.{k}"] is False for k in FIXES)
    others = {k for k in SCHEMA if not k.startswith("fixes.") and cfg[k] != resolve("case1")[k]}
    assert others == {*TABLE1_OBSERVER, *NO_INTEGRAL, "controller.force_law"} and all(cfg[k] == v for k, v in TABLE1_OBSERVER.items())
    assert cfg["controller.position_integral"] == 0.0  # the paper has no position integral (D31)
    assert cfg["controller.force_law"] == "printed"
    assert all(resolve("case1", variant="corrected")[f"fixes.{k}"] is True for k in FIXES)
    # an explicit override still wins over the variant
    assert resolve("case1", {"fixes.w2_sign": True}, variant="as_printed")["fixes.w2_sign"] is True


def test_parse_override_values():
    assert parse_override("environment.x_e=1.2") == ("environment.x_e", 1.2)
    assert parse_override(" initial.q = [0.5, 1] ") == ("initial.q", [0.5, 1])
    assert parse_override("reference.path=lemniscate") == ("reference.path", "lemniscate")  # bare word
    assert parse_override('reference.path="circle"') == ("reference.path", "circle")
    assert parse_override("fixes.w2_sign=false") == ("fixes.w2_sign", False)
    assert _set("simulation.duration=2", "simulation.dt=0.002")["simulation.dt"] == 0.002


# --------------------------------------------------------------------------- errors


def _file(tmp_path, text, name="bad.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


# name -> (function of tmp_path that must raise, expected .key, substring of the message)
BAD = {
    "unknown_key": (lambda tp: resolve("case1", {"simulation.duratoin": 1.0}), "simulation.duratoin", "did you mean `simulation.duration`"),
    "unknown_key_set": (lambda tp: _set("environment.xe=1.0"), "environment.xe", "did you mean `environment.x_e`"),
    "unknown_key_no_hint": (lambda tp: _set("zzz=1"), "zzz", "unknown key"),
    "unknown_key_in_file": (
        lambda tp: resolve(_file(tp, "[environment]\nx_E = 1.2\n")),
        "environment.x_E",
        "did you mean `environment.x_e`",
    ),
    "missing_equals": (lambda tp: _set("environment.x_e"), "environment.x_e", "KEY=VALUE"),
    "string_for_float_set": (lambda tp: _set("environment.K_e=abc"), "environment.K_e", "abc"),
    "string_for_float": (lambda tp: resolve("case1", {"environment.K_e": "2000"}), "environment.K_e", "expected a number"),
    "string_for_float_in_file": (lambda tp: resolve(_file(tp, '[environment]\nK_e = "2000"\n')), "environment.K_e", "expected a number"),
    "bool_for_float": (lambda tp: resolve("case1", {"plant.actual.m1": True}), "plant.actual.m1", "expected a number"),
    "bool_for_float_set": (lambda tp: _set("plant.actual.m1=true"), "plant.actual.m1", "expected a number"),
    "bool_for_int": (lambda tp: _set("networks.nodes=true"), "networks.nodes", "integer"),
    "fraction_for_int": (lambda tp: _set("networks.nodes=2.5"), "networks.nodes", "integer"),
    "int_for_bool": (lambda tp: _set("fixes.w2_sign=1"), "fixes.w2_sign", "true or false"),
    "list_too_short": (lambda tp: _set("initial.q=[1.0]"), "initial.q", "must have 2 numbers, one per joint"),
    "list_too_long": (lambda tp: _set("initial.q=[1.0, 2.0, 3.0]"), "initial.q", "must have 2 numbers, one per joint"),
    "list_wrong_length_3": (lambda tp: _set("observer.gains=[1.0, 2.0]"), "observer.gains", "list of 3"),
    "scalar_for_list": (lambda tp: _set("observer.gains=120.0"), "observer.gains", "expected a list of numbers"),  # not a per-joint key
    "list_for_scalar": (lambda tp: _set("simulation.dt=[0.001]"), "simulation.dt", "expected a number"),
    "string_in_list": (lambda tp: resolve("case1", {"initial.q": [1.0, "a"]}), "initial.q", "list of numbers"),
    "bad_choice": (lambda tp: _set("reference.path=square"), "reference.path", "circle"),
    "nan_set": (lambda tp: _set("environment.x_e=nan"), "environment.x_e", "finite"),
    "inf_set": (lambda tp: _set("environment.K_e=inf"), "environment.K_e", "finite"),
    "minus_inf_set": (lambda tp: _set("force.F_d=-inf"), "force.F_d", "finite"),
    "nan_in_list": (lambda tp: _set("initial.q=[nan, 0.0]"), "initial.q", "finite"),
    "nan_dict": (lambda tp: resolve("case1", {"simulation.duration": float("nan")}), "simulation.duration", "finite"),
    "zero_mass": (lambda tp: _set("plant.actual.m1=0"), "plant.actual.m1", "> 0"),
    "negative_mass": (lambda tp: _set("plant.actual.m2=-1.0"), "plant.actual.m2", "> 0"),
    "negative_nominal_mass": (lambda tp: _set("plant.nominal.m1=-0.5"), "plant.nominal.m1", "> 0"),
    "zero_length": (lambda tp: _set("plant.actual.l1=0.0"), "plant.actual.l1", "> 0"),
    "negative_length": (lambda tp: _set("plant.nominal.l2=-1"), "plant.nominal.l2", "> 0"),
    "zero_inductance": (lambda tp: _set("plant.actual.L=[0.0, 0.0275]"), "plant.actual.L", "> 0"),
    "negative_inductance": (lambda tp: _set("plant.nominal.L=[0.025, -0.025]"), "plant.nominal.L", "> 0"),
    "zero_resistance": (lambda tp: _set("plant.actual.R=[1.76, 0.0]"), "plant.actual.R", "> 0"),
    "negative_resistance": (lambda tp: _set("plant.nominal.R=[-1.6, 1.6]"), "plant.nominal.R", "> 0"),
    "zero_dt": (lambda tp: _set("simulation.dt=0"), "simulation.dt", "> 0"),
    "negative_dt": (lambda tp: _set("simulation.dt=-0.001"), "simulation.dt", "> 0"),
    "dt_above_duration": (lambda tp: _set("simulation.duration=0.5", "simulation.dt=1.0"), "simulation.dt", "simulation.duration"),
    "zero_duration": (lambda tp: _set("simulation.duration=0"), "simulation.duration", "> 0"),
    "too_many_steps": (lambda tp: _set("simulation.duration=1e6", "simulation.dt=1e-6"), "simulation.dt", "too many"),
    "negative_friction": (lambda tp: _set("plant.friction.viscous=[-1.0, 1.0]"), "plant.friction.viscous", ">= 0"),
    "zero_substeps": (lambda tp: _set("simulation.substeps=0"), "simulation.substeps", ">= 1"),
    "centers_reversed": (lambda tp: _set("networks.center_min=5.0", "networks.center_max=-5.0"), "networks.center_max", "center_min"),
    "invalid_toml_file": (lambda tp: resolve(_file(tp, "[environment\nx_e = 1.2\n")), "", "invalid TOML"),
    "unknown_preset": (lambda tp: resolve("case9"), "", "case9"),
    "missing_file": (lambda tp: resolve(tp / "nope.toml"), "", "not found"),
    "bad_base": (lambda tp: resolve(_file(tp, 'base = "case7"\n')), "base", "case7"),
    "bad_base_type": (lambda tp: resolve(_file(tp, "base = 2\n")), "base", "preset name or a path"),
    "unknown_variant": (lambda tp: resolve("case1", variant="printed"), "variant", "as_printed"),
    "lemniscate_offset_length": (
        lambda tp: resolve("case3", {"reference.lemniscate.offset": [0.25]}),
        "reference.lemniscate.offset",
        "must have 2 numbers",
    ),
    # robot descriptions (issue 11): puma3 with its URDF replaced or its keys broken
    "urdf_missing": (lambda tp: resolve("puma3", {"robot.urdf": str(tp / "none.urdf")}), "robot.urdf", "not found"),
    "urdf_malformed": (
        lambda tp: resolve("puma3", {"robot.urdf": str(_file(tp, '<robot name="a"><link name="b">', "a.urdf"))}),
        "robot.urdf",
        "a.urdf",
    ),
    "urdf_unknown_end_effector": (lambda tp: _set_puma("robot.end_effector=hand"), "robot.end_effector", "'hand' is not a link or frame"),
    "urdf_task_axes_too_many": (
        lambda tp: _set_puma('robot.task_axes=["x", "y", "z", "rx", "ry", "rz"]'),
        "robot.task_axes",
        "has only 3 joints",
    ),
    "urdf_redundant_task_key_per_axis": (
        lambda tp: _set_puma('robot.task_axes=["x", "z"]'),
        "controller.Lambda_free",
        "must have 2 numbers, one per task coordinate",
    ),
    "urdf_motor_array_length": (
        lambda tp: _set_puma("plant.nominal.R=[2.0, 2.0]"),
        "plant.nominal.R",
        "must have 3 numbers, one per joint",
    ),
    "urdf_two_link_key": (lambda tp: _set_puma("plant.actual.l1=0.5"), "plant.actual.l1", "does not apply with robot.urdf"),
    "urdf_zero_mass_scale": (lambda tp: _set_puma("plant.actual.mass_scale=[1.0, 0.0, 1.0]"), "plant.actual.mass_scale", "> 0"),
    "urdf_negative_payload": (lambda tp: _set_puma("plant.actual.payload=-1.0"), "plant.actual.payload", ">= 0"),
    "urdf_normal_length": (lambda tp: _set_puma("environment.normal=[0.0, 1.0]"), "environment.normal", "3 numbers"),
    "urdf_unreachable_path": (
        lambda tp: _set_puma("reference.plane_circle.radius=2.0"),
        "reference.plane_circle.center",
        "beyond the arm's reach",
    ),
}


def _set_puma(*args):
    return resolve("puma3", dict(parse_override(a) for a in args))


@pytest.mark.parametrize("name", list(BAD))
def test_bad_input_raises_config_error_naming_the_key(name, tmp_path):
    fn, key, text = BAD[name]
    with pytest.raises(ConfigError) as exc:
        fn(tmp_path)
    err = exc.value
    assert err.key == key
    msg = str(err)
    assert text in msg, msg
    assert "\n" not in msg  # one line
    if key:
        assert f"`{key}`" in msg
    assert isinstance(err, ValueError)


def test_invalid_toml_message_names_the_file(tmp_path):
    p = _file(tmp_path, "x = = 1\n", name="broken.toml")
    with pytest.raises(ConfigError, match="broken.toml"):
        resolve(p)


def test_the_package_version_is_the_one_of_pyproject():
    """One source of truth for the version stored with every output."""
    import tomllib
    from pathlib import Path

    import anic

    meta = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())
    assert anic.__version__ == meta["project"]["version"]


def test_renamed_keys_say_what_replaced_them():
    for old, new in (("controller.eps1", "controller.layer_gain1"), ("controller.eps2", "controller.layer_gain2")):
        with pytest.raises(ConfigError) as e:
            resolve("case1", {old: 0.1})
        assert e.value.key == old and f"`{new}`" in str(e.value) and "\n" not in str(e.value)


@pytest.mark.parametrize("flag", ["robust_force_loop", "force_mode_rule", "stiffness_adaptation"])
def test_the_old_contact_law_flags_are_refused_with_the_law_that_replaced_them(flag, tmp_path):
    """Until 0.9 three fixes.* flags chose the contact law; since 0.10 it is controller.force_law: a scenario
    or --set that still names a flag stops on one line that says which law it was (also from a TOML file)."""
    with pytest.raises(ConfigError) as e:
        resolve("case1", {f"fixes.{flag}": False})
    assert e.value.key == f"fixes.{flag}" and "`controller.force_law`" in str(e.value) and "\n" not in str(e.value)
    f = tmp_path / "old.toml"
    f.write_text(f'base = "case1"\n[fixes]\n{flag} = false\n')
    rc, _, err = call_cli(["config", str(f)])
    assert rc == 2 and "controller.force_law" in err


def test_the_variants_are_a_choice_of_law():
    """--variant 0.5 is the stiffness law, 0.2 the printed one with the 0.2 settings, as_printed the printed law
    with every fix off; an unknown variant names the known ones."""
    assert resolve("case1", variant="0.5")["controller.force_law"] == "stiffness"
    v02 = resolve("case1", variant="0.2")
    assert v02["controller.force_law"] == "printed" and v02["fixes.bumpless_switch"] is False and v02["observer.k_W"] == 0.2
    assert resolve("case1", variant="as_printed")["controller.force_law"] == "printed"
    assert resolve("case1", {"controller.force_law": "stiffness"}, variant="corrected")["controller.force_law"] == "stiffness"  # --set wins
    with pytest.raises(ConfigError, match="'0.5'"):
        resolve("case1", variant="0.3")
    with pytest.raises(ConfigError, match="did you mean 'robust'"):
        resolve("case1", {"controller.force_law": "robst"})


def test_boundary_layer_width_is_rho_over_the_layer_gain():
    from anic import build

    for case, eps1, eps2 in (("case1", 0.05, 1.0), ("case3", 0.075, 1.5)):
        c = build(resolve(case)).controller
        assert float(c.eps1) == pytest.approx(eps1) and float(c.eps2) == pytest.approx(eps2)
    c = build(resolve("case1", {"controller.rho_c1": 0.0})).controller
    assert float(c.eps1) == 1.0  # rho = 0: no term, and no 0/0 at z = 0


def test_base_may_be_another_scenario_file(tmp_path):
    """`base` names a preset or a .toml relative to the file (tuned.toml of anic tune uses it); loops are refused."""
    (tmp_path / "sub").mkdir()
    (tmp_path / "a.toml").write_text('base = "case2"\n[environment]\nx_e = 1.2\n')
    (tmp_path / "sub" / "b.toml").write_text('base = "../a.toml"\n[force]\nF_d = 30.0\n')
    cfg = resolve(tmp_path / "sub" / "b.toml")
    assert cfg["environment.x_e"] == 1.2 and cfg["force.F_d"] == 30.0 and cfg["force.amplitude"] == 20.0  # case2's
    (tmp_path / "l1.toml").write_text('base = "l2.toml"\n')
    (tmp_path / "l2.toml").write_text('base = "l1.toml"\n')
    with pytest.raises(ConfigError, match="its own base"):
        resolve(tmp_path / "l1.toml")
    (tmp_path / "c.toml").write_text('base = "missing.toml"\n')
    with pytest.raises(ConfigError, match="missing.toml"):
        resolve(tmp_path / "c.toml")


def test_a_per_joint_key_given_one_number_means_it_for_every_joint():
    """`--set controller.K_c1=500` is 500 for every joint of whatever arm (issue 20), in a file too."""
    assert resolve("case1", dict([parse_override("controller.K_c1=500")]))["controller.K_c1"] == [500.0, 500.0]
    assert resolve("case1", {"initial.q": 1.0})["initial.q"] == [1.0, 1.0]
    with pytest.raises(ConfigError, match="a number .the same for every joint. or a list of numbers"):
        resolve("case1", {"controller.K_c1": "x"})
