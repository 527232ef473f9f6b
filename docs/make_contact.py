"""Regenerate the contact sweep of docs/contact.md and docs/figures/contact/*.png (~25 min on 2 cores).

    python docs/make_contact.py            # every controller, Cases 1 and 2
    python docs/make_contact.py --quick    # the ANIC only, Case 1 (~1-2 min)
    python docs/make_contact.py --only anic   # re-run the ANIC rows, keep the others (~3 min)
    python docs/make_contact.py --puma3    # the n-joint table: puma3 on damped, soft, stiff tables (~3 min)

Controllers (ANIC with D28/D29, the 0.5 scheme, and the baselines) x environments (Case 1 / Case 2,
50 s each): Kelvin-Voigt walls K_e 200 N/m ... 100 kN/m x B_e 0 ... 500 N s/m, Hunt-Crossley walls
(B = 0 and B = K s/m), Coulomb surface friction mu = 0.3, and a wall 3 cm nearer or farther than the
controller is told. Every controller is told the same nominal wall, controller.x_e_nominal = 1.3 m and
controller.K_e_nominal = 2000 N/m, whatever the drawn wall is (issue 19: nobody is handed the drawn wall).
A run passes the contact bounds when it does not diverge, its RMS force error in contact is <= 1 N and its
max |u| after the first second <= 300 V; the ANIC must also keep its free-space bound (RMS <= 2.5 mm), which
the baselines miss everywhere (~3 mm: their position loops are not the ANIC's), so it is shown apart. The tables go between
``<!-- contact:begin/end -->``; the rows are stored in docs/figures/contact/sweep.json.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import anic  # noqa: E402

OUT = Path(__file__).parent / "figures" / "contact"
PAGE = Path(__file__).parent / "contact.md"

K_GRID = (200.0, 500.0, 2000.0, 5000.0, 20000.0, 50000.0, 100000.0)  # N/m
B_GRID = (0.0, 20.0, 50.0, 150.0, 500.0)  # N s/m
#: Hunt-Crossley K [N/m^1.5]; 6.89e3 has the tangent stiffness 2 kN/m at 50 N (1.5 K p^0.5 = 2000, K p^1.5 = 50)
HC_K = (1.0e3, 50.0 / (1.5 * 50.0 / 2000.0) ** 1.5, 5.0e4, 5.0e5, 5.0e6)
TOLD = {"controller.x_e_nominal": 1.3, "controller.K_e_nominal": 2000.0}
CONTROLLERS = {
    "anic": {},
    "anic (0.5 scheme)": {"controller.force_law": "stiffness"},
    "impedance_ct": {"controller.kind": "impedance_ct"},
    "hybrid_pi": {"controller.kind": "hybrid_pi"},
    "force_pi": {"controller.kind": "force_pi"},
}
BOUNDS = {"force_N": 1.0, "voltage_V": 300.0, "free_m": 0.0025}


def environments():
    """(name, overrides) of every environment of the sweep."""
    out = []
    for K in K_GRID:
        for B in B_GRID:
            out.append((f"KV K={K:g} B={B:g}", {"environment.K_e": K, "environment.B_e": B}))
    for K in HC_K:
        for alpha in (0.0, 1.0):
            hc = {"environment.model": "hunt_crossley", "environment.exponent": 1.5, "environment.K_e": K, "environment.B_e": alpha * K}
            out.append((f"HC K={K:.3g} B={alpha:g}K", hc))
    for K in (200.0, 2000.0, 100000.0):
        out.append((f"mu=0.3 K={K:g}", {"environment.mu": 0.3, "environment.K_e": K}))
    for K in (2000.0, 100000.0):
        for dx in (-0.03, 0.03):
            out.append((f"x_e{dx * 100:+.0f}cm K={K:g}", {"environment.x_e": 1.3 + dx, "environment.K_e": K}))
    return out


#: puma3 (three joints, a table below the arm, F_d = 20 N) on tables of other stiffness, damping, model and
#: friction; told its preset's table (z = 0.08 m, 2000 N/m)
PUMA_TOLD = {"controller.x_e_nominal": -0.08, "controller.K_e_nominal": 2000.0}
PUMA_CONTROLLERS = ("anic", "anic (0.5 scheme)", "force_pi")


def puma_environments():
    out = []
    for K in (500.0, 2000.0, 20000.0):
        for B in (0.0, 50.0, 150.0, 500.0):
            out.append((f"KV K={K:g} B={B:g}", {"environment.K_e": K, "environment.B_e": B}))
    K = HC_K[1]
    out.append(
        (
            f"HC K={K:.3g} B=1K",
            {"environment.model": "hunt_crossley", "environment.exponent": 1.5, "environment.K_e": K, "environment.B_e": K},
        )
    )
    out.append(("mu=0.3 K=2000", {"environment.mu": 0.3, "environment.K_e": 2000.0}))
    for dz in (-0.005, 0.005):
        out.append((f"table {dz * 1e3:+.0f} mm K=2000", {"environment.x_e": -0.08 - dz}))
    return out


def puma_sweep():
    rows, envs, t0 = [], puma_environments(), time.perf_counter()
    for ctrl in PUMA_CONTROLLERS:
        for name, env in envs:
            m = anic.run("puma3", {**PUMA_TOLD, **CONTROLLERS[ctrl], **env}).metrics
            keep = ("diverged", "rms_force_err_contact_N", "max_abs_voltage_V", "rms_pos_err_free_m", "contact_entries")
            rows.append({"controller": ctrl, "case": "puma3", "env": name, **{k: m[k] for k in keep}, "pass": puma_passes(m)})
            f = m["rms_force_err_contact_N"]
            print(
                f"[{time.perf_counter() - t0:.0f} s] {ctrl:18s} puma3 {name:22s} {f if f is None else round(f, 3)} N",
                file=sys.stderr,
                flush=True,
            )
    return rows


#: puma3's own bounds (the preset's study criterion): force RMS <= 1.5 N, free space <= 10 mm; and <= 300 V
PUMA_BOUNDS = {"force_N": 1.5, "voltage_V": 300.0, "free_m": 0.01}


def puma_passes(m):
    f, p = m["rms_force_err_contact_N"], m["rms_pos_err_free_m"]
    return (
        not m["diverged"]
        and f is not None
        and f <= PUMA_BOUNDS["force_N"]
        and m["max_abs_voltage_V"] <= PUMA_BOUNDS["voltage_V"]
        and p is not None
        and p <= PUMA_BOUNDS["free_m"]
    )


def puma_table(rows):
    ctrls = list(dict.fromkeys(r["controller"] for r in rows))
    lines = [
        f"Cells: RMS force error in contact [N] / max |u| after 1 s [V]; **bold**: passes puma3's bounds (force <= "
        f"{PUMA_BOUNDS['force_N']:g} N, free space <= {PUMA_BOUNDS['free_m'] * 1e3:g} mm, |u| <= {PUMA_BOUNDS['voltage_V']:g} V). "
        "Every controller is told the preset's table (z = 0.08 m, 2000 N/m).",
        "",
        "| table | " + " | ".join(ctrls) + " |",
        "|---|" + "---|" * len(ctrls),
    ]
    for env in dict.fromkeys(r["env"] for r in rows):
        cells = [next((_cell(r) for r in rows if r["env"] == env and r["controller"] == c), "") for c in ctrls]
        lines.append(f"| {env} | " + " | ".join(cells) + " |")
    lines += ["", "| controller | passes |", "|---|---|"]
    for c in ctrls:
        sel = [r for r in rows if r["controller"] == c]
        lines.append(f"| {c} | {sum(r['pass'] for r in sel)}/{len(sel)} |")
    return "\n".join(lines)


def _splice(tag: str, body: str) -> None:
    text = PAGE.read_text()
    head, rest = text.split(f"<!-- {tag}:begin -->")
    _, tail = rest.split(f"<!-- {tag}:end -->")
    PAGE.write_text(head + f"<!-- {tag}:begin -->\n" + body + f"\n<!-- {tag}:end -->" + tail)


def passes(m):
    f = m["rms_force_err_contact_N"]
    return not m["diverged"] and f is not None and f <= BOUNDS["force_N"] and m["max_abs_voltage_V"] <= BOUNDS["voltage_V"]


def sweep(controllers, cases):
    rows = []
    envs = environments()
    total, done, t0 = len(controllers) * len(cases) * len(envs), 0, time.perf_counter()
    for ctrl in controllers:
        for case in cases:
            for name, env in envs:
                m = anic.run(case, {**TOLD, **CONTROLLERS[ctrl], **env}).metrics
                keep = (
                    "diverged",
                    "rms_force_err_contact_N",
                    "max_abs_voltage_V",
                    "rms_pos_err_free_m",
                    "contact_entries",
                    "peak_contact_force_N",
                )
                rows.append({"controller": ctrl, "case": case, "env": name, **{k: m[k] for k in keep}, "pass": passes(m)})
                done += 1
                f = m["rms_force_err_contact_N"]
                print(
                    f"[{done}/{total} {time.perf_counter() - t0:.0f} s] {ctrl:18s} {case} {name:22s} "
                    f"{'DIV' if m['diverged'] else ''} {f if f is None else round(f, 3)} N {m['max_abs_voltage_V']:.0f} V",
                    file=sys.stderr,
                    flush=True,
                )
    return rows


def _cell(r):
    if r["diverged"]:
        return "DIV"
    f = r["rms_force_err_contact_N"]
    s = "–" if f is None else f"{f:.2f} / {r['max_abs_voltage_V']:.0f}"
    return f"**{s}**" if r["pass"] else s


def tables(rows):
    ctrls = list(dict.fromkeys(r["controller"] for r in rows))
    cases = list(dict.fromkeys(r["case"] for r in rows))
    lines = [
        f"Cells: RMS force error in contact [N] / max |u| after 1 s [V]; **bold**: passes (force <= {BOUNDS['force_N']:g} N, "
        f"|u| <= {BOUNDS['voltage_V']:g} V, no divergence); DIV: diverged. "
        "Every controller is told x_e = 1.3 m, K_e = 2000 N/m.",
        "",
        "| controller | "
        + " | ".join(f"{c} passes" for c in cases)
        + " | "
        + " | ".join(f"{c} worst force [N]" for c in cases)
        + " | "
        + " | ".join(f"{c} free space <= {BOUNDS['free_m'] * 1e3:g} mm" for c in cases)
        + " |",
        "|---|" + "---|" * (3 * len(cases)),
    ]
    for c in ctrls:
        sel = {k: [r for r in rows if r["controller"] == c and r["case"] == k] for k in cases}
        n_pass = [f"{sum(r['pass'] for r in sel[k])}/{len(sel[k])}" for k in cases]
        worst = []
        for k in cases:
            vals = [r["rms_force_err_contact_N"] for r in sel[k]]
            worst.append("DIV" if any(r["diverged"] for r in sel[k]) else f"{max(v if v is not None else np.inf for v in vals):.2f}")
        free = [
            f"{sum(r['rms_pos_err_free_m'] is not None and r['rms_pos_err_free_m'] <= BOUNDS['free_m'] for r in sel[k])}/{len(sel[k])}"
            for k in cases
        ]
        lines.append(f"| {c} | " + " | ".join(n_pass) + " | " + " | ".join(worst) + " | " + " | ".join(free) + " |")
    for k in cases:
        lines += ["", f"**{k}**", "", "| environment | " + " | ".join(ctrls) + " |", "|---|" + "---|" * len(ctrls)]
        for env in dict.fromkeys(r["env"] for r in rows if r["case"] == k):
            cells = [next((_cell(r) for r in rows if r["case"] == k and r["env"] == env and r["controller"] == c), "") for c in ctrls]
            lines.append(f"| {env} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def heatmaps(rows):
    for case in dict.fromkeys(r["case"] for r in rows):
        ctrls = list(dict.fromkeys(r["controller"] for r in rows if r["case"] == case))
        fig, axes = plt.subplots(1, len(ctrls), figsize=(3.2 * len(ctrls), 3.2), squeeze=False)
        for ax, c in zip(axes[0], ctrls):
            Z = np.full((len(B_GRID), len(K_GRID)), np.nan)
            for i, B in enumerate(B_GRID):
                for j, K in enumerate(K_GRID):
                    r = next(r for r in rows if r["case"] == case and r["controller"] == c and r["env"] == f"KV K={K:g} B={B:g}")
                    f = r["rms_force_err_contact_N"]
                    Z[i, j] = 1e3 if r["diverged"] or f is None else f
            im = ax.imshow(np.log10(np.clip(Z, 1e-3, 1e3)), origin="lower", cmap="RdYlGn_r", vmin=-2, vmax=2, aspect="auto")
            for i in range(len(B_GRID)):
                for j in range(len(K_GRID)):
                    ax.text(j, i, "DIV" if Z[i, j] >= 1e3 else f"{Z[i, j]:.2g}", ha="center", va="center", fontsize=6)
            ax.set_xticks(range(len(K_GRID)), [f"{K / 1e3:g}k" for K in K_GRID], fontsize=7)
            ax.set_yticks(range(len(B_GRID)), [f"{B:g}" for B in B_GRID], fontsize=7)
            ax.set_xlabel("K_e [N/m]")
            ax.set_title(c, fontsize=9)
        axes[0][0].set_ylabel("B_e [N s/m]")
        fig.colorbar(im, ax=axes[0].tolist(), label="log10 RMS force error [N]", shrink=0.8)
        fig.suptitle(f"{case}: RMS force error in contact on Kelvin-Voigt walls (told K_e = 2000 N/m)", fontsize=10)
        fig.savefig(OUT / f"kelvin_voigt_{case}.png", dpi=110, bbox_inches="tight")
        plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the ANIC on Case 1 only; the page is not rewritten")
    ap.add_argument("--from-json", action="store_true", help="rewrite the page and figures from the stored rows")
    ap.add_argument("--only", help="comma-separated controllers to re-run; the others' rows are kept from sweep.json")
    ap.add_argument("--puma3", action="store_true", help="only the puma3 table (~3 min; rows in docs/figures/contact/puma3.json)")
    a = ap.parse_args(argv)
    OUT.mkdir(parents=True, exist_ok=True)
    if a.puma3:
        pstore = OUT / "puma3.json"
        if a.from_json:
            prow = json.loads(pstore.read_text())["rows"]
            for r in prow:
                r["pass"] = puma_passes(r)
        else:
            prow = puma_sweep()
            pstore.write_text(json.dumps({"anic": anic.__version__, "told": PUMA_TOLD, "bounds": PUMA_BOUNDS, "rows": prow}, indent=1))
        _splice("contact-puma3", puma_table(prow))
        return
    store = OUT / "sweep.json"
    if a.from_json:
        rows = json.loads(store.read_text())["rows"]
        for r in rows:
            r["pass"] = passes(r)
    else:
        ctrls, cases = (["anic"], ["case1"]) if a.quick else (list(CONTROLLERS), ["case1", "case2"])
        if a.only:
            ctrls = [c.strip() for c in a.only.split(",")]
            unknown = [c for c in ctrls if c not in CONTROLLERS]
            if unknown:
                sys.exit(f"make_contact.py: --only {unknown}: not among {list(CONTROLLERS)}")
        rows = sweep(ctrls, cases)
        if a.only:  # keep the other controllers' rows, in the page's controller order
            kept = [r for r in json.loads(store.read_text())["rows"] if r["controller"] not in ctrls]
            rows = sorted(kept + rows, key=lambda r: list(CONTROLLERS).index(r["controller"]))
            for r in rows:  # (the bounds as they are now, for the kept rows too)
                r["pass"] = passes(r)
        if a.quick:
            print(tables(rows))
            return
        store.write_text(json.dumps({"anic": anic.__version__, "told": TOLD, "bounds": BOUNDS, "rows": rows}, indent=1))
    heatmaps(rows)
    _splice("contact", tables(rows))


if __name__ == "__main__":
    main()
