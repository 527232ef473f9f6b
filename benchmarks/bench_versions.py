"""This tree against another source tree (e.g. the 0.5.0 release), side by side on one machine.

    git archive v0.5.0 src | tar -x -C /tmp/anic050        # or any checkout's src/
    python benchmarks/bench_versions.py --other /tmp/anic050/src [--reps 5]

Each measurement runs in a fresh process (``PYTHONPATH`` set to one tree's ``src``), alternating the
two trees rep by rep so that both see the same machine load; the table gives the median and the
minimum over the reps. Measured, with the public API both trees share:

- ``case1``: one 50 s Case 1 run, ``anic.simulate`` after compilation (what ``anic run`` times);
- ``puma3``: the same for the PUMA 560 preset (three joints, URDF);
- ``study``: a 64-run Monte Carlo study of Case 1's declared perturbation set, 50 s each, batch 32 on
  one device (``run_study``, warmed up by one 32-run study of the same shapes first);
- ``kernels``, ``kernels_05``: the compiled Case 1 program's instructions outside XLA's fusions (each one
  kernel launch or a copy: what one sample's CPU cost scales with, docs/performance.md), under the default
  contact law and under the 0.5 scheme's (``controller.force_law = "stiffness"``; in a tree before 0.10
  ``fixes.robust_force_loop = fixes.force_mode_rule = false``); a count, not seconds, the same every rep.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parents[1] / "src"

CHILD = r"""
import json, re, sys, tempfile, time
import jax
import anic
from anic.studies import montecarlo as mc
what = sys.argv[1]
out = {}
if what.startswith("kernels"):
    from anic import engine
    ov = {"simulation.duration": 1.0}
    if what == "kernels_05":
        ov.update({"controller.force_law": "stiffness"} if "FORCE_LAWS" in dir(anic) else {"fixes.robust_force_loop": False, "fixes.force_mode_rule": False})
    fn, _ = engine.compiled(anic.build(anic.resolve("case1", ov)))
    n = 0
    for comp in re.split(r"\n(?=\S)", fn.as_text()):
        head = comp.split("\n", 1)[0]
        if "fused" in head or head.startswith("HloModule"):
            continue
        n += sum(1 for line in comp.split("\n")[1:] if re.match(r"\s+(ROOT )?%\S+ = ", line)
                 and not re.search(r"= \S+ (parameter|constant|get-tuple-element|tuple|bitcast)\(", line))
    out["s"] = n
elif what in ("case1", "puma3"):
    m = anic.build(anic.resolve(what))
    jax.block_until_ready(anic.simulate(m))  # compile
    t0 = time.perf_counter()
    jax.block_until_ready(anic.simulate(m))
    out["s"] = time.perf_counter() - t0
else:
    with tempfile.TemporaryDirectory() as d:
        mc.run_study("case1", runs=32, out=f"{d}/w", chunk=32, batch=32, devices=1, figures=False)
        t0 = time.perf_counter()
        mc.run_study("case1", {"montecarlo.seed": 1}, runs=64, out=f"{d}/m", chunk=64, batch=32, devices=1, figures=False)
        out["s"] = time.perf_counter() - t0
out["anic"] = anic.__file__
print(json.dumps(out))
"""


def _measure(src: Path, what: str) -> float:
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS",)}
    env["PYTHONPATH"] = str(src)
    env["ANIC_CACHE_DIR"] = "off"
    r = subprocess.run([sys.executable, "-c", CHILD, what], env=env, capture_output=True, text=True, timeout=1800)
    if r.returncode:
        raise RuntimeError(r.stderr[-3000:])
    res = json.loads(r.stdout.strip().splitlines()[-1])
    assert res["anic"].startswith(str(src)), (res["anic"], src)  # the tree asked for, not an installed one
    return res["s"]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--other", required=True, type=Path, help="the other tree's src/ folder (holding anic/)")
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--only", nargs="+", default=["case1", "puma3", "study", "kernels", "kernels_05"])
    a = ap.parse_args(argv)
    rows = []
    for what in a.only:
        times = {"this": [], "other": []}
        for _ in range(a.reps):
            for name, src in (("other", a.other.resolve()), ("this", HERE)):
                times[name].append(_measure(src, what))
        med = {k: statistics.median(v) for k, v in times.items()}
        mn = {k: min(v) for k, v in times.items()}
        rows.append((what, med, mn))
        print(
            f"{what}: this {med['this']:.3f} (min {mn['this']:.3f}), other {med['other']:.3f} (min {mn['other']:.3f}), "
            f"ratio {med['this'] / med['other']:.3f} (min {mn['this'] / mn['other']:.3f})",
            flush=True,
        )
    print("\n| measurement (s; kernels: a count) | this tree, median (min) | other tree, median (min) | ratio of medians (of minima) |")
    print("|---|---:|---:|---:|")
    for what, med, mn in rows:
        print(
            f"| {what} | {med['this']:.3f} ({mn['this']:.3f}) | {med['other']:.3f} ({mn['other']:.3f}) | "
            f"{med['this'] / med['other']:.3f} ({mn['this'] / mn['other']:.3f}) |"
        )


if __name__ == "__main__":
    main()
