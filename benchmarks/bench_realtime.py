"""Latency of one observer + controller update called from Python, as a 1 kHz real-time loop would.

Not a test: run ``python benchmarks/bench_realtime.py [--backend jax c] [--preset case1 puma3 panda]`` and
read the Markdown table it prints. It times :meth:`anic.RealtimeController.step` (numpy q and F_e in,
numpy u out: the call, the argument checks, the compiled update and the copy of u back) over
``--samples`` consecutive samples, after ``--warmup`` calls, the arm held at its initial pose (so that the
controller works on a real transient), for each backend: ``jax`` (the sample compiled by XLA, called
through JAX's dispatch) and ``c`` (the same sample as generated C, ``anic export``, called through
ctypes). Python's garbage collector is left on unless ``--no-gc``: a real loop would have it too.
Reported: p50, p90, p99, p99.9 and max in µs, and the fraction of calls over 50 µs and over 1 ms (a missed
1 kHz deadline). The C step alone, without Python: ``anic export PRESET --out DIR && make -C DIR && DIR/bench``.
"""

from __future__ import annotations

import argparse
import gc
import os
import platform
import time

import jax
import numpy as np

import anic


def measure(preset: str, backend: str, samples: int, warmup: int, no_gc: bool) -> tuple[np.ndarray, float]:
    t0 = time.perf_counter()
    ctrl = anic.RealtimeController(preset, backend=backend)
    t_build = time.perf_counter() - t0
    q = np.asarray(ctrl.model.q0)
    F = np.zeros(ctrl.d)
    cur = np.zeros(ctrl.n) if ctrl.model.measured_current else None
    for _ in range(warmup):
        ctrl.step(q, F, cur)
    ctrl.reset()
    lat = np.empty(samples)
    if no_gc:
        gc.disable()
    clock = time.perf_counter_ns
    for k in range(samples):
        t0 = clock()
        ctrl.step(q, F, cur)
        lat[k] = clock() - t0
    gc.enable()
    return lat / 1e3, t_build


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", type=int, default=20000, help="timed calls (default 20000 = 20 s of a 1 kHz loop)")
    ap.add_argument("--warmup", type=int, default=1000, help="untimed calls first (default 1000)")
    ap.add_argument("--no-gc", action="store_true", help="disable Python's garbage collector while timing")
    ap.add_argument("--preset", nargs="+", default=["case1"])
    ap.add_argument("--backend", nargs="+", default=["jax", "c"], choices=["jax", "c"])
    args = ap.parse_args(argv)
    print(
        f"Machine: {platform.platform()}, {os.cpu_count()} CPUs; Python {platform.python_version()}, "
        f"jax {jax.__version__}; {args.samples} calls after {args.warmup}; gc {'off' if args.no_gc else 'on'}\n"
    )
    print("| preset | backend | build + compile [s] | p50 [µs] | p90 [µs] | p99 [µs] | p99.9 [µs] | max [µs] | > 50 µs | > 1 ms |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for preset in args.preset:
        for backend in args.backend:
            us, t_build = measure(preset, backend, args.samples, args.warmup, args.no_gc)
            p = {f"p{x:g}": float(np.percentile(us, x)) for x in (50, 90, 99, 99.9)}
            print(
                f"| {preset} | {backend} | {t_build:.1f} | {p['p50']:.1f} | {p['p90']:.1f} | {p['p99']:.1f} | {p['p99.9']:.1f} | "
                f"{us.max():.0f} | {np.mean(us > 50):.2%} | {np.mean(us > 1000):.3%} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
