"""Measure the mutation score of anic's core modules against the fast unit tests (tests/unit).

    python tools/mutation.py                      # every core module, 2 workers (~40 min on 2 cores)
    python tools/mutation.py --modules rbf,motor  # a subset (the others keep their last results)
    python tools/mutation.py --examples           # plant the bugs issue 9 lists; each must fail tests/unit
    python tools/mutation.py --report-only        # rewrite docs/testing.md from docs/mutation-results.json

Tool: cosmic-ray (PyPI ``cosmic-ray``). It mutates the source file on disk and runs the test
command in a fresh process for every mutant, so each mutant is traced and compiled by JAX anew.
Tools that switch mutants inside one process or fork a warmed-up one (mutmut 3's trampolines and
``os.fork``) would reuse XLA executables compiled from the unmutated code and fork a
multithreaded runtime: mutants inside jitted code would falsely survive or hang.

Each module is tested by the unit-test files that cover it (MODULES below), with ``pytest -x``.
Two workers run in two scratch copies of the tree (PYTHONPATH points at the copy's src/), so
they never see each other's mutants. Operators (OPERATORS below, docs/testing.md says why):
arithmetic one replacement per operator (+ <-> -, * <-> /, ** -> *), comparisons boundary and
negation, unary minus removed, booleans swapped, ``not`` added and removed, numbers +-1,
exception types replaced, decorators removed, loops run zero times, break <-> continue.

Results go to docs/mutation-results.json (every mutant: module, line, operator, outcome, diff)
and the report to docs/testing.md, between the markers ``<!-- mutation:begin -->`` and
``<!-- mutation:end -->``. Surviving mutants are matched (module, operator, source line) with
the reasons in tools/mutation_survivors.toml; one without a reason is reported as UNEXPLAINED.
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "mutation-results.json"
REPORT = ROOT / "docs" / "testing.md"
REASONS = ROOT / "tools" / "mutation_survivors.toml"
BEGIN, END = "<!-- mutation:begin -->", "<!-- mutation:end -->"
EX_BEGIN, EX_END = "<!-- examples:begin -->", "<!-- examples:end -->"

U = "tests/unit/"
#: module -> the unit-test files that cover it
MODULES: dict[str, list[str]] = {
    "controller": [U + "test_controller_step.py", U + "test_force_loop.py"],
    "law_stiffness": [U + "test_controller_step.py"],
    "law_robust": [U + "test_force_loop.py"],
    "observer": [U + "test_observer_rates.py"],
    "plant": [U + "test_plant_rhs.py"],
    "motor": [U + "test_plant_rhs.py"],
    "contact": [U + "test_contact_rbf.py", U + "test_plant_rhs.py"],
    "contact_mode": [U + "test_contact_rbf.py", U + "test_controller_step.py"],
    "rbf": [U + "test_contact_rbf.py"],
    "metrics": [U + "test_metric_windows.py"],
    "sensors": [U + "test_sensors_actuators.py", U + "test_plant_rhs.py"],
    "perturb": [U + "test_sampling.py", U + "test_perturb_specs.py"],
    "baselines": [U + "test_baseline_blocks.py"],
}

#: module -> its file under src/anic (docs/architecture.md draws the floors)
FILES = {
    "controller": "control/controller.py",
    "law_stiffness": "control/laws/stiffness.py",
    "law_robust": "control/laws/robust.py",
    "observer": "control/observer.py",
    "rbf": "control/rbf.py",
    "baselines": "control/baselines/common.py",
    "contact_mode": "control/contact_mode.py",
    "plant": "world/plant.py",
    "motor": "world/motor.py",
    "contact": "world/contact/kelvin_voigt.py",
    "sensors": "world/sensors.py",
    "perturb": "scenario/specs.py",
    "metrics": "metrics.py",
    "figures": "results/figures.py",
}


def _file(module: str) -> str:
    return FILES[module]


_ARITH = ("Add", "Sub", "Mul", "Div", "FloorDiv", "Mod", "Pow", "RShift", "LShift", "BitOr", "BitAnd", "BitXor")
#: the one replacement kept per binary operator (PIT's "math" mutator)
_BINARY_KEEP = {"Add": "Sub", "Sub": "Add", "Mul": "Div", "Div": "Mul", "Pow": "Mul", "FloorDiv": "Div", "Mod": "Mul"}
#: comparison boundary and negation (PIT's "conditionals boundary" and "negate conditionals")
_COMPARE_KEEP = {
    "Lt": ("LtE", "GtE"),
    "LtE": ("Lt", "Gt"),
    "Gt": ("GtE", "LtE"),
    "GtE": ("Gt", "Lt"),
    "Eq": ("NotEq",),
    "NotEq": ("Eq",),
    "Is": ("IsNot",),
    "IsNot": ("Is",),
}
_COMPARE = ("Eq", "NotEq", "Lt", "LtE", "Gt", "GtE", "Is", "IsNot")


def excluded_operators() -> list[str]:
    """Regexes of the cosmic-ray operators left out (full names)."""
    out = []
    for a in _ARITH:
        for b in _ARITH:
            if a != b and _BINARY_KEEP.get(a) != b:
                out.append(f"core/ReplaceBinaryOperator_{a}_{b}$")
    for a in _COMPARE:
        for b in _COMPARE:
            if a != b and b not in _COMPARE_KEEP.get(a, ()):
                out.append(f"core/ReplaceComparisonOperator_{a}_{b}$")
    # unary: keep "drop the minus" (USub -> UAdd) and "drop a not"; the rest raise TypeError on floats
    out += [
        "core/ReplaceUnaryOperator_USub_(Invert|Not)$",
        "core/ReplaceUnaryOperator_Delete_USub$",
        "core/ReplaceUnaryOperator_UAdd_.*$",
        "core/ReplaceUnaryOperator_Invert_.*$",
        "core/ReplaceUnaryOperator_Delete_Invert$",
    ]
    return out


def _test_cmd(module: str) -> list[str]:
    return [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *MODULES[module]]


def _config(module: str, timeout: float) -> str:
    cmd = shlex.join(_test_cmd(module))
    excl = ", ".join(json.dumps(e) for e in excluded_operators())
    return (
        f'[cosmic-ray]\nmodule-path = "src/anic/{_file(module)}"\ntimeout = {timeout}\nexcluded-modules = []\n'
        f'test-command = {json.dumps(cmd)}\n\n[cosmic-ray.distributor]\nname = "local"\n\n'
        f"[cosmic-ray.filters.operators-filter]\nexclude-operators = [{excl}]\n"
    )


def _copy_tree(dst: Path) -> None:
    for name in ("src", "tests", "docs"):
        shutil.copytree(ROOT / name, dst / name, ignore=shutil.ignore_patterns("__pycache__", "*.png", "compare", "figures"))
    shutil.copy(ROOT / "pyproject.toml", dst / "pyproject.toml")


def _env(copy: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(copy / "src") + os.pathsep + env.get("PYTHONPATH", "")
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    env.setdefault("JAX_PLATFORMS", "cpu")
    return env


def _run(cmd: list[str], cwd: Path, env: dict) -> str:
    r = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}")
    return r.stdout


def _bin(name: str) -> str:
    return str(Path(sys.executable).with_name(name))


def run_module(module: str, copy: Path, timeout: float, log) -> list[dict]:
    env = _env(copy)
    where = _run([sys.executable, "-c", "import anic, sys; sys.stdout.write(anic.__file__)"], copy, env)
    if not where.startswith(str(copy)):
        raise RuntimeError(f"the scratch copy imports anic from {where}, not from {copy}/src")
    work = copy / ".mutation"
    work.mkdir(exist_ok=True)
    cfg, db = work / f"{module}.toml", work / f"{module}.sqlite"
    db.unlink(missing_ok=True)
    cfg.write_text(_config(module, timeout))
    _run([_bin("cosmic-ray"), "init", str(cfg), str(db)], copy, env)
    _run([_bin("cr-filter-operators"), str(db), str(cfg)], copy, env)
    _run([_bin("cr-filter-pragma"), str(db)], copy, env)
    base = subprocess.run(_test_cmd(module), cwd=copy, env=env, capture_output=True, text=True)
    if base.returncode != 0:
        raise RuntimeError(f"the unmutated tests of {module} fail:\n{base.stdout[-3000:]}")
    t0 = time.time()
    _run([_bin("cosmic-ray"), "exec", str(cfg), str(db)], copy, env)
    rows = []
    for line in _run([_bin("cosmic-ray"), "dump", str(db)], copy, env).splitlines():
        item, res = json.loads(line)
        if res is None:
            continue
        mu = item["mutations"][0]
        if res["worker_outcome"] == "skipped":
            continue
        rows.append(_row(module, mu, res))
    log(f"{module}: {len(rows)} mutants in {time.time() - t0:.0f} s, {sum(r['outcome'] == 'survived' for r in rows)} survived")
    return rows


def _row(module: str, mu: dict, res: dict) -> dict:
    diff = res.get("diff") or ""
    minus = [ln[1:] for ln in diff.splitlines() if ln.startswith("-") and not ln.startswith("---")]
    plus = [ln[1:] for ln in diff.splitlines() if ln.startswith("+") and not ln.startswith("+++")]
    if res["worker_outcome"] == "normal":
        outcome = {"killed": "killed", "survived": "survived", "incompetent": "incompetent"}[res["test_outcome"]]
        if outcome == "killed" and res.get("output") == "timeout":
            outcome = "timeout"
    else:
        outcome = res["worker_outcome"]  # no-test / exception
    return {
        "module": module,
        "line": mu["start_pos"][0],
        "operator": mu["operator_name"].removeprefix("core/"),
        "occurrence": mu["occurrence"],
        "outcome": outcome,
        "source": minus[0].strip() if minus else "",
        "mutated": plus[0].strip() if plus else "",
    }


def run_all(modules: list[str], workers: int, timeout: float, log) -> list[dict]:
    tmp = Path(tempfile.mkdtemp(prefix="anic-mutation-"))
    copies = []
    for w in range(workers):
        c = tmp / f"w{w}"
        c.mkdir()
        _copy_tree(c)
        copies.append(c)
    todo: queue.Queue = queue.Queue()
    for m in modules:
        todo.put(m)
    rows: list[dict] = []
    errors: list[BaseException] = []
    lock = threading.Lock()

    def worker(copy: Path):
        while True:
            try:
                m = todo.get_nowait()
            except queue.Empty:
                return
            try:
                r = run_module(m, copy, timeout, log)
            except BaseException as e:  # reported after the others finish
                errors.append(e)
                return
            with lock:
                rows.extend(r)

    threads = [threading.Thread(target=worker, args=(c,)) for c in copies]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    shutil.rmtree(tmp, ignore_errors=True)
    if errors:
        raise errors[0]
    return rows


# --------------------------------------------------------------------------- the examples

#: Bugs a reviewer planted in 0.2.0 that its suite missed (issue 9): (what, file, original, planted).
EXAMPLES = [
    ("W2 law driven by ẑ1 instead of ẑ2", "controller", "dW2 = -p.k_W2 * (jnp.outer(phi2, z2)", "dW2 = -p.k_W2 * (jnp.outer(phi2, z1)"),
    ("coupling term of Eq. 64 multiplied by 0", "controller", "coupling = p.K_T * (Jinv @ z1)", "coupling = 0 * p.K_T * (Jinv @ z1)"),
    ("W1 law's sign flipped", "controller", "dW1 = p.k_W1 * (", "dW1 = -p.k_W1 * ("),
    ("Coulomb friction x1.2", "plant", "p.coulomb * jnp.tanh", "1.2 * p.coulomb * jnp.tanh"),
    (
        "voltage disturbance u_e removed",
        "plant",
        "current_rate(p.motor, i, dq, u, p.disturbance.voltage(t))",
        "current_rate(p.motor, i, dq, u)",
    ),
    ("every spec of a run drawing from one stream", "perturb", "rng = _rng(seed, i, j)", "rng = _rng(seed, i)"),
    ("free-space metric window from 3 s instead of 2 s", "metrics", "FREE_AFTER_S = 2.0", "FREE_AFTER_S = 3.0"),
    ("observer metric window from 0.5 s instead of 1 s", "metrics", "OBSERVER_AFTER_S = 1.0", "OBSERVER_AFTER_S = 0.5"),
    ("contact entered without F_e > 0", "contact_mode", "press = (F_e[0] > 0) & beyond", "press = beyond"),
    ("force-ramp time constant doubled", "controller", "jnp.exp(-dt / p.tau_force)", "jnp.exp(-dt / (2 * p.tau_force))"),
    (
        "figure plots ref - observed as ref - actual",
        "figures",
        "e_act = sig[ref][:, j] - sig[act][:, j]",
        "e_act = sig[ref][:, j] - sig[obs][:, j]",
    ),
    ("baseline current-loop gain 2 ω L + R", "baselines", "2.0 * bandwidth * motor.L - motor.R", "2.0 * bandwidth * motor.L + motor.R"),
    (
        "observer input scales of velocity and current swapped",
        "observer",
        "INPUT_SCALES = (jnp.pi, 2.0, 10.0)",
        "INPUT_SCALES = (jnp.pi, 10.0, 2.0)",
    ),
]


def run_examples(log) -> list[dict]:
    """Plant each example in a scratch copy and run the fast unit tests: each must fail."""
    tmp = Path(tempfile.mkdtemp(prefix="anic-examples-"))
    _copy_tree(tmp)
    env = _env(tmp)
    out = []
    for what, mod, old, new in EXAMPLES:
        path = tmp / "src" / "anic" / _file(mod)
        text = path.read_text()
        if text.count(old) != 1:
            raise RuntimeError(f"example {what!r}: {old!r} occurs {text.count(old)} times in {mod}.py")
        path.write_text(text.replace(old, new))
        try:
            r = subprocess.run(
                [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "tests/unit"],
                cwd=tmp,
                env=env,
                capture_output=True,
                text=True,
            )
        finally:
            path.write_text(text)
        failed = [ln.split(" ")[1] for ln in r.stdout.splitlines() if ln.startswith("FAILED ")]
        out.append({"example": what, "module": mod, "caught": r.returncode != 0, "by": failed[0] if failed else ""})
        log(f"{what}: {'caught by ' + out[-1]['by'] if r.returncode else 'NOT CAUGHT'}")
    shutil.rmtree(tmp, ignore_errors=True)
    return out


def examples_report(rows: list[dict]) -> str:
    lines = ["| planted bug | module | caught by (first failing unit test) |", "|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['example']} | `{r['module']}` | {('`' + r['by'] + '`') if r['caught'] else '**not caught**'} |")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- the report


def load_reasons() -> list[dict]:
    if not REASONS.exists():
        return []
    return tomllib.loads(REASONS.read_text()).get("survivor", [])


def reason_of(row: dict, reasons: list[dict]) -> str | None:
    for r in reasons:
        if (
            r["module"] == row["module"]
            and re.fullmatch(r.get("operator", ".*"), row["operator"])
            and r["source"].strip() == row["source"]
            and r.get("mutated", row["mutated"]).strip() == row["mutated"]
        ):
            return r["reason"]
    return None


def report(rows: list[dict]) -> str:
    reasons = load_reasons()
    mods = [m for m in MODULES if any(r["module"] == m for r in rows)]
    lines = ["| module | mutants | killed | timed out | survived | score |", "|---|---|---|---|---|---|"]
    tot = dict(n=0, k=0, t=0, s=0)
    for m in mods:
        rs = [r for r in rows if r["module"] == m and r["outcome"] in ("killed", "timeout", "survived")]
        k = sum(r["outcome"] == "killed" for r in rs)
        t = sum(r["outcome"] == "timeout" for r in rs)
        s = sum(r["outcome"] == "survived" for r in rs)
        tot = dict(n=tot["n"] + len(rs), k=tot["k"] + k, t=tot["t"] + t, s=tot["s"] + s)
        lines.append(f"| `{m}` | {len(rs)} | {k} | {t} | {s} | {100 * (k + t) / max(len(rs), 1):.1f} % |")
    lines.append(
        f"| **all** | {tot['n']} | {tot['k']} | {tot['t']} | {tot['s']} | **{100 * (tot['k'] + tot['t']) / max(tot['n'], 1):.1f} %** |"
    )
    other = [r for r in rows if r["outcome"] not in ("killed", "timeout", "survived")]
    if other:
        lines.append("")
        lines.append(f"Not counted: {len(other)} mutants that could not be tested ({', '.join(sorted({r['outcome'] for r in other}))}).")
    lines += ["", "### Surviving mutants", "", "| module:line | operator | mutation | why it survives |", "|---|---|---|---|"]
    unexplained = 0
    for r in sorted((r for r in rows if r["outcome"] == "survived"), key=lambda r: (list(MODULES).index(r["module"]), r["line"])):
        why = reason_of(r, reasons)
        if why is None:
            unexplained += 1
            why = "UNEXPLAINED"
        src = r["source"].replace("|", "\\|")
        mut = r["mutated"].replace("|", "\\|")
        lines.append(f"| `{r['module']}:{r['line']}` | {r['operator']} | `{src}` → `{mut}` | {why} |")
    if unexplained:
        lines += ["", f"**{unexplained} surviving mutants have no recorded reason** (tools/mutation_survivors.toml)."]
    return "\n".join(lines) + "\n"


def _replace_between(text: str, begin: str, end: str, body: str) -> str:
    if begin not in text or end not in text:
        raise SystemExit(f"{REPORT} lacks the markers {begin} / {end}")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    return head + begin + "\n" + body + end + tail


def write_report(rows: list[dict], examples: list[dict] | None) -> None:
    text = _replace_between(REPORT.read_text(), BEGIN, END, report(rows))
    if examples is not None:
        text = _replace_between(text, EX_BEGIN, EX_END, examples_report(examples))
    REPORT.write_text(text)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--modules", help=f"comma-separated subset of {','.join(MODULES)} (default: all)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--timeout", type=float, default=120.0, help="seconds per mutant before it counts as killed (timeout)")
    p.add_argument("--report-only", action="store_true")
    p.add_argument("--examples", action="store_true", help="only plant the issue's example bugs (each must fail the unit tests)")
    a = p.parse_args(argv)
    log = lambda s: print(f"mutation: {s}", file=sys.stderr, flush=True)  # noqa: E731
    data = json.loads(RESULTS.read_text()) if RESULTS.exists() else {}
    if isinstance(data, list):  # the first layout: the mutants alone
        data = {"mutants": data}
    old, examples = data.get("mutants", []), data.get("examples")
    if a.examples:
        examples = run_examples(log)
    elif not a.report_only:
        modules = a.modules.split(",") if a.modules else list(MODULES)
        bad = [m for m in modules if m not in MODULES]
        if bad:
            p.error(f"unknown module(s) {', '.join(bad)}; expected some of {', '.join(MODULES)}")
        rows = run_all(modules, a.workers, a.timeout, log)
        old = [r for r in old if r["module"] not in modules] + rows
        old.sort(key=lambda r: (list(MODULES).index(r["module"]), r["line"], r["operator"], r["occurrence"]))
    RESULTS.write_text(json.dumps({"mutants": old, "examples": examples}, indent=1, ensure_ascii=False) + "\n")
    write_report(old, examples)
    print(report(old))
    return 0 if all(e["caught"] for e in examples or []) else 1


if __name__ == "__main__":
    sys.exit(main())
