"""A learned residual on top of the ANIC, improved by CMA-ES, compared with the ANIC on held-out plants.

The policy is linear in the normal force error e = F_d,n - F_e,n [N] (what the force sensor and the
reference give, both in the observation):

    u_res = clip(theta[:n] * e + theta[n:], -bound, bound)     [V], one gain and one offset per joint

added to the ANIC's voltage by ``anic.envs.ResidualANIC``'s mode (``residual=True``), so theta = 0 is
the ANIC exactly. CMA-ES (the ``cmaes`` package anic already uses for ``anic tune``) searches theta on
K training plants, drawn from the scenario's Monte Carlo set; every candidate of a generation runs on
every training plant in one vectorised environment (``ContactVectorEnv``, P x K lanes, one compiled
call per step). The objective is minus the return (the per-sample form of the tuner's objective,
docs/gym.md). The result and the ANIC (theta = 0) are then run on M held-out plants (other draws).

    python examples/residual_cmaes.py                       # ~3 min on 2 cores
    python examples/residual_cmaes.py --generations 2 --duration 5 --out out/residual   # a smoke run

It prints the training and held-out returns, the held-out return's parts (position, orientation, force,
voltage excess, chatter) and theta, and writes DIR/result.json; docs/gym.md reports a run.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from cmaes import CMA

import anic
from anic.envs import ContactVectorEnv
from anic.envs.core import REWARD_TERMS

HELDOUT_OFFSET = 10**6  # held-out plants are Monte Carlo runs 10^6 + j, as anic tune's


def returns(envs: ContactVectorEnv, thetas: np.ndarray, draws: list[int], bound: float, parts: bool = False):
    """The episode return of each (candidate, plant) pair: lane c K + i runs candidate c on plant i
    (``parts``: also the return's parts, shape (P, K, 5), in the order of anic.envs.core.REWARD_TERMS)."""
    P, K = len(thetas), len(draws)
    obs, _ = envs.reset(options={"draws": draws * P})
    n = envs.n
    gain = np.repeat(thetas[:, :n], K, axis=0)
    offset = np.repeat(thetas[:, n:], K, axis=0)
    total = np.zeros(P * K)
    terms = np.zeros((P * K, len(REWARD_TERMS)))
    alive = np.ones(P * K, bool)
    for _ in range(envs.single.n_steps):
        e = obs["F_d"][:, 0] - obs["F_e"][:, 0]
        u = np.clip(gain * e[:, None] + offset, -bound, bound)
        obs, r, term, trunc, info = envs.step(u)
        total += np.where(alive, r, 0.0)
        terms += np.where(alive[:, None], info["reward_terms"], 0.0)
        alive &= ~(term | trunc)
    return (total.reshape(P, K), terms.reshape(P, K, -1)) if parts else total.reshape(P, K)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default="case1")
    ap.add_argument("--duration", type=float, default=8.0, help="episode length [s] (Case 1 meets the wall at 3.7 s)")
    ap.add_argument("--generations", type=int, default=8)
    ap.add_argument("--population", type=int, default=8)
    ap.add_argument("--train", type=int, default=4, help="training plants K")
    ap.add_argument("--heldout", type=int, default=16, help="held-out plants M")
    ap.add_argument("--bound", type=float, default=5.0, help="residual voltage bound [V]")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("out/residual_cmaes"))
    a = ap.parse_args(argv)

    keys = {"simulation.duration": a.duration}
    train = list(range(a.train))
    envs = ContactVectorEnv(a.population * a.train, a.scenario, keys, randomize=True, residual=True)
    n = envs.n
    opt = CMA(mean=np.zeros(2 * n), sigma=0.5, bounds=np.array([[-5.0, 5.0]] * (2 * n)), population_size=a.population, seed=a.seed)
    t0 = time.perf_counter()
    anic_train = float(returns(envs, np.zeros((a.population, 2 * n)), train, a.bound)[0].mean())
    best, best_ret = np.zeros(2 * n), anic_train
    print(f"ANIC alone, mean return on {a.train} training plants: {anic_train:.5f}")
    for g in range(a.generations):
        cand = np.array([opt.ask() for _ in range(a.population)])
        R = returns(envs, cand, train, a.bound).mean(axis=1)
        opt.tell([(c, -r) for c, r in zip(cand, R)])
        if R.max() > best_ret:
            best, best_ret = cand[R.argmax()], float(R.max())
        print(f"generation {g + 1}/{a.generations}: best {R.max():.5f}, incumbent {best_ret:.5f} ({time.perf_counter() - t0:.0f} s)")

    held = [HELDOUT_OFFSET + j for j in range(a.heldout)]
    envs_h = ContactVectorEnv(2 * a.heldout, a.scenario, keys, randomize=True, residual=True)
    Rh, Th = returns(envs_h, np.stack([np.zeros(2 * n), best]), held, a.bound, parts=True)
    parts = {who: dict(zip(REWARD_TERMS, Th[c].mean(axis=0).tolist())) for c, who in enumerate(("anic", "anic+residual"))}
    out = {
        "anic_version": anic.__version__,
        "scenario": a.scenario,
        "args": {k: str(v) if isinstance(v, Path) else v for k, v in vars(a).items()},
        "theta": best.tolist(),
        "train_return": {"anic": anic_train, "anic+residual": best_ret},
        "heldout_return": {"anic": Rh[0].tolist(), "anic+residual": Rh[1].tolist()},
        "heldout_better_share": float(np.mean(Rh[1] > Rh[0])),
        "heldout_return_parts": parts,
        "wall_s": time.perf_counter() - t0,
    }
    print(
        f"held-out plants ({a.heldout}): mean return ANIC {Rh[0].mean():.5f}, ANIC + residual {Rh[1].mean():.5f}; "
        f"the residual is better on {100 * out['heldout_better_share']:.0f} % of them"
    )
    for who, p in parts.items():
        print(f"  {who}: " + ", ".join(f"{k} {v:.5f}" for k, v in p.items()))
    print(f"theta (gain [V/N] per joint, then offset [V] per joint): {np.round(best, 4).tolist()}")
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "result.json").write_text(json.dumps(out, indent=2))
    return out


if __name__ == "__main__":
    main()
