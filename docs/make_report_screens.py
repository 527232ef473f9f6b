"""Regenerate the screenshots of docs/report.md: one page of each kind, opened in headless Chromium.

    python docs/make_report_screens.py          # ~5 min on 2 cores; needs Chromium and playwright

It runs Case 1 (50 s), a comparison of the ANIC with two baselines (50 s), a Monte Carlo study of
64 runs (50 s each) and a tuning of the light arm, whose paper gains diverge (4 generations of 8
candidates x 4 draws, 8 held-out draws; needs ``anic[urdf]``), writes
each directory's report.html (into out/report_screens/) and saves the top of each page as
docs/figures/report_<kind>.png.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import anic

ROOT = Path(__file__).resolve().parent
OUT = ROOT.parent / "out" / "report_screens"


def main() -> None:
    if OUT.exists():
        shutil.rmtree(OUT)
    OUT.mkdir(parents=True)
    anic.write_run(anic.run("case1"), OUT / "run", case="case1")
    anic.compare("case1", only=["anic", "impedance_ct", "force_pi"], out=OUT / "compare")
    anic.run_study("case1", runs=64, out=OUT / "study", batch=64, chunk=64)
    anic.tune("light_arm", out=OUT / "tuning", generations=4, population=8, draws=4, heldout=8)
    from playwright.sync_api import sync_playwright

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=chromium, args=["--no-sandbox", "--disable-gpu", "--disable-background-networking"])
        for kind in ("run", "compare", "study", "tuning"):
            page_path = anic.write_report(OUT / kind)
            page = b.new_page(viewport={"width": 1200, "height": 1500})
            page.goto(page_path.as_uri())
            page.wait_for_selector(".js-plotly-plot .main-svg", timeout=30_000)
            page.screenshot(path=str(ROOT / "figures" / f"report_{kind}.png"))
            print(f"docs/figures/report_{kind}.png from {page_path} ({page_path.stat().st_size / 2**20:.1f} MiB)")
            page.close()
        b.close()


if __name__ == "__main__":
    main()
