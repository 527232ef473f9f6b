"""Regenerate the MuJoCo rows of docs/contact.md and docs/figures/contact/mujoco_d.png (~40-100 s per 50 s run).

    python docs/make_contact_mujoco.py                       # anic, the 0.5 scheme, force_pi, hybrid_pi
    python docs/make_contact_mujoco.py --only anic --from-json

Case 1's arm in MuJoCo (:mod:`anic.twin`) driven by :class:`anic.RealtimeController` at 1 kHz, 50 s, against
MuJoCo's own contact: the twin's calibrated 2 kN/m wall at solimp impedance d = 0.001 ... 0.95, a wall
made soft the way MuJoCo users make one (solref (0.18, 1), default solimp), and MuJoCo's fully default
contact, frictionless and with its default friction (condim 3). The controller is told the paper's
wall (1.3 m, 2 kN/m). The loop stops where the controller's health rule says (RealtimeController:
a divergence or a voltage beyond simulation.voltage_plausible); such a run fails. The table goes
between ``<!-- mujoco:begin/end -->``.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import anic  # noqa: E402
from anic.twin import TwinContact, closed_loop  # noqa: E402

OUT = Path(__file__).parent / "figures" / "contact"
PAGE = Path(__file__).parent / "contact.md"
D_GRID = (0.001, 0.005, 0.02, 0.05, 0.2, 0.5, 0.9, 0.95)
CONTACTS = {
    **{f"calibrated d={d:g}": TwinContact(impedance=d) for d in D_GRID},
    "soft: solref (0.18, 1)": TwinContact.soft(),
    "MuJoCo default, frictionless": TwinContact.mujoco_default(),
    "MuJoCo default, friction 1": TwinContact.mujoco_default(friction=True),
}
CONTROLLERS = {
    "anic": {},
    "anic (0.5 scheme)": {"controller.force_law": "stiffness"},
    "force_pi": {"controller.kind": "force_pi"},
    "hybrid_pi": {"controller.kind": "hybrid_pi"},
}
TOLD = {"controller.x_e_nominal": 1.3, "controller.K_e_nominal": 2000.0}


def passes(r):
    f = r["rms_force_err_contact_N"]
    return not r["stopped"] and not r["diverged"] and f is not None and f <= 1.0 and r["max_abs_voltage_V"] <= 300.0


def sweep(ctrls):
    rows, t0 = [], time.perf_counter()
    for c in ctrls:
        for name, contact in CONTACTS.items():
            m = closed_loop("case1", {**TOLD, **CONTROLLERS[c]}, contact=contact)["metrics"]
            keep = ("diverged", "stopped", "rms_force_err_contact_N", "max_abs_voltage_V", "rms_pos_err_free_m", "contact_entries")
            row = {"controller": c, "contact": name, **{k: m.get(k) for k in keep}}
            row["pass"] = passes(row)
            rows.append(row)
            f = row["rms_force_err_contact_N"]
            print(
                f"[{time.perf_counter() - t0:.0f} s] {c:18s} {name:30s} {f if f is None else round(f, 3)} N {row['max_abs_voltage_V']} V {row['stopped'] or ''}",
                file=sys.stderr,
                flush=True,
            )
    return rows


def _cell(r):
    if r is None:
        return ""
    f, u = r["rms_force_err_contact_N"], r["max_abs_voltage_V"]
    s = "–" if f is None else f"{f:.2f} / {u:.0f}"
    if r["stopped"]:
        k = re.search(r"sample (\d+)", r["stopped"])
        why = "diverged" if r["stopped"].startswith("diverged") else ("voltage > plausible" if "voltage" in r["stopped"] else "force lost")
        s += f" (stopped{f' at {int(k.group(1)) * 1e-3:.2f} s' if k else ''}: {why})"
    return f"**{s}**" if r["pass"] else s


def table(rows):
    ctrls = list(dict.fromkeys(r["controller"] for r in rows))
    lines = [
        "Cells: RMS force error in contact [N] / max |u| after 1 s [V]; **bold**: passes (<= 1 N, <= 300 V, not stopped).",
        "",
        "| MuJoCo contact | " + " | ".join(ctrls) + " |",
        "|---|" + "---|" * len(ctrls),
    ]
    for name in CONTACTS:
        cells = [_cell(next((r for r in rows if r["controller"] == c and r["contact"] == name), None)) for c in ctrls]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append("| controller | passes |")
    lines.append("|---|---|")
    for c in ctrls:
        sel = [r for r in rows if r["controller"] == c]
        lines.append(f"| {c} | {sum(r['pass'] for r in sel)}/{len(sel)} |")
    return "\n".join(lines)


def figure(rows):
    fig, ax = plt.subplots(figsize=(5.5, 3.5))
    for c in dict.fromkeys(r["controller"] for r in rows):
        f = []
        for d in D_GRID:
            r = next((r for r in rows if r["controller"] == c and r["contact"] == f"calibrated d={d:g}"), None)
            v = None if r is None else r["rms_force_err_contact_N"]
            f.append(np.nan if v is None else v)
        ax.loglog(D_GRID, np.clip(f, 1e-3, None), "o-", label=c)
    ax.axhline(1.0, color="k", lw=0.8, ls="--")
    ax.set_xlabel("MuJoCo solimp impedance d (calibrated 2 kN/m wall)")
    ax.set_ylabel("RMS force error in contact [N]")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    fig.savefig(OUT / "mujoco_d.png", dpi=110, bbox_inches="tight")
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", help="comma-separated controllers (default: all)")
    ap.add_argument("--from-json", action="store_true", help="merge with the stored rows (keep the others)")
    ap.add_argument("--table-only", action="store_true", help="rewrite the table and figure from the stored rows, run nothing")
    a = ap.parse_args(argv)
    OUT.mkdir(parents=True, exist_ok=True)
    store = OUT / "mujoco.json"
    ctrls = a.only.split(",") if a.only else list(CONTROLLERS)
    unknown = [c for c in ctrls if c not in CONTROLLERS]
    if unknown:
        ap.error(f"--only: unknown controllers {unknown}; choose from {list(CONTROLLERS)}")
    old = json.loads(store.read_text())["rows"] if a.from_json and store.exists() else []
    if a.table_only:
        rows = json.loads(store.read_text())["rows"]
    else:
        rows = [r for r in old if r["controller"] not in ctrls] + sweep(ctrls)
    rows = sorted(rows, key=lambda r: list(CONTROLLERS).index(r["controller"]))  # the page's column order
    store.write_text(json.dumps({"anic": anic.__version__, "told": TOLD, "rows": rows}, indent=1))
    figure(rows)
    text = PAGE.read_text()
    head, rest = text.split("<!-- mujoco:begin -->")
    _, tail = rest.split("<!-- mujoco:end -->")
    PAGE.write_text(head + "<!-- mujoco:begin -->\n" + table(rows) + "\n<!-- mujoco:end -->" + tail)


if __name__ == "__main__":
    main()
