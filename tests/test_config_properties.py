"""Property-based tests of the scenario layer (Hypothesis): for every key of the schema, bad
values of every kind raise a one-line ConfigError naming that key and nothing else; valid
values resolve and round-trip through TOML; parse_override and the CLI never raise anything
but ConfigError / exit 2 with one line."""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from anic.cli import main
from anic.errors import ConfigError
from anic.scenario.resolve import parse_override, resolve, to_toml
from anic.scenario.schema import SCHEMA

KEYS = sorted(SCHEMA)
#: keys that are read only in a context Case 1 does not have (the centre of a plane_circle path, the
#: file of a csv path): any value of the right type is accepted while they are unused
CONTEXT_ONLY = (
    "reference.plane_circle.center",
    "reference.csv.file",
    # one number per task axis, checked when path = lemniscate (an arm of n joints may keep the 2-D default)
    "reference.lemniscate.offset",
)
FAST = settings(max_examples=400, deadline=None)
SMALL = settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def _kind(key):
    d = SCHEMA[key].default
    for t in (bool, int, float, str, list):  # bool before int
        if isinstance(d, t):
            return t
    raise TypeError(key)


def _rejects_negative(key) -> bool:
    """Keys whose own check refuses negative values (masses, lengths, gains, counts, ...)."""
    f, d = SCHEMA[key], SCHEMA[key].default
    if f.check is None or _kind(key) in (bool, str) or f.items == "string":
        return False
    neg = [-1.0] * len(d) if isinstance(d, list) else -1
    return f.check(neg) is not None


NON_NEGATIVE = [k for k in KEYS if _rejects_negative(k)]


def test_classification_of_sign_constrained_keys():
    for key in (
        "plant.actual.m1",
        "plant.nominal.l2",
        "simulation.dt",
        "plant.actual.L",
        "observer.gains",
        "networks.nodes",
        "simulation.substeps",
        "controller.rho_c1",
        "sensors.seed",
    ):
        assert key in NON_NEGATIVE, key
    for key in ("environment.x_e", "force.F_d", "initial.q", "plant.disturbance.tau_cos", "fixes.w2_sign", "reference.path"):
        assert key not in NON_NEGATIVE, key


# --------------------------------------------------------------------------- bad values

NONFINITE = st.sampled_from([math.nan, math.inf, -math.inf])
FINITE = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e6, max_value=1e6)
TEXT = st.text(max_size=12)
JUNK = st.one_of(TEXT, st.none(), st.dictionaries(TEXT, st.integers(), max_size=2))
HUGE_INT = st.integers(min_value=10**309, max_value=10**400)


def bad_values(key):
    kind, d = _kind(key), SCHEMA[key].default
    neg = _rejects_negative(key)
    if kind is bool:
        return st.one_of(JUNK, st.integers(), st.floats(), st.lists(st.booleans(), max_size=3))
    if kind is int:
        s = [
            JUNK,
            st.booleans(),
            st.lists(st.integers(), max_size=3),
            NONFINITE,
            st.floats(allow_nan=False, allow_infinity=False).filter(lambda x: not x.is_integer()),
        ]
        if neg:
            s.append(st.integers(max_value=-1))
        return st.one_of(*s)
    if kind is float:
        s = [JUNK, st.booleans(), st.lists(FINITE, max_size=3), NONFINITE, HUGE_INT, HUGE_INT.map(lambda x: -x)]
        if neg:
            s.append(st.floats(max_value=-1e-300, allow_infinity=False, allow_nan=False))
            s.append(st.integers(max_value=-1))
        return st.one_of(*s)
    if kind is list and SCHEMA[key].items == "string":  # montecarlo.perturb: a list of perturbation specs
        return st.one_of(
            JUNK,
            st.booleans(),
            FINITE,
            st.lists(FINITE, min_size=1, max_size=3),
            st.lists(TEXT, min_size=1, max_size=2),
            st.lists(st.one_of(st.none(), FINITE), min_size=1, max_size=2),
        )
    if kind is str:
        choices = SCHEMA[key].allowed() or ()
        return st.one_of(
            st.none(),
            st.integers(),
            st.floats(),
            st.booleans(),
            st.lists(TEXT, max_size=2),
            TEXT.filter(lambda s: s not in choices and (choices or s)),
        )
    n = len(d)  # a list of n numbers
    wrong_len = st.lists(FINITE, max_size=5).filter(lambda v: len(v) != n)
    if n == 0:  # empty by default (robot-dependent lengths): any other length fails on the two-link arm,
        # but for the wall's normal, one per task axis (2 on the two-link arm) is a valid direction
        # and a redundant arm's posture keys take one number per joint (2 on the two-link arm)
        ok_len = {
            "environment.normal": {2},
            "controller.normal_nominal": {2},
            "environment.edge_t1": {1},
            "controller.q_rest": {2},
            "controller.K_null": {2},
        }.get(key, set())
        return st.one_of(
            JUNK, st.booleans(), FINITE, wrong_len.filter(lambda v: len(v) not in ok_len), st.lists(TEXT, min_size=1, max_size=2)
        )

    def with_element(elem):
        return st.tuples(st.lists(FINITE, min_size=n, max_size=n), st.integers(0, n - 1), elem).map(
            lambda t: [e if i != t[1] else t[2] for i, e in enumerate(t[0])]
        )

    s = [
        JUNK,
        st.booleans(),
        wrong_len,
        with_element(NONFINITE),
        with_element(st.booleans()),
        with_element(TEXT),
        with_element(st.none()),
        with_element(HUGE_INT),
        with_element(st.lists(FINITE, max_size=2)),
    ]
    if neg:
        s.append(with_element(st.floats(max_value=-1e-300, allow_infinity=False, allow_nan=False)))
    if not SCHEMA[key].per_joint:  # a per-joint key takes one number for every joint (a scalar is valid)
        s += [FINITE, st.integers()]
    elif neg:
        s.append(st.floats(max_value=-1e-300, allow_infinity=False, allow_nan=False))
    return st.one_of(*s)


@st.composite
def key_and_bad_value(draw):
    key = draw(st.sampled_from([k for k in KEYS if k not in CONTEXT_ONLY]))
    return key, draw(bad_values(key))


def _one_line(msg: str):
    assert "\n" not in msg and len(msg.splitlines()) <= 1, repr(msg)


@FAST
@given(key_and_bad_value())
def test_bad_value_raises_config_error_naming_the_key(kv):
    key, value = kv
    with pytest.raises(ConfigError) as exc:
        resolve("case1", {key: value})
    assert exc.value.key == key
    msg = str(exc.value)
    _one_line(msg)
    assert msg.startswith(f"`{key}`: ")


@FAST
@given(st.sampled_from(NON_NEGATIVE), st.data())
def test_negative_values_of_sign_constrained_keys_are_refused(key, data):
    d = SCHEMA[key].default
    if isinstance(d, list):
        value = [-abs(x) - 1.0 for x in d]
    else:
        value = -data.draw(st.integers(1, 10**6)) if _kind(key) is int else -data.draw(st.floats(1e-300, 1e300))
    with pytest.raises(ConfigError) as exc:
        resolve("case1", {key: value})
    assert exc.value.key == key
    _one_line(str(exc.value))


# --------------------------------------------------------------------------- valid values and the TOML round trip

PI = math.pi
SAFE = {
    # keys with physical cross-checks (anic.scenario.validate): ranges that keep Case 1 inside the workspace
    "initial.q": st.tuples(st.floats(-PI, PI), st.floats(0.1, 3.0), st.booleans()).map(lambda t: [t[0], t[1] if t[2] else -t[1]]),
    "environment.x_e": st.floats(0.1, 3.0),  # nearer the base the pressed path passes within 2 cm of it (refused)
    "reference.circle.amplitude": st.floats(0.05, 1.9),
    "reference.circle.phase": st.tuples(st.floats(-PI, PI), st.floats(-0.3, 0.3)).map(lambda t: [t[0], t[0] + PI / 2 + t[1]]),
    "reference.circle.omega": st.floats(-10.0, 10.0),
    "reference.smooth_start": st.floats(0.0, 5.0),
    "reference.path": st.sampled_from(["circle", "lemniscate"]),  # plane_circle and csv need their own keys (tests/test_reference.py)
    # keys of URDF robots (robot.urdf, tests/test_own_arm.py): Case 1 takes only their defaults
    "robot.urdf": st.just(""),
    "robot.end_effector": st.just(""),
    "robot.task_axes": st.just([]),
    "plant.actual.mass_scale": st.just([]),
    "plant.actual.payload": st.just(0.0),
    "environment.normal": st.sampled_from([[], [1.0, 0.0], [2.0, 0.0]]),
    "controller.normal_nominal": st.sampled_from([[], [1.0, 0.0], [2.0, 0.0]]),
    "reference.csv.file": st.just(""),
    "controller.force_feedthrough": st.floats(0.0, 1.0),  # a share
    "controller.push_following": st.floats(0.0, 1.0),  # a share (D28g)
    "controller.force_taps": st.integers(1, 3),  # 1, 2 or 3 samples (D28f)
    "environment.edge_t1": st.sampled_from([[], [-5.0], [0.0]]),  # [] or one number (a wall that ends, D28)
    "reference.lemniscate.offset": st.tuples(st.floats(0.1, 0.4), st.floats(0.1, 0.5)).map(list),
    # sizes
    "simulation.duration": st.floats(0.01, 100.0),
    "simulation.dt": st.floats(1e-5, 0.01),
    "simulation.substeps": st.integers(1, 20),
    "simulation.weights_every": st.integers(1, 1000),
    "networks.nodes": st.integers(1, 200),
    "networks.center_min": st.floats(-10.0, 5.0),
    "networks.center_max": st.floats(-5.0, 10.0),
    "actuator.delay_samples": st.integers(0, 100),
    "sensors.encoder_counts": st.integers(0, 2**32),
    "sensors.seed": st.integers(0, 2**63 - 1),
    # Monte Carlo study keys (anic.studies.montecarlo)
    "montecarlo.perturb": st.lists(
        st.sampled_from(
            [
                "plant.actual.m1*=uniform(-0.3, 0.3)",
                "initial.q+=normal(0, 0.01)",
                "environment.K_e=normal(2000, 100, 1500, 2500)",
                "plant.actual.L[1]*=uniform(-0.1,0.1)",
            ]
        ),
        max_size=3,
    ),
    "montecarlo.seed": st.integers(0, 2**63 - 1),
    # gain-tuning keys (anic.studies.tune)
    "tune.population": st.integers(2, 64),
    "tune.seed": st.integers(0, 2**63 - 1),
    "tune.keys": st.lists(
        st.sampled_from(["controller.K_c1*=[0.1, 10]", "controller.Lambda_free[1]=[1, 50]", "controller.rho_c1=[0, 40]"]), max_size=3
    ),
    "tune.weights": st.lists(
        st.tuples(st.sampled_from(["rms_pos_err_free_m", "rms_force_err_contact_N", "voltage_excess"]), st.floats(0.01, 10.0)).map(
            lambda t: f"{t[0]}={t[1]!r}"
        ),
        min_size=1,
        max_size=3,
    ),
}


def _near(d):
    """A value near the default d with the same sign (0 -> [0, 1])."""
    return st.floats(0.0, 1.0) if d == 0 else st.floats(0.9, 1.1).map(lambda f: d * f)


def valid_values(key):
    if key in SAFE:
        return SAFE[key]
    kind, d = _kind(key), SCHEMA[key].default
    if kind is bool:
        return st.booleans()
    if kind is int:
        return st.integers(1 if SCHEMA[key].check and SCHEMA[key].check(0) else 0, max(10, 2 * d))
    if kind is float:
        return _near(d)
    if kind is list:
        return st.tuples(*(_near(x) for x in d)).map(list)
    if kind is str and SCHEMA[key].allowed():
        return st.sampled_from(SCHEMA[key].allowed())
    raise AssertionError(f"no valid-value strategy for {key}")


@st.composite
def key_and_valid_value(draw):
    key = draw(st.sampled_from(KEYS))
    return key, draw(valid_values(key))


@FAST
@given(key_and_valid_value())
def test_valid_value_resolves_and_round_trips_through_toml(kv):
    key, value = kv
    cfg = resolve("case1", {key: value})
    unit = key in ("environment.normal", "controller.normal_nominal")
    if unit and value:  # a direction, stored at unit length
        value = list(np.asarray(value) / np.linalg.norm(value))
    assert cfg[key] == pytest.approx(value, rel=1e-15) if unit else cfg[key] == value  # normalised but equal
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "scenario.toml"
        path.write_text(to_toml(cfg, version="0.0.0"))
        back = resolve(path)
    assert back == cfg
    assert type(back[key]) is type(cfg[key])


# --------------------------------------------------------------------------- parse_override on any text

FRAGMENTS = st.sampled_from(
    [
        "1",
        "-1",
        "0",
        "1.5",
        "1e400",
        "-1e400",
        "nan",
        "inf",
        "-inf",
        "+inf",
        "[1, 2]",
        "[1.0]",
        "[",
        "]",
        "true",
        "false",
        '"x"',
        "'x'",
        "{a = 1}",
        "1979-05-27",
        "07:32:00",
        "0x10",
        "[[1], [2]]",
        "[1, 'a']",
        "circle",
        "lemniscate",
        "9" * 30,
        "1_000",
        "=",
        "\n",
        "#",
    ]
)
VALUE_TEXT = st.one_of(
    st.text(max_size=20),
    FRAGMENTS,
    st.lists(FRAGMENTS, max_size=4).map(" ".join),
    st.lists(FRAGMENTS, max_size=4).map(lambda xs: "[" + ", ".join(xs) + "]"),
)
OVERRIDE_TEXT = st.one_of(
    st.text(max_size=40),
    st.builds(lambda k, v: f"{k}={v}", st.sampled_from(KEYS), VALUE_TEXT),
    st.builds(lambda k, v: f"{k}={v}", st.text(max_size=15), VALUE_TEXT),
)


@settings(max_examples=500, deadline=None)
@given(OVERRIDE_TEXT)
def test_parse_override_and_resolve_raise_only_config_error(text):
    try:
        key, value = parse_override(text)
    except ConfigError as e:
        _one_line(str(e))
        return
    assert key in SCHEMA
    try:
        resolve("case1", {key: value})
    except ConfigError as e:
        _one_line(str(e))


# --------------------------------------------------------------------------- the CLI on bad --set strings


def _is_bad(text) -> bool:
    try:
        key, value = parse_override(text)
        resolve("case1", {key: value})
    except ConfigError:
        return True
    return False


@SMALL
@given(text=OVERRIDE_TEXT)
def test_cli_bad_set_exits_2_with_one_line_and_writes_nothing(text, capsys, monkeypatch):
    assume(_is_bad(text))  # a valid override would start a 50 s simulation
    monkeypatch.setenv("ANIC_CACHE_DIR", "off")
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "o"
        capsys.readouterr()
        try:
            rc = main(["run", "case1", "--no-figures", "--out", str(out), f"--set={text}"])
        except SystemExit as e:  # argparse
            rc = e.code
        cap = capsys.readouterr()
        assert rc == 2
        assert cap.out == ""
        lines = cap.err.strip("\n").splitlines()
        assert len(lines) == 1 and lines[0].startswith("anic: error:"), repr(cap.err)
        assert "Traceback" not in cap.err
        assert not out.exists() and list(Path(d).iterdir()) == []


def test_cli_parse_error_is_one_line(capsys):
    rc = main(["config", "case1", "--set=initial.q=[1.0,"])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "`initial.q`" in err
