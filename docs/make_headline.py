"""Regenerate the headline tables of README.md and docs/results.md (between their markers) and
the Case 1 figures shown in docs/results.md (docs/figures/case1*/).

    python docs/make_headline.py            # ~30 s on a 2-core machine

Runs Cases 1-3 with the defaults (corrected), Case 1 as printed, and Case 1 with the 0.2
release's settings (Table 1's observer network rate, D23; no bumpless switches, D24), 50 s each.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import anic
from anic.scenario.resolve import VARIANTS

ROOT = Path(__file__).resolve().parents[1]
BEGIN, END = "<!-- headline:begin -->", "<!-- headline:end -->"

ROWS = [  # (metric, label, scale, unit, digits)
    ("rms_pos_err_free_m", "free-space position error RMS (t ≥ 2 s)", 1e3, "mm", 1),
    ("rms_force_err_contact_N", "force error RMS in contact (≥ 0.5 s after entry)", 1.0, "N", 2),
    ("max_abs_force_err_contact_N", "force error max, same window", 1.0, "N", 2),
    ("rms_vel_obs_err_rad_s", "velocity-estimate error RMS (t ≥ 1 s)", 1.0, "rad/s", 3),
    ("rms_current_obs_err_A", "current-estimate error RMS (t ≥ 1 s)", 1.0, "A", 2),
    ("max_abs_voltage_V", "max abs voltage (t ≥ 1 s)", 1.0, "V", 0),
    ("rms_voltage_step_V", "RMS voltage change per sample (t ≥ 1 s)", 1.0, "V", 1),
]


def _fmt(v, scale, unit, digits):
    if v is None:
        return "–"
    x = v * scale
    if not math.isfinite(x):
        return "–"
    if unit == "mm" and abs(x) >= 1000:
        return f"{x / 1000:.2f} m"
    if abs(x) >= 1e4:
        e = int(math.floor(math.log10(abs(x))))
        return f"{x / 10**e:.1f}·10{str(e).translate(str.maketrans('0123456789', '⁰¹²³⁴⁵⁶⁷⁸⁹'))} {unit}"
    return f"{x:.{digits}f} {unit}"


FIGURES = {"case1": ("fig01_positions", "fig05_force", "fig06_workspace", "fig07_weights"), "case1_as_printed": ("fig01_positions",)}


def figures(name: str, r) -> None:
    """The figures of docs/results.md (docs/figures/NAME/) from run ``r``."""
    import shutil
    import tempfile

    from anic.results.figures import make_figures

    with tempfile.TemporaryDirectory() as tmp:
        make_figures(r.signals, r.weights, r.config, tmp, case="Case 1")
        dst = ROOT / "docs" / "figures" / name
        dst.mkdir(parents=True, exist_ok=True)
        for stem in FIGURES[name]:
            shutil.copy(Path(tmp) / f"{stem}.png", dst / f"{stem}.png")


def table() -> str:
    runs = [
        ("Case 1", anic.run("case1")),
        ("Case 2", anic.run("case2")),
        ("Case 3", anic.run("case3")),
        ("Case 1, 0.2 settings", anic.run("case1", VARIANTS["0.2"])),
        ("Case 1 as printed", anic.run("case1", variant="as_printed")),
    ]
    lines = ["| metric | " + " | ".join(n for n, _ in runs) + " |", "|---" * (len(runs) + 1) + "|"]
    for key, label, scale, unit, digits in ROWS:
        cells = []
        for _, r in runs:
            m = r.metrics
            if key == "rms_force_err_contact_N" and m[key] is None:
                cells.append("no regulated contact")
            else:
                cells.append(_fmt(m[key], scale, unit, digits))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    figures("case1", runs[0][1])
    figures("case1_as_printed", runs[-1][1])
    div = [n for n, r in runs if r.metrics["diverged"]]
    bad = [n for n, r in runs if not r.metrics["diverged"] and r.metrics["not_regulating"]]
    note = f"\nDiverged: {', '.join(div)}.\n" if div else ""
    note += (
        f"\nNot regulating (bounded, but flagged by the health rule of docs/metrics.md; exit status 4): {', '.join(bad)}.\n" if bad else ""
    )
    return "\n".join(lines) + "\n" + note


def replace(path: Path, body: str) -> None:
    text = path.read_text()
    if BEGIN not in text or END not in text:
        raise SystemExit(f"{path} lacks the markers {BEGIN} / {END}")
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    path.write_text(head + BEGIN + "\n" + body + END + tail)


if __name__ == "__main__":
    t = table()
    for p in (ROOT / "README.md", ROOT / "docs" / "results.md"):
        replace(p, t)
    print(re.sub(r"\n+$", "", t))
