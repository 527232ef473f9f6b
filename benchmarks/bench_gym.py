"""Benchmark ``anic/Contact-v0``: environment steps per second, beside the engine's batched loop.

Not a test: run ``python benchmarks/bench_gym.py`` and read the Markdown table it prints
(docs/performance.md). For each width B (default 1, 64, 1024), in this process, on Case 1 with its
Monte Carlo plants (``randomize=True``, one drawn plant per lane):

- ``ContactVectorEnv.step`` with zero residual actions (``residual=True``: the NAO + ANIC run inside
  the step, so a lane does the work of a run-step of the engine) and with voltage actions (the agent's
  voltages alone: no controller), ``--steps`` steps after a warm-up, actions from numpy and observations
  back to numpy, as a training loop has them;
- at B = 1 also the Python-loop ``ContactEnv.step`` (one environment, through ``gymnasium.make``'s
  wrappers);
- :func:`anic.engine.simulate_metrics_batch` of the same B plants over ``--duration`` s (the Monte Carlo
  loop: the whole episode in one compiled call), as run-steps per second.

Reported: µs per call, environment steps per second (B / µs per call), and the ratio of the engine's
run-steps per second to the environment's (the issue's target: <= 2 at B = 1024).
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np


def _rate(step, actions, steps: int) -> float:
    for _ in range(5):
        step(actions)
    t0 = time.perf_counter()
    for _ in range(steps):
        out = step(actions)
    np.asarray(out[0]["q"])
    return (time.perf_counter() - t0) / steps


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--batch", type=int, nargs="+", default=[1, 64, 1024])
    ap.add_argument("--steps", type=int, default=300, help="timed environment steps per configuration")
    ap.add_argument("--duration", type=float, default=2.0, help="simulated seconds of the engine's batched run")
    a = ap.parse_args(argv)

    import gymnasium
    import jax

    import anic
    from anic.engine import simulate_metrics_batch
    from anic.envs import ContactVectorEnv

    keys = {"simulation.duration": a.duration}
    print(f"Machine: {platform.machine()}, {os.cpu_count()} CPU cores, Python {platform.python_version()}, anic {anic.__version__}.\n")
    print("| B | env.step (residual, ANIC inside) | env.step (voltage) | engine's batched loop | engine ÷ env (residual) |")
    print("|---:|---:|---:|---:|---:|")
    for B in a.batch:
        cells = []
        for residual in (True, False):
            envs = ContactVectorEnv(B, "case1", keys, randomize=True, residual=residual)
            envs.reset(seed=0)
            s = _rate(envs.step, np.zeros((B, envs.n)), a.steps)
            cells.append((s, B / s))
        models = envs.models
        n_steps = envs.single.n_steps
        jax.block_until_ready(simulate_metrics_batch(models))  # compile
        t0 = time.perf_counter()
        jax.block_until_ready(simulate_metrics_batch(models))
        eng = B * n_steps / (time.perf_counter() - t0)
        line = (
            f"| {B} | {1e6 * cells[0][0]:,.0f} µs = {cells[0][1]:,.0f} steps/s | {1e6 * cells[1][0]:,.0f} µs = {cells[1][1]:,.0f} steps/s"
        )
        print(f"{line} | {eng:,.0f} run-steps/s | {eng / cells[0][1]:.2f} |", flush=True)
        if B == 1:
            env = gymnasium.make("anic/Contact-v0", scenario="case1", randomize=True, **keys)
            env.reset(seed=0)
            s = _rate(lambda u: env.step(u), np.zeros(env.unwrapped.n), a.steps)
            print(f"| 1 (ContactEnv, Python loop, gymnasium.make) | | {1e6 * s:,.0f} µs = {1 / s:,.0f} steps/s | | |", flush=True)


if __name__ == "__main__":
    main()
