"""Regenerate docs/figures/realism/*.png and the table of docs/realism.md (~1 min).

python docs/make_realism.py
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import anic  # noqa: E402
from anic.scenario.resolve import VARIANTS  # noqa: E402

LIMITS = {"actuator.voltage_limit": 48.0, "sensors.encoder_counts": 65536, "sensors.force_noise_std": 0.5, "actuator.delay_samples": 1}
#: the 0.2 release's defaults (Table 1's observer network settings, abrupt switches)

RUNS = [
    ("defaults, ideal", "case1", {}),
    ("±48 V", "case1", {"actuator.voltage_limit": 48.0}),
    ("2^16-count encoder", "case1", {"sensors.encoder_counts": 65536}),
    ("0.5 N force noise", "case1", {"sensors.force_noise_std": 0.5}),
    ("1-sample delay", "case1", {"actuator.delay_samples": 1}),
    ("all four, Case 1 gains", "case1", LIMITS),
    ("all four, case1_realistic", "case1_realistic", {}),
    ("0.2 settings, ±48 V", "case1", {**VARIANTS["0.2"], "actuator.voltage_limit": 48.0}),
    ("0.2 settings, all four, case1_realistic", "case1_realistic", VARIANTS["0.2"]),
]
OUT = Path(__file__).parent / "figures" / "realism"


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    rows, results = [], []
    for name, src, ov in RUNS:
        r = anic.run(src, ov)
        results.append((name, r))
        m = r.metrics
        f = lambda k, s=1.0, d=3: "–" if m[k] is None else f"{m[k] * s:.{d}g}"
        div = f"at {m['diverged_at_s']:.2f} s" if m["diverged"] else "no"
        rows.append(
            f"| {name} | {f('rms_pos_err_free_m', 1e3)} | {f('rms_force_err_contact_N')} | {f('max_abs_force_err_contact_N')} | "
            f"{f('peak_contact_force_N')} | {f('max_abs_voltage_V')} | {f('saturated_fraction', 100, 2)} | {f('rms_voltage_step_V')} | {div} |"
        )
    table = [
        "| run | pos. err. free [mm] | force err. RMS [N] | force err. max [N] | peak F_e [N] | max abs u [V] | saturated [%] | RMS du [V] | diverged |",
        "|---|---|---|---|---|---|---|---|---|",
        *rows,
    ]
    (OUT / "table.md").write_text("\n".join(table) + "\n")
    page = Path(__file__).parent / "realism.md"
    text = page.read_text()
    head, rest = text.split("<!-- table:begin -->", 1)
    page.write_text(head + "<!-- table:begin -->\n" + "\n".join(table) + "\n<!-- table:end -->" + rest.split("<!-- table:end -->", 1)[1])
    for fname, window, title in (("force_entry.png", (3.0, 8.0), "first contact phase"), ("force_full.png", (0.0, 50.0), "whole run")):
        fig, axes = plt.subplots(len(results), 2, figsize=(11, 2.0 * len(results)), sharex=True)
        for ax, (name, r) in zip(axes, results):
            s = r.signals
            w = (s["t"] >= window[0]) & (s["t"] <= window[1])
            ax[0].plot(s["t"][w], s["F_d"][w, 0], "k", lw=1.0, label="F_d")
            ax[0].plot(s["t"][w], s["F_e"][w, 0], "C3", lw=0.8, label="F_e (actual)")
            ax[0].set_ylabel("F_x (N)")
            ax[0].set_ylim(-5, 160)
            ax[0].set_title(name, fontsize=9, loc="left")
            ax[1].plot(s["t"][w], s["u"][w, 0], "C0", lw=0.6, label="u_1")
            ax[1].plot(s["t"][w], s["u"][w, 1], "C1", lw=0.6, label="u_2")
            ax[1].set_ylabel("u (V)")
            ax[1].set_ylim(-120, 120)
        axes[0, 0].legend(fontsize=7, loc="upper right")
        axes[0, 1].legend(fontsize=7, loc="upper right")
        axes[-1, 0].set_xlabel("time (s)")
        axes[-1, 1].set_xlabel("time (s)")
        fig.suptitle(f"Case 1 under realistic limits: contact force and voltage, {title}", fontsize=11)
        fig.tight_layout()
        fig.savefig(OUT / fname, dpi=90)
        plt.close(fig)
    print("\n".join(table))


if __name__ == "__main__":
    main()
