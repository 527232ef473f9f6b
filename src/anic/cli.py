"""The ``anic`` command: a thin layer over the Python API.

    anic run PRESET|FILE.toml [--out DIR] [--variant corrected|as_printed] [--set KEY=VALUE]... [--no-figures] [--csv]
             [--animate [PATH.gif|PATH.mp4]]
    anic config PRESET|FILE.toml [--variant ...] [--set KEY=VALUE]...
    anic compare PRESET|FILE.toml [--out DIR] [--only NAME,...] [--set KEY=VALUE]... [--no-figures]
    anic montecarlo PRESET|FILE.toml --runs N [--seed S] [--out DIR] [--perturb SPEC]... [--chunk K] [--batch W]
                    [--devices D] [--scheduler ADDRESS] [--set KEY=VALUE]... [--no-figures]
    anic tune PRESET|FILE.toml [--minutes M | --generations G] [--population P] [--draws K] [--heldout M]
              [--controller NAME] [--seed S] [--out DIR] [--devices D] [--set KEY=VALUE]... [--no-figures]
    anic report DIR [--out FILE.html]
    anic export PRESET|FILE.toml [--out DIR] [--prefix P] [--variant ...] [--set KEY=VALUE]...
    anic presets

``--report`` on run, compare, montecarlo and tune also writes DIR/report.html (:func:`anic.write_report`);
``--backend c`` runs their closed loops as C generated from the engine (:mod:`anic.cengine`).

Exit status: 0 success, 2 bad input (one line naming the key or the flag), 3 the run diverged (``run``),
4 the run did not regulate (``run``: a force error RMS in contact above ``simulation.force_err_fraction``
(0.2) of the desired force, a free-space position error RMS above ``simulation.position_err_max`` (0.05 m),
or an implausible voltage; metrics.json's ``not_regulating`` and ``regulation_problems``).
``compare``, ``montecarlo`` and ``tune`` exit 0 once they complete, also when some entries or runs diverged:
for them a divergence is a result, counted on stderr and in comparison.md / summary.json.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import jax

from ._setup import configure
from ._version import __version__
from .errors import AnicError, ArgumentError
from .export import export_c
from .report import write_report
from .results.montecarlo_report import summary_markdown
from .results.rundir import write
from .scenario.registry import CONTROLLERS
from .scenario.resolve import VARIANTS, parse_override, resolve, to_toml
from .scenario.schema import PRESETS
from .studies.compare import compare, select
from .studies.montecarlo import run_study
from .studies.single import run
from .studies.tune import tune

_PRESET_DOCS = {
    "case1": "Sec. 5.2 Case 1: circle, constant force F_d = 50 N (Figs. 1-7); declares the default Monte Carlo set",
    "case2": "Sec. 5.2 Case 2: circle, F_d = 50 + 20 sin(2t) N (Figs. 8-14)",
    "case3": "Sec. 5.2 Case 3: lemniscate (Eq. 87 reconstructed), larger disturbances (Figs. 15-21)",
    "case1_realistic": "Case 1 with +-48 V, a 2^16-count encoder, 0.5 N force noise and a one-sample delay (docs/realism.md)",
    "case1_payload": "Case 1 with an unknown 2 kg payload and link masses +-50 % off (docs/results.md)",
    "case1_stiff_wall": "Case 1 against a 20 kN/m wall (docs/results.md)",
    "case1_soft_wall": "Case 1 against a 500 N/m wall (docs/results.md)",
    "light_arm": "Case 1 on two uniform 1 kg rods (a URDF): the paper's gains diverge within 0.1 s; `anic tune light_arm` finds gains (docs/tuning.md)",
    "planar3": "Case 1 on a redundant planar 3-link arm (a URDF, a 2-D task): damped J+ and a null-space posture term (D30)",
    "puma3": "PUMA 560, three joints with gears and rotor inertia (URDF): a tilted circle across a table, pressing 20 N (docs/own-arm.md)",
    "panda": "Franka Emika Panda, 7 joints (a redundant arm, D30), the pose task on a table; drives assumed (docs/panda.md)",
    "puma6": "PUMA 560, all six joints, the pose task: puma3's table with the tool held pointing down (docs/own-arm.md)",
}


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no traceback
        self.exit(2, f"anic: error: {message}\n")


def _log(msg: str) -> None:
    print(f"anic: {msg}", file=sys.stderr, flush=True)


def enable_compilation_cache() -> None:
    """Persistent XLA cache (``$ANIC_CACHE_DIR`` or ~/.cache/anic/jax): repeated runs skip compiling."""
    d = os.environ.get("ANIC_CACHE_DIR", str(Path.home() / ".cache" / "anic" / "jax"))
    if d.lower() in ("", "0", "off", "none"):
        return
    jax.config.update("jax_compilation_cache_dir", d)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)


def _report(a, out: Path) -> None:
    """``--report``: the directory's HTML page (anic report)."""
    if getattr(a, "report", False):
        _log(f"wrote {write_report(out)} (open it in a browser; self-contained)")


def _overrides(items: list[str]) -> dict:
    return dict(parse_override(s) for s in items)


def _case_of(source: str) -> str | None:
    return source if source in PRESETS else None


def cmd_run(a) -> int:
    cfg = resolve(a.scenario, _overrides(a.set), a.variant)
    enable_compilation_cache()
    name = Path(a.scenario).stem
    out = Path(a.out) if a.out else Path("out") / (name if not a.variant or a.variant == "corrected" else f"{name}_{a.variant}")
    if out.exists() and not out.is_dir():
        raise ArgumentError("--out", f"{str(out)!r} exists and is not a directory")
    animation = None
    if a.animate is not None:  # checked before the run: a bad suffix, or .mp4 without ffmpeg
        from .results.animate import check_path  # matplotlib: only when an animation is asked for

        try:
            animation = check_path(a.animate if a.animate else out / "animation.gif")
        except ValueError as e:
            raise ArgumentError("--animate", str(e)) from None
    res = run(config=cfg, log=_log, backend=a.backend)
    write(res, out, figures=not a.no_figures, case=_case_of(a.scenario), log=_log, animation=animation, csv=a.csv, name=name)
    _report(a, out)
    m = res.metrics
    keys = [
        "rms_pos_err_free_m",
        "rms_force_err_contact_N",
        "max_abs_force_err_contact_N",
        "peak_contact_force_N",
        "rms_vel_obs_err_rad_s",
        "rms_current_obs_err_A",
        "max_abs_voltage_V",
        "wall_time_s",
        "compile_time_s",
    ]
    print(json.dumps({k: m[k] for k in keys}, indent=2))
    _log(
        f"wrote {out}/ (metrics.json, config.toml, timeseries.parquet, weights.npz{', timeseries.csv' if a.csv else ''}"
        f"{', figures/' if not a.no_figures else ''})" + (f" and {animation}" if animation else "")
    )
    if m["diverged"]:
        _log(f"the run DIVERGED at t = {m['diverged_at_s']:.3f} s ({res.variant} variant); data up to then is in {out}/")
        return 3
    if m["not_regulating"]:
        _log(f"the run did NOT REGULATE: {'; '.join(m['regulation_problems'])} (metrics.json: not_regulating)")
        return 4
    return 0


def cmd_compare(a) -> int:
    overrides = _overrides(a.set)
    resolve(a.scenario, overrides)  # validate before anything is written
    select(a.only)
    enable_compilation_cache()
    out = Path(a.out) if a.out else Path("out") / f"compare_{Path(a.scenario).stem}"
    if out.exists() and not out.is_dir():
        raise ArgumentError("--out", f"{str(out)!r} exists and is not a directory")
    results = compare(
        a.scenario, overrides, only=a.only, out=out, figures=not a.no_figures, case=_case_of(a.scenario), log=_log, backend=a.backend
    )
    print((out / "comparison.md").read_text())
    _report(a, out)
    _log(f"wrote {out}/ (comparison.md, comparison.csv, figures/, one run directory per entry)")
    n_div = sum(r.metrics["diverged"] for r in results.values())
    if n_div:
        _log(f"{n_div} of {len(results)} entries diverged (see the diverged column)")
    bad = [n for n, r in results.items() if r.metrics["not_regulating"] and not r.metrics["diverged"]]
    if bad:
        _log(f"{len(bad)} of {len(results)} entries do NOT REGULATE ({', '.join(bad)}; their metrics.json say why)")
    return 0


def cmd_montecarlo(a) -> int:
    overrides = _overrides(a.set)
    if a.seed is not None:
        overrides["montecarlo.seed"] = a.seed
    if a.devices is None:
        a.devices = 1 if a.scheduler else 2
    _host_devices(a.devices)
    resolve(a.scenario, overrides, a.variant)  # validate before anything is written
    enable_compilation_cache()
    out = Path(a.out) if a.out else Path("out") / f"montecarlo_{Path(a.scenario).stem}"
    summary = run_study(
        a.scenario,
        overrides,
        runs=a.runs,
        out=out,
        perturb=a.perturb,
        chunk=a.chunk,
        batch=a.batch,
        variant=a.variant,
        scheduler=a.scheduler,
        figures=not a.no_figures,
        devices=a.devices,
        log=_log,
        backend=a.backend,
    )
    sys.stdout.write(summary_markdown(summary))
    _report(a, out)
    _log(f"wrote {out}/ (runs.parquet, runs.csv, summary.json, summary.md, config.toml{', figures/' if not a.no_figures else ''}, chunks/)")
    return 0


def _host_devices(devices: int) -> None:
    """CPU devices for the batch split; read when JAX creates its CPU client (nothing has run yet:
    call before resolve, whose checks of a URDF arm run JAX). Put first: XLA stops reading flags
    at a token it does not know."""
    if devices > 1 and "xla_force_host_platform_device_count" not in os.environ.get("XLA_FLAGS", ""):
        os.environ["XLA_FLAGS"] = (f"--xla_force_host_platform_device_count={devices} " + os.environ.get("XLA_FLAGS", "")).strip()


def cmd_tune(a) -> int:
    if a.devices < 1:
        raise ArgumentError("--devices", f"must be an integer >= 1, got {a.devices}")
    _host_devices(a.devices)
    overrides = _overrides(a.set)
    resolve(a.scenario, overrides)  # validate before anything is written
    enable_compilation_cache()
    out = Path(a.out) if a.out else Path("out") / (f"tune_{Path(a.scenario).stem}" + (f"_{a.controller}" if a.controller else ""))
    tune(
        a.scenario,
        overrides,
        out=out,
        controller=a.controller,
        minutes=a.minutes,
        generations=a.generations,
        population=a.population,
        draws=a.draws,
        heldout=a.heldout,
        seed=a.seed,
        devices=a.devices,
        figures=not a.no_figures,
        log=_log,
        backend=a.backend,
    )
    sys.stdout.write((out / "report.md").read_text())
    _report(a, out)
    _log(
        f"wrote {out}/ (tuned.toml, report.md, history.parquet, tune.json{', convergence.png' if not a.no_figures else ''}); "
        f"run the result with: anic run {out / 'tuned.toml'}"
    )
    return 0


def cmd_config(a) -> int:
    cfg = resolve(a.scenario, _overrides(a.set), a.variant)
    sys.stdout.write(to_toml(cfg, version=__version__))
    return 0


def cmd_export(a) -> int:
    out = Path(a.out or f"out/export_{Path(a.scenario).stem}")
    export_c(a.scenario, out, prefix=a.prefix, overrides=_overrides(a.set), variant=a.variant)
    _log(f"wrote {out}/{a.prefix}.h, {a.prefix}.c, {a.prefix}.hpp, bench.c, Makefile, README.md, scenario.toml (`make -C {out}` builds it)")
    return 0


def _args_export(ex: argparse.ArgumentParser) -> None:
    scenario_args(ex)
    ex.add_argument("--out", help="output directory (default: out/export_<scenario>)")
    ex.add_argument("--prefix", default="anic", help="name of the files and the C functions: P.h, P_step (default anic)")


def cmd_report(a) -> int:
    path = write_report(a.dir, a.out)
    _log(f"wrote {path} (open it in a browser; self-contained)")
    return 0


def _args_report(rp: argparse.ArgumentParser) -> None:
    rp.add_argument("dir", metavar="DIR", help="a directory written by anic run, compare, montecarlo or tune")
    rp.add_argument("--out", metavar="FILE.html", help="where to write the page (default DIR/report.html)")


def _output_flags(sp: argparse.ArgumentParser) -> None:
    sp.add_argument("--report", action="store_true", help="also write OUT/report.html, one self-contained page of the result")
    sp.add_argument(
        "--backend",
        choices=["jax", "c"],
        default="jax",
        help="the engine: jax (XLA, the reference; default) or c (the same loop generated as C and compiled with the "
        "machine's C compiler: faster, equal to rounding; docs/performance.md)",
    )


def cmd_presets(a) -> int:
    for p in PRESETS:
        print(f"{p:{max(map(len, PRESETS))}s}  {_PRESET_DOCS[p]}")
    return 0


def scenario_args(sp: argparse.ArgumentParser, *, variant: bool = True) -> None:
    """The arguments every scenario command takes: SCENARIO, --set (and --variant)."""
    sp.add_argument("scenario", help="preset name (see `anic presets`) or path to a scenario .toml")
    if variant:
        sp.add_argument(
            "--variant",
            choices=list(VARIANTS),
            default=None,
            help="corrected (default: all fixes of docs/paper-deviations.md), as_printed, or a release's scheme: "
            "0.5 (its contact law, D25), 0.2 (its settings)",
        )
    sp.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario key, e.g. --set environment.x_e=1.2 (repeatable)",
    )


def _args_run(r: argparse.ArgumentParser) -> None:
    scenario_args(r)
    _output_flags(r)
    r.add_argument("--out", help="output directory (default: out/<scenario>)")
    r.add_argument("--no-figures", action="store_true", help="skip the figures")
    r.add_argument(
        "--csv", action="store_true", help="also write timeseries.csv (the time series as text; timeseries.parquet is always written)"
    )
    r.add_argument(
        "--animate",
        nargs="?",
        const="",
        default=None,
        metavar="PATH",
        help="also write an animation of the arm, the wall, the reference and the contact force: "
        "PATH.gif (Pillow) or PATH.mp4 (needs ffmpeg), relative to the current directory; without PATH, "
        "OUT/animation.gif",
    )


def _args_compare(cp: argparse.ArgumentParser) -> None:
    scenario_args(cp, variant=False)
    _output_flags(cp)
    cp.add_argument("--only", metavar="NAME,...", help="comma-separated entries (default: all; see docs/results.md)")
    cp.add_argument("--out", help="output directory (default: out/compare_<scenario>)")
    cp.add_argument("--no-figures", action="store_true", help="skip the per-entry figure sets (overlays are still drawn)")


def _args_montecarlo(mc: argparse.ArgumentParser) -> None:
    scenario_args(mc)
    _output_flags(mc)
    mc.add_argument("--runs", type=int, required=True, metavar="N", help="number of runs")
    mc.add_argument("--seed", type=int, default=None, metavar="S", help="seed of the study (default: montecarlo.seed, 0)")
    mc.add_argument("--out", help="study directory (default: out/montecarlo_<scenario>); rerun with the same one to resume")
    mc.add_argument(
        "--perturb",
        action="append",
        default=[],
        metavar="SPEC",
        help="KEY*=DIST (relative), KEY+=DIST (offset) or KEY=DIST (set); DIST uniform(lo, hi), normal(mean, std) "
        "or normal(mean, std, lo, hi); added to montecarlo.perturb (repeatable)",
    )
    mc.add_argument("--chunk", type=int, default=64, metavar="K", help="runs per saved chunk / Dask task (default 64)")
    mc.add_argument(
        "--batch",
        type=int,
        default=32,
        metavar="W",
        help="lanes per compiled batch (default 32, at most --runs); results depend on it, not on --chunk",
    )
    mc.add_argument(
        "--devices",
        type=int,
        default=None,
        metavar="D",
        help="split each call over D local devices (CPU: D host devices), D groups of W lanes at once; "
        "use --chunk >= D*W; part of the study definition, like --batch (default 2, both cores of a "
        "2-core machine; 1 with --scheduler, whose workers start JAX themselves; docs/montecarlo.md)",
    )
    mc.add_argument("--scheduler", metavar="ADDRESS", help="run the chunks on this Dask distributed scheduler (tcp://host:port)")
    mc.add_argument("--no-figures", action="store_true", help="skip figures/")


def _args_tune(tu: argparse.ArgumentParser) -> None:
    tu.add_argument("scenario", help="preset name or path to a scenario .toml (its [tune] table and montecarlo.perturb are used)")
    _output_flags(tu)
    tu.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="override a scenario key, e.g. --set tune.quantile=0.5 (repeatable)"
    )
    budget = tu.add_mutually_exclusive_group()
    budget.add_argument("--minutes", type=float, default=None, metavar="M", help="time budget of this invocation (default 10)")
    budget.add_argument(
        "--generations", type=int, default=None, metavar="G", help="stop after G generations in all (reproducible: same seed, same result)"
    )
    tu.add_argument("--population", type=int, default=None, metavar="P", help="candidates per generation (default tune.population, 16)")
    tu.add_argument("--draws", type=int, default=None, metavar="K", help="training draws per candidate (default tune.draws, 8)")
    tu.add_argument("--heldout", type=int, default=None, metavar="M", help="held-out draws of the report (default tune.heldout, 64)")
    tu.add_argument(
        "--controller",
        default=None,
        choices=list(CONTROLLERS),
        help="the closed loop to tune (default: the scenario's controller.kind, anic)",
    )
    tu.add_argument("--seed", type=int, default=None, metavar="S", help="seed of the search and the draws (default tune.seed, 0)")
    tu.add_argument("--out", help="output directory (default: out/tune_<scenario>[_<controller>]); rerun with the same one to resume")
    tu.add_argument(
        "--devices",
        type=int,
        default=2,
        metavar="D",
        help="split each generation's batch over D host devices (default 2, both cores of a 2-core machine); part of the definition",
    )
    tu.add_argument("--no-figures", action="store_true", help="skip convergence.png")


@dataclass(frozen=True)
class Command:
    """A subcommand: its one-line help, a function adding its arguments, and the function that runs it
    (``func(args) -> exit status``). A new study is a module of :mod:`anic.studies` and an entry here."""

    help: str
    arguments: Callable[[argparse.ArgumentParser], None]
    func: Callable[[argparse.Namespace], int]


#: The subcommands, in the order ``anic --help`` lists them.
COMMANDS: dict[str, Command] = {
    "run": Command("simulate a scenario and write a run directory", _args_run, cmd_run),
    "compare": Command("run several controllers/ablations on the same scenario and tabulate them", _args_compare, cmd_compare),
    "montecarlo": Command(
        "Monte Carlo robustness study: N perturbed runs, batched and resumable (docs/montecarlo.md)", _args_montecarlo, cmd_montecarlo
    ),
    "tune": Command(
        "CMA-ES search of a controller's gains over Monte Carlo draws; writes tuned.toml (docs/tuning.md)", _args_tune, cmd_tune
    ),
    "config": Command("print the fully resolved scenario as TOML (every key, units in comments)", scenario_args, cmd_config),
    "report": Command("write one self-contained HTML page of a run, comparison, study or tuning directory", _args_report, cmd_report),
    "export": Command(
        "write the real-time controller as C99 (+ a C++ wrapper, a benchmark, a Makefile) for a robot's loop (docs/realtime.md)",
        _args_export,
        cmd_export,
    ),
    "presets": Command("list the presets", lambda sp: None, cmd_presets),
}


def parser() -> argparse.ArgumentParser:
    p = _Parser(prog="anic", description="Observer-based adaptive neural impedance control of electrically driven robot manipulators.")
    p.add_argument("--version", action="version", version=f"anic {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, c in COMMANDS.items():
        sp = sub.add_parser(name, help=c.help)
        c.arguments(sp)
        sp.set_defaults(func=c.func)
    return p


def main(argv: list[str] | None = None) -> int:
    a = parser().parse_args(argv)
    configure()
    try:
        return a.func(a)
    except AnicError as e:
        print(f"anic: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
