"""Benchmark the arms of issues 11 and 20 against Case 1: one 50 s closed loop of ``case1``, ``puma3``,
``puma6``, ``planar3`` and ``panda`` (compile, run), back to back in one process so that the ratios compare
like with like.

Not a test: run ``python benchmarks/bench_arms.py`` and read the Markdown table it prints. The run
time is the minimum (and median) of ``--reps`` calls of the compiled loop; "per sample" divides by
the samples of the run (puma6 samples at 0.5 ms, twice as many as the others). Targets (issue 11):
puma3 ≤ 4x case1, puma6 ≤ 12x, compile ≤ 20 s (issue 11); panda ≤ 12x (issue 20).
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import jax

import anic
from anic import engine


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--presets", default="case1,puma3,puma6,planar3,panda")
    a = ap.parse_args()
    rows = []
    for name in a.presets.split(","):
        t0 = time.perf_counter()
        m = anic.build(anic.resolve(name))
        t_build = time.perf_counter() - t0
        t0 = time.perf_counter()
        compiled = engine._run_jit.lower(m).compile()
        t_compile = time.perf_counter() - t0
        times = []
        for _ in range(a.reps):
            t0 = time.perf_counter()
            jax.block_until_ready(compiled(m))
            times.append(time.perf_counter() - t0)
        rows.append((name, m.q0.shape[0], float(m.dt), m.n_steps, t_build, t_compile, min(times), statistics.median(times)))
    base = rows[0][6]
    print(f"{platform.processor() or platform.machine()}, jax {jax.__version__}, reps {a.reps}\n")
    print("| preset | joints | dt | samples | resolve+build | compile | 50 s run min (median) | µs per sample | × case1 run |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, n, dt, steps, tb, tc, tmin, tmed in rows:
        print(
            f"| {name} | {n} | {dt * 1e3:g} ms | {steps} | {tb:.2f} s | {tc:.1f} s | {tmin:.2f} s ({tmed:.2f}) | {1e6 * tmin / steps:.1f} | {tmin / base:.1f} |"
        )


if __name__ == "__main__":
    main()
