"""The engine (JAX/XLA) against the same closed loop generated as C (``--backend c``, issue 32).

Not a test: ``python benchmarks/bench_backends.py [--runs 1000] [--presets case1 puma3 panda] [--reps 3]``
prints a Markdown table. Measured, each after its compilation (reported separately):

- one 50 s run of each preset (``anic.run(..., backend=...)``: the engine's ``_run`` with its records),
  the minimum of ``--reps``;
- a Monte Carlo study of ``--runs`` 50 s Case 1 runs on this machine's cores (``run_study``: JAX in
  batches of 32 lanes over 2 host devices, the anic command's default; C one run per thread, a thread
  per core), wall time including the draws and the writing of the study;
- the per-sample cost of the C loop against the fused-loop limit issue 32 names (~0.4 µs a sample).
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import tempfile
import time

os.environ.setdefault("XLA_FLAGS", "--xla_force_host_platform_device_count=2")

import jax  # noqa: E402

import anic  # noqa: E402
from anic import cengine  # noqa: E402
from anic.studies.montecarlo import run_study  # noqa: E402


def one_run(preset: str, backend: str, reps: int) -> tuple[float, float, int]:
    cfg = anic.resolve(preset)
    t0 = time.perf_counter()
    anic.run(config=cfg, backend=backend)  # compiles
    t_first = time.perf_counter() - t0
    best = min(anic.run(config=cfg, backend=backend).metrics["wall_time_s"] for _ in range(reps))
    n = anic.build(cfg).n_steps
    return best, t_first, n


def study(backend: str, runs: int) -> float:
    out = tempfile.mkdtemp(prefix=f"bench_mc_{backend}_")
    try:
        kw = dict(devices=2, batch=32, chunk=64) if backend == "jax" else dict(batch=32, chunk=64)
        t0 = time.perf_counter()
        run_study("case1", runs=runs, out=out, figures=False, backend=backend, **kw)
        return time.perf_counter() - t0
    finally:
        shutil.rmtree(out, ignore_errors=True)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--presets", nargs="+", default=["case1", "puma3", "panda"])
    ap.add_argument("--runs", type=int, default=1000, help="Monte Carlo runs (0: skip the study)")
    ap.add_argument("--reps", type=int, default=3)
    args = ap.parse_args(argv)
    print(
        f"Machine: {platform.platform()}, {os.cpu_count()} CPUs; Python {platform.python_version()}, jax {jax.__version__}; "
        f"C threads {cengine.workers()}\n"
    )
    print("| what | JAX [s] | C [s] | JAX / C | first call JAX / C [s] (compile) | C per sample [µs] |")
    print("|---|---:|---:|---:|---:|---:|")
    for p in args.presets:
        tj, fj, n = one_run(p, "jax", args.reps)
        tc, fc, _ = one_run(p, "c", args.reps)
        print(f"| one 50 s {p} run | {tj:.3f} | {tc:.3f} | {tj / tc:.2f} | {fj:.1f} / {fc:.1f} | {1e6 * tc / n:.2f} |", flush=True)
    if args.runs:
        sj = study("jax", args.runs)
        sc = study("c", args.runs)
        per = 1e6 * sc * cengine.workers() / (args.runs * 50000)
        print(f"| {args.runs} x 50 s case1 Monte Carlo, 2 cores | {sj:.1f} | {sc:.1f} | {sj / sc:.2f} | | {per:.2f} (per core) |")


if __name__ == "__main__":
    main()
