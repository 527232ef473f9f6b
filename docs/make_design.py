"""Regenerate the table of docs/own-arm.md, section 8 (~5 min): every arm's first 50 s run with its gains
designed from the model (``controller.design = "auto"``, nothing else written) beside the preset's hand
design where it has one.

    python docs/make_design.py

The user-trial arm is the test suite's (tests/_user_arm.py: yaw-pitch-pitch, links 4 / 3 / 1.5 kg, gears
120 / 110 / 100 on the PUMA's motors, a board tilted 15 deg). The table goes between
``<!-- design:begin/end -->`` in docs/own-arm.md.
"""

from __future__ import annotations

import sys
import tempfile
from importlib.metadata import version
from pathlib import Path

import anic
from anic.scenario.design import DESIGNED
from anic.scenario.resolve import arm_gains, load_scenario

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE.parent / "tests"))
import _user_arm  # noqa: E402

ARMS = ["user", "light_arm", "puma3", "puma6", "panda", "planar3"]


def _cells(m):
    if m["diverged"]:
        return [f"diverged at {m['diverged_at_s']:.3f} s", "", "", ""]
    orient = m["rms_orient_err_free_rad"]
    pos = f"{m['rms_pos_err_free_m'] * 1e3:.1f} mm" + ("" if orient is None else f", {orient * 1e3:.1f} mrad")
    return [pos, f"{m['rms_force_err_contact_N']:.2f} N", f"{m['max_abs_voltage_V']:.0f} V", f"{m['rms_voltage_step_V']:.2f} V"]


def _auto(arm, tmp):
    if arm == "user":
        flat = {**load_scenario("puma3"), **_user_arm.place(_user_arm.keys(Path(tmp) / "user_arm.urdf"))}
    else:
        flat = load_scenario(arm)
    # the design replaces the designed keys; the user's arm drops its base's other gains as resolve does (arm_gains)
    drop = (*DESIGNED, "controller.design") if arm != "user" else arm_gains()
    return {**{k: v for k, v in flat.items() if k not in drop}, "controller.design": "auto"}


def main():
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for arm in ARMS:
            cfg = anic.resolve(None, {**_auto(arm, tmp), "simulation.duration": 50.0})
            m = anic.run(config=cfg).metrics
            k1 = ", ".join(f"{x:.0f}" for x in cfg["controller.K_c1"])
            k2 = ", ".join(f"{x:.1f}" for x in sorted(set(cfg["controller.K_c2"])))
            rows.append([f"`{arm}` auto", *_cells(m), f"K_c1 = [{k1}], K_c2 ∈ {{{k2}}}, Λ = {cfg['controller.Lambda_free'][0]:g}"])
            print(rows[-1], flush=True)
            if arm == "user":  # what 0.7 ran: the gains of its base, puma3's hand design
                puma = {k: v for k, v in load_scenario("puma3").items() if k in (*DESIGNED, "controller.design")}
                hand = anic.run(None, {**_auto(arm, tmp), **puma, "simulation.duration": 50.0}).metrics
                rows.append(["`user` with puma3's hand gains (what 0.7 ran)", *_cells(hand), "its base's, written for another arm"])
            else:
                hand = anic.run(arm, {"simulation.duration": 50.0}).metrics
                how = "hand design" if arm != "light_arm" else "Table 1 (the paper's)"
                rows.append([f"`{arm}` as the preset writes it", *_cells(hand), how])
            print(rows[-1], flush=True)
    head = "| arm, gains | position RMS (free) | force RMS (contact) | peak |u| | RMS voltage step | designed gains |\n|---|---:|---:|---:|---:|---|\n"
    table = (
        head
        + "\n".join("| " + " | ".join(r) + " |" for r in rows)
        + f"\n\n(anic {version('anic')}, 50 s each, `python docs/make_design.py`)\n"
    )
    page = HERE / "own-arm.md"
    text = page.read_text()
    a, b = "<!-- design:begin -->\n", "<!-- design:end -->"
    i, j = text.index(a) + len(a), text.index(b)
    page.write_text(text[:i] + table + text[j:])


if __name__ == "__main__":
    main()
