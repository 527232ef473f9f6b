"""Regenerate the wall-stiffness sweep of docs/results.md and docs/figures/stiffness/*.png (~1 min).

    python docs/make_stiffness.py

Case 1 (50 s, the corrected defaults: the controller is told the paper's wall, K_e = 2000 N/m at
x_e = 1.3 m, by controller.K_e_nominal and controller.x_e_nominal) against walls of 200 N/m to 100 kN/m at three positions the path crosses, the same
walls with the 0.2 settings (no D24, D25; Table 1's observer rate), and the default wall with
wall damping environment.B_e. The table goes between ``<!-- stiffness:begin/end -->``.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import anic  # noqa: E402
from anic.scenario.resolve import VARIANTS  # noqa: E402

STIFFNESS = [200.0, 500.0, 2000.0, 5000.0, 20000.0, 50000.0, 100000.0]  # N/m
WALLS = [0.9, 1.3, 1.5]  # x_e [m]; the circle reaches x = 1.6 m
DAMPING = [0.0, 5.0, 10.0, 20.0, 50.0]  # N s/m at K_e = 2000 N/m
OUT = Path(__file__).parent / "figures" / "stiffness"
#: what the controller is told, whatever the wall: the paper's (controller.*_nominal default to the
#: scenario as written, --set overrides of environment.* included, so they are pinned here)
TOLD = {"controller.K_e_nominal": 2000.0, "controller.x_e_nominal": 1.3}


def _cell(m):
    if m["diverged"]:
        return f"diverged at {m['diverged_at_s']:.2f} s"
    return f"{m['rms_pos_err_free_m'] * 1e3:.1f} mm / {m['rms_force_err_contact_N']:.2f} N / {m['max_abs_voltage_V']:.0f} V"


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    grid = {}
    for x_e in WALLS:
        for K in STIFFNESS:
            grid[("0.3", x_e, K)] = anic.run("case1", {**TOLD, "environment.K_e": K, "environment.x_e": x_e})
    for K in STIFFNESS:
        grid[("0.2", 1.3, K)] = anic.run("case1", {**VARIANTS["0.2"], **TOLD, "environment.K_e": K})
    grid_true = {K: anic.run("case1", {**TOLD, "environment.K_e": K}, true_states=True) for K in (2000.0, 20000.0, 100000.0)}
    damped = {B: anic.run("case1", {**TOLD, "environment.B_e": B}) for B in DAMPING}

    head = "| K_e [N/m] | " + " | ".join(f"x_e = {x} m" for x in WALLS) + " | x_e = 1.3 m, 0.2 settings |"
    rows = [head, "|---" * (len(WALLS) + 2) + "|"]
    for K in STIFFNESS:
        cells = [_cell(grid[("0.3", x, K)].metrics) for x in WALLS] + [_cell(grid[("0.2", 1.3, K)].metrics)]
        rows.append(f"| {K:g} | " + " | ".join(cells) + " |")
    rows += [
        "",
        "Each cell: free-space position RMS / force RMS in contact / max abs u after 1 s.",
        "",
        "| K_e [N/m] | force RMS, observer | force RMS, true q̇ and I |",
        "|---|---|---|",
    ]
    rows += [
        f"| {K:g} | {grid[('0.3', 1.3, K)].metrics['rms_force_err_contact_N']:.2f} N | {r.metrics['rms_force_err_contact_N']:.2f} N |"
        for K, r in grid_true.items()
    ]
    rows += ["", "| B_e [N s/m] (K_e = 2000 N/m) | result |", "|---|---|"]
    rows += [f"| {B:g} | {_cell(r.metrics)} |" for B, r in damped.items()]
    table = "\n".join(rows)

    page = Path(__file__).parent / "results.md"
    text = page.read_text()
    before, rest = text.split("<!-- stiffness:begin -->", 1)
    page.write_text(before + "<!-- stiffness:begin -->\n" + table + "\n<!-- stiffness:end -->" + rest.split("<!-- stiffness:end -->", 1)[1])

    fig, ax = plt.subplots(1, 2, figsize=(11, 3.8))
    for x_e, mk in zip(WALLS, "os^"):
        f = [grid[("0.3", x_e, K)].metrics["rms_force_err_contact_N"] for K in STIFFNESS]
        p = [grid[("0.3", x_e, K)].metrics["rms_pos_err_free_m"] * 1e3 for K in STIFFNESS]
        ax[0].loglog(STIFFNESS, f, mk + "-", label=f"0.3, x_e = {x_e} m")
        ax[1].semilogx(STIFFNESS, p, mk + "-", label=f"0.3, x_e = {x_e} m")
    f02 = [
        np.nan if grid[("0.2", 1.3, K)].metrics["diverged"] else grid[("0.2", 1.3, K)].metrics["rms_force_err_contact_N"] for K in STIFFNESS
    ]
    ax[0].loglog(STIFFNESS, f02, "kx--", label="0.2 settings, x_e = 1.3 m")
    ax[0].axhline(1.0, color="0.5", lw=0.8, ls=":")
    ax[0].set_xlabel("wall stiffness K_e (N/m)")
    ax[0].set_ylabel("force RMS in contact (N)")
    ax[0].legend(fontsize=8)
    ax[1].axhline(4.0, color="0.5", lw=0.8, ls=":")
    ax[1].set_xlabel("wall stiffness K_e (N/m)")
    ax[1].set_ylabel("free-space position RMS (mm)")
    fig.suptitle("Case 1 against walls it is not told about (controller.K_e_nominal = 2000 N/m)", fontsize=11)
    fig.tight_layout()
    fig.savefig(OUT / "sweep.png", dpi=90)
    plt.close(fig)

    fig, axes = plt.subplots(3, 1, figsize=(10, 6.5), sharex=True)
    for ax_, K in zip(axes, (200.0, 2000.0, 100000.0)):
        s = grid[("0.3", 1.3, K)].signals
        w = (s["t"] >= 3.0) & (s["t"] <= 8.0)
        ax_.plot(s["t"][w], s["F_d"][w, 0], "k", lw=1.0, label="F_d")
        ax_.plot(s["t"][w], s["F_ref"][w, 0], "C2", lw=0.8, label="F_ref")
        ax_.plot(s["t"][w], s["F_e"][w, 0], "C3", lw=0.8, label="F_e")
        ax_.set_ylabel("F_x (N)")
        ax_.set_title(f"K_e = {K:g} N/m", fontsize=9, loc="left")
    axes[0].legend(fontsize=8, loc="lower right")
    axes[-1].set_xlabel("time (s)")
    fig.suptitle("First contact of Case 1 on three walls (same controller)", fontsize=11)
    fig.tight_layout()
    fig.savefig(OUT / "contact.png", dpi=90)
    plt.close(fig)
    print(table)


if __name__ == "__main__":
    main()
