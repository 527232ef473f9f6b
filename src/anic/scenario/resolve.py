"""From a preset or a TOML file to a resolved scenario: reading, ``base``, variants, dotted
``--set`` overrides, the checks across keys, and back to TOML.

:func:`resolve` is the whole way: schema defaults <- preset/file (and its ``base`` chain) <- variant
<- overrides, each value coerced by its field (:func:`anic.scenario.schema.coerce`), then the checks
that need several keys or the arm (sizes per joint, the mini-languages of :mod:`anic.scenario.specs`,
the physical checks of :mod:`anic.scenario.validate`). Every error is a :class:`anic.ConfigError`
naming the key.
"""

from __future__ import annotations

import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

import tomli_w

from .._setup import configure
from ..errors import ConfigError, one_line
from .arm import TWO_LINK, is_pose, joint_count, robot_chain, task_dim
from .blocks import environment
from .design import DESIGNED, design
from .parts import read_csv
from .registry import CONTROLLERS, FORCE_LAWS, OBSERVERS
from .schema import FIXES, PATH_KEYS, PRESETS, SCHEMA, TWO_LINK_KEYS, Each, coerce, expand, unknown
from .specs import parse_dimension, parse_spec, parse_weights
from .validate import check_scenario

__all__ = [
    "NOMINAL_WALL",
    "TABLE1_OBSERVER",
    "VARIANTS",
    "apply_overrides",
    "arm_gains",
    "load_scenario",
    "parse_override",
    "resolve",
    "to_toml",
    "variant_overrides",
]

#: What the controllers are told of the wall, when the scenario does not set it: the wall as written
#: (a Monte Carlo draw of the actual keys does not move it), its stiffness the contact model's tangent
#: stiffness where it holds F_d (K_e itself for a Kelvin–Voigt wall).
NOMINAL_WALL = ("controller.x_e_nominal", "controller.K_e_nominal", "controller.normal_nominal")


def _nominal_wall(cfg: dict[str, Any], written: set[str]) -> None:
    if "controller.x_e_nominal" not in written:
        cfg["controller.x_e_nominal"] = cfg["environment.x_e"]
    if "controller.normal_nominal" not in written:
        cfg["controller.normal_nominal"] = list(cfg["environment.normal"])
    if "controller.K_e_nominal" not in written:
        F = max(cfg["force.F_d"], 1.0)
        cfg["controller.K_e_nominal"] = float(environment(cfg, turned=False).stiffness_at(F))  # (the normals are checked later)


#: Table 1's observer network settings (raw inputs, k_Wo = 0.2; the default before D23), kept by
#: ``--variant as_printed`` and the compare entry ``anic_table1_rate``.
TABLE1_OBSERVER: dict[str, Any] = {"observer.inputs": "raw", "observer.k_W": 0.2}

#: Releases before 0.13 and the paper have no position integral (D31).
NO_INTEGRAL: dict[str, Any] = {"controller.position_integral": 0.0}

#: The named variants of ``--variant``: overrides on top of the scenario. ``corrected`` is today's default
#: scheme; ``as_printed`` every equation as printed with Table 1's observer settings; ``0.5`` the 0.5 release's
#: contact law (D25), which D28/D29 replaced; ``0.2`` the 0.2 release's settings (the printed contact law, no
#: bumpless switches, Table 1's observer network), whose findings are kept as tests. ``as_printed``, ``0.5`` and
#: ``0.2`` have no position integral (D31).
VARIANTS: dict[str, dict[str, Any]] = {
    "corrected": {**{f"fixes.{k}": True for k in FIXES}, "controller.force_law": "robust"},
    "as_printed": {**{f"fixes.{k}": False for k in FIXES}, "controller.force_law": "printed", **TABLE1_OBSERVER, **NO_INTEGRAL},
    "0.5": {"controller.force_law": "stiffness", **NO_INTEGRAL},
    "0.2": {**TABLE1_OBSERVER, "controller.force_law": "printed", "fixes.bumpless_switch": False, **NO_INTEGRAL},
}


def variant_overrides(variant: str) -> dict[str, Any]:
    """The overrides of a named variant (:data:`VARIANTS`)."""
    if variant not in VARIANTS:
        raise ConfigError("variant", f"unknown variant {variant!r}; expected one of {', '.join(map(repr, VARIANTS))}")
    return dict(VARIANTS[variant])


def _flatten(d: dict, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def apply_overrides(cfg: dict[str, Any], overrides: dict[str, Any], *, each: bool = True) -> dict[str, Any]:
    """Return a copy of ``cfg`` with validated ``overrides`` (dotted keys) applied. A per-joint key
    given one number means that number for every joint: with ``each`` it becomes a list as long as
    ``cfg``'s value of the key (``resolve`` expands it once the arm, and so n, is known)."""
    out = dict(cfg)
    for key, value in overrides.items():
        if key not in SCHEMA:
            raise unknown(key)
        out[key] = coerce(key, value)
        if each and isinstance(out[key], Each):
            out[key] = [float(out[key])] * len(cfg[key])
    return out


def parse_override(text: str) -> tuple[str, Any]:
    """Parse ``KEY=VALUE`` where VALUE is a TOML value (bare words are taken as strings)."""
    if "=" not in text:
        raise ConfigError(text, "expected KEY=VALUE, e.g. environment.x_e=1.2")
    key, raw = text.split("=", 1)
    key, raw = key.strip(), raw.strip()
    if not key:
        raise ConfigError(text, "empty key in --set")
    if key not in SCHEMA:
        raise unknown(key)
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except (tomllib.TOMLDecodeError, RecursionError):  # RecursionError: arrays nested thousands deep
        if isinstance(SCHEMA[key].default, str):
            value = raw
        else:
            raise ConfigError(key, f"cannot parse value {raw!r}; expected a TOML value like {_toml_value(SCHEMA[key].default)}") from None
    if isinstance(value, str) and raw.lower() in ("nan", "inf", "+inf", "-inf"):
        value = float(raw)
    return key, value


def _read_toml(text: str, source: str) -> dict[str, Any]:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError("", f"{source}: invalid TOML: {e}") from None
    data.pop("anic_version", None)
    return _flatten(data)


def _preset_text(name: str) -> str:
    return resources.files("anic.scenario.presets").joinpath(f"{name}.toml").read_text()


def load_scenario(source: str | Path, _seen: tuple[str, ...] = (), *, origin: dict[str, str] | None = None) -> dict[str, Any]:
    """Read a preset name (``case1``) or a TOML file into a flat dict of overrides.

    A file may name a scenario to start from with a top-level ``base`` key: a preset
    (``base = "case2"``) or another scenario file, relative to this file's folder
    (``base = "../light_arm.toml"``; ``anic tune`` writes its tuned.toml so). With ``origin``, each
    key is mapped there to the arm (``robot.urdf``, "" for the paper's) of the file that wrote it.
    """
    src = str(source)
    if src in PRESETS:
        flat = _read_toml(_preset_text(src), f"preset {src}")
    else:
        path = Path(src)
        if path.suffix != ".toml" and not path.exists():
            raise ConfigError("", f"unknown preset or file {src!r}; presets: {', '.join(PRESETS)} (or a path to a .toml file)")
        if not path.is_file():
            raise ConfigError("", f"scenario file {src!r} not found")
        flat = _read_toml(path.read_text(), str(path))
    here = resources.files("anic.scenario.presets") if src in PRESETS else Path(src).resolve().parent
    for key in PATH_KEYS:  # a path in a scenario is relative to the scenario's file
        if isinstance(flat.get(key), str) and flat[key] and not Path(flat[key]).is_absolute():
            flat[key] = str(Path(str(here.joinpath(flat[key]))).resolve())
    base = flat.pop("base", None)
    own = list(flat)
    if base is not None:
        me = src if src in PRESETS else str(Path(src).resolve())
        if not isinstance(base, str):
            raise ConfigError("base", f"must be a preset name or a path to a .toml file, got {base!r}")
        if base not in PRESETS:
            path = Path(base) if Path(base).is_absolute() or src in PRESETS else Path(src).resolve().parent / base
            if path.suffix != ".toml" or not path.is_file():
                raise ConfigError(
                    "base",
                    f"unknown preset or file {base!r}; expected one of {', '.join(p for p in PRESETS if p != src)} "
                    "or a .toml file relative to this scenario's folder",
                )
            base = str(path.resolve())
        if base in (*_seen, me):
            raise ConfigError("base", f"{base!r} is its own base (through {' -> '.join((*_seen, me))}); remove the loop")
        flat = {**load_scenario(base, (*_seen, me), origin=origin), **flat}
    if origin is not None:
        origin.update(dict.fromkeys(own, _arm_id(flat.get("robot.urdf", ""))))
    return flat


def _arm_id(urdf: Any) -> str:
    return str(Path(urdf).resolve()) if isinstance(urdf, str) and urdf else ""


def arm_gains() -> tuple[str, ...]:
    """The keys that belong to the arm they were written for, which a base's scenario of another arm does not
    pass on: the designed ones (:data:`~anic.scenario.design.DESIGNED`), ``controller.design``, and every gain the
    ANIC and its contact laws declare (a hand-tuned ``controller.force_gain`` is as much the arm's as K_c1; the
    choice of law is not a gain)."""
    own = [*CONTROLLERS["anic"].fields, *(k for _, e in FORCE_LAWS.items() for k in e.fields)]
    return (*DESIGNED, "controller.design", *(k for k in own if k not in DESIGNED and k != "controller.force_law"))


def resolve(source: str | Path | None = "case1", overrides: dict[str, Any] | None = None, variant: str | None = None) -> dict[str, Any]:
    """Full scenario: schema defaults <- preset/file <- variant <- ``overrides``.

    Returns a flat dict with every key of :data:`SCHEMA`. Raises :class:`ConfigError`.
    Calls :func:`anic.configure` (the checks of a URDF arm run JAX).
    """
    configure()
    cfg = {k: f.default for k, f in SCHEMA.items()}
    origin: dict[str, str] = {}
    given = load_scenario(source, origin=origin) if source is not None else {}
    arm = _arm_id((overrides or {}).get("robot.urdf", given.get("robot.urdf", "")))
    gains = arm_gains()
    given = {k: v for k, v in given.items() if k not in gains or origin.get(k, arm) == arm}  # written for another arm
    cfg = apply_overrides(cfg, given, each=False)
    if variant is not None:
        cfg = apply_overrides(cfg, variant_overrides(variant), each=False)
    cfg = apply_overrides(cfg, overrides or {}, each=False)
    expand(cfg, joint_count(cfg), task_dim(cfg))  # a per-joint (per-axis) key given one number: that number for every joint (axis)
    written = {*given, *(overrides or {})}
    _nominal_wall(cfg, written)
    if cfg["robot.urdf"]:
        for key in [*given, *(overrides or {})]:
            prefix, _, name = key.rpartition(".")
            # a value other than the default (a saved scenario lists every key, at its default here)
            if prefix in ("plant.nominal", "plant.actual") and name in TWO_LINK_KEYS and cfg[key] != SCHEMA[key].default:
                raise ConfigError(
                    key,
                    f"is a key of the paper's two-link arm and does not apply with robot.urdf set (the URDF gives the links"
                    f"{'; use plant.actual.mass_scale or plant.actual.payload' if prefix == 'plant.actual' and name != 'g' else ''}"
                    f"{'; use robot.gravity' if name == 'g' else ''}); remove it",
                )
    if cfg["robot.urdf"] and "controller.design" not in written:
        cfg["controller.design"] = "auto"  # a URDF arm's default (the paper's arm: Table 1's gains are its design)
    auto = [k for k in DESIGNED if k not in written] if cfg["controller.design"] == "auto" else []
    for key in auto:  # sized for the arm before the checks (their values come from the design below)
        if SCHEMA[key].per_joint:
            cfg[key] = [cfg[key][0]] * (task_dim(cfg) if SCHEMA[key].per_axis else joint_count(cfg))
    _check_consistency(cfg)
    _designed(cfg, given, auto, overrides or {})
    return cfg


def _designed(cfg: dict[str, Any], given: dict[str, Any], auto: list[str], overrides: dict[str, Any]) -> None:
    """``controller.design = "auto"``: the keys ``auto`` (of :data:`anic.scenario.design.DESIGNED`, those the
    scenario does not set) from the nominal model (on the paper's two-link arm only when asked for)."""
    kept = [k for k in given.get("controller.designed", []) if k in DESIGNED and k not in overrides]  # a saved scenario's record
    if auto:
        values = design(cfg)
        for key in auto:
            cfg[key] = coerce(key, values[key])
    cfg["controller.designed"] = [k for k in DESIGNED if k in {*kept, *auto}]


#: per-axis keys that a single reference path reads (checked only when it is selected)
_PATH_OF = {"reference.circle.phase": "circle", "reference.lemniscate.offset": "lemniscate"}


def _check_sizes_per_joint(cfg: dict[str, Any]) -> None:
    chain = robot_chain(cfg)
    n = 2 if chain is None else chain.n
    arm = TWO_LINK if chain is None else f"the arm of {Path(cfg['robot.urdf']).name} up to {cfg['robot.end_effector']!r}"
    d = task_dim(cfg)
    if chain is not None and d > n:
        raise ConfigError(
            "robot.task_axes",
            f"the task has {d} coordinates but {arm} has only {n} joints, too few to move the end effector in all of them: "
            f"name at most {n} of x, y, z{' (or x, y, z, rx, ry, rz with 6 joints or more)' if n < 6 else ''}, "
            f"got {cfg['robot.task_axes']!r}",
        )
    pose = is_pose(cfg)
    nd = 3 if pose else d  # the wall's normal and a circle's centre live in position coordinates
    if cfg["environment.edge_t1"] and nd < 2:
        raise ConfigError(
            "environment.edge_t1", f"a surface that ends along t1 needs a task with a tangent; this one has {d} coordinate(s)"
        )
    for key, f in SCHEMA.items():
        count, per = (d, "task coordinate") if f.per_axis else (n, "joint")
        if f.per_joint and len(cfg[key]) != count and _PATH_OF.get(key, cfg["reference.path"]) == cfg["reference.path"]:
            hint = (
                f" (the schema's default, sized for the paper's two-link arm: write {count} numbers in the scenario, "
                f"or start it from a preset of a {n}-joint arm with `base = ...`, `anic presets`)"
                if cfg[key] == f.default
                else ""
            )
            raise ConfigError(key, f"must have {count} numbers, one per {per} of {arm}, got {len(cfg[key])}: {cfg[key]!r}{hint}")
    for key in ("controller.q_rest", "controller.K_null"):  # a redundant arm's posture (D30): n numbers, or empty (the default)
        if cfg[key] and len(cfg[key]) != n:
            raise ConfigError(key, f"must have {n} numbers, one per joint of {arm}, or be empty, got {len(cfg[key])}: {cfg[key]!r}")
    if chain is None:
        for key in ("robot.end_effector", "robot.task_axes"):
            if cfg[key]:
                raise ConfigError(key, f"applies to a URDF robot only; set robot.urdf too, or remove it, got {cfg[key]!r}")
    if chain is None and (cfg["plant.actual.mass_scale"] or cfg["plant.actual.payload"]):
        key = "plant.actual.mass_scale" if cfg["plant.actual.mass_scale"] else "plant.actual.payload"
        raise ConfigError(key, "applies to a URDF robot (robot.urdf); for the two-link arm set plant.actual.m1, m2")
    if cfg["plant.actual.mass_scale"] and len(cfg["plant.actual.mass_scale"]) != n:
        raise ConfigError(
            "plant.actual.mass_scale",
            f"must have {n} factors, one per moving link of {arm} (or be empty), got {cfg['plant.actual.mass_scale']!r}",
        )
    for key in ("environment.normal", "controller.normal_nominal"):
        normal = cfg[key]
        if normal and (len(normal) != nd or not math.hypot(*normal) > 1e-9):
            raise ConfigError(
                key,
                f"must be a nonzero vector of {nd} numbers (one per {'position' if pose else 'task'} axis) or empty, got {normal!r}",
            )
        if normal:  # a direction: stored at unit length, so that config.toml and `anic config` show the one used
            size = math.hypot(*normal)
            if size != 1.0:
                cfg[key] = [x / size for x in normal]
    if cfg["reference.path"] == "plane_circle":
        c = cfg["reference.plane_circle.center"]
        if len(c) != d and not (pose and len(c) == 3):
            raise ConfigError(
                "reference.plane_circle.center",
                f"must have {d} numbers, one per task axis{' (or 3: the orientation held at the initial one)' if pose else ''}, got {c!r}",
            )
        pn = cfg["reference.plane_circle.normal"]
        if nd == 3 and not math.hypot(*pn) > 1e-9:
            raise ConfigError("reference.plane_circle.normal", f"must be a nonzero vector of 3 numbers, got {pn!r}")
        if nd not in (2, 3):
            raise ConfigError("reference.path", f"plane_circle needs a 2-D, 3-D or pose task, the arm has {d} task axes")
    if cfg["reference.path"] == "csv":
        read_csv(cfg["reference.csv.file"], n)


def _check_consistency(cfg: dict[str, Any]) -> None:
    dt, T = cfg["simulation.dt"], cfg["simulation.duration"]
    if dt > T:
        raise ConfigError("simulation.dt", f"must be <= simulation.duration ({T} s), got {dt}")
    if T / dt > 5e7:
        raise ConfigError("simulation.dt", f"duration/dt = {T / dt:.3g} steps is too many (max 5e7)")
    if cfg["networks.center_max"] < cfg["networks.center_min"]:
        raise ConfigError(
            "networks.center_max", f"must be >= networks.center_min ({cfg['networks.center_min']}), got {cfg['networks.center_max']}"
        )
    _check_sizes_per_joint(cfg)
    _check_lists(cfg)
    check_scenario(cfg)


def _check_each(key: str, texts: list[str], parse, what: str) -> None:
    """Raise :class:`ConfigError` naming ``key`` for the first entry that ``parse`` refuses."""
    for text in texts:
        try:
            parse(text)
        except ConfigError as e:
            raise ConfigError(key, f"bad {what} {one_line(repr(text))}: {e.problem}, got {texts!r}") from None


def _check_lists(cfg: dict[str, Any]) -> None:
    """The entries of the mini-language keys (:mod:`anic.scenario.specs`) and the controller's observer."""
    _check_each("montecarlo.perturb", cfg["montecarlo.perturb"], parse_spec, "perturbation")
    _check_each("tune.keys", cfg["tune.keys"], parse_dimension, "tune key")
    try:
        parse_weights(cfg["tune.weights"])
    except ConfigError as e:
        raise ConfigError("tune.weights", f"{e.problem}, got {cfg['tune.weights']!r}") from None
    entry = CONTROLLERS[cfg["controller.kind"]]
    if entry.observer not in OBSERVERS:  # a registration naming an unknown observer: a bug of that registration
        raise ConfigError("controller.kind", f"{entry.name!r} names the observer {entry.observer!r}, which is not registered")


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return tomli_w.dumps({"v": v})[4:].strip()
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot render {v!r} as TOML")


def to_toml(cfg: dict[str, Any], version: str | None = None, comments: bool = True) -> str:
    """Render a full flat scenario as TOML, grouped by section, units in comments."""
    sections: dict[str, list[str]] = {}
    for key in SCHEMA:
        if key not in cfg:
            continue
        sect, _, name = key.rpartition(".")
        val = _toml_value(cfg[key])
        f = SCHEMA[key]
        line = f"{name} = {val}"
        if comments:
            designed = (
                "DESIGNED from the model (controller.design = auto, anic.scenario.design): "
                if key in cfg.get("controller.designed", ())
                else ""
            )
            line += f"  # [{f.unit}] {designed}{f.doc}"
        sections.setdefault(sect, []).append(line)
    head = []
    if version is not None:
        head.append(f'anic_version = "{version}"')
    out = "\n".join(head)
    for sect, lines in sections.items():
        out += f"\n\n[{sect}]\n" + "\n".join(lines)
    return out.lstrip("\n") + "\n"
