"""``anic report``: one self-contained HTML page per result directory, opened in headless Chromium.

The browser checks need Debian's ``chromium`` (``.ci/run`` installs it where apt is usable) and the
``playwright`` package (the test extra); without them they are skipped with the reason."""

from __future__ import annotations

import io
import json
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

import anic
from anic.report import kind_of, rerun_overrides
from anic.studies.montecarlo import read_rows
from conftest import SHORT_DURATION, call_cli

pytestmark = pytest.mark.slow  # a run, a comparison, a study and a tuning are written first (~40 s)

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
KEYS = {"simulation.duration": SHORT_DURATION}
STUDY_KEYS = {"simulation.duration": 5.0}  # into contact (Case 1 meets the wall at 3.7 s): the force windows are not empty


@pytest.fixture(scope="module")
def dirs(tmp_path_factory):
    """One directory of each kind, small: a run (through the CLI's --report), a comparison of two
    entries, a study of 6 runs, a tuning of one generation."""
    root = tmp_path_factory.mktemp("reports")
    code, _, err = call_cli(["run", "case1", "--set", f"simulation.duration={SHORT_DURATION}", "--out", str(root / "run"), "--report"])
    assert code == 0 and "report.html" in err
    anic.compare("case1", KEYS, only=["anic", "impedance_ct"], out=root / "compare")
    anic.run_study("case1", STUDY_KEYS, runs=6, out=root / "study", batch=6, chunk=6)
    # 5 s, into contact: a tuning whose runs have no contact window measures nothing and stops (issue 31)
    anic.tune("case1", STUDY_KEYS, out=root / "tuning", generations=1, population=2, draws=2, heldout=2)
    for k in ("compare", "study", "tuning"):
        anic.write_report(root / k)
    return root


def test_the_kind_of_a_directory_is_read_from_its_files(dirs, tmp_path):
    assert [kind_of(dirs / k) for k in ("run", "compare", "study", "tuning")] == ["run", "compare", "study", "tuning"]
    with pytest.raises(anic.ArgumentError, match="not a directory of anic run, compare, montecarlo or tune"):
        kind_of(tmp_path)
    code, out, err = call_cli(["report", str(tmp_path / "missing")])
    assert code == 2 and err.count("\n") == 1 and "is not a directory" in err


def test_pages_load_nothing_from_outside(dirs):
    """No external script, style, image or link: figures are data URIs, Plotly is inlined (a comparison's pages
    load the one copy in the comparison's directory)."""
    shared = '<script charset="utf-8" src="plotly.min.js"></script>', '<script charset="utf-8" src="../plotly.min.js"></script>'
    for k in ("run", "compare", "study", "tuning", "compare/anic"):
        page = (dirs / k / "report.html").read_text()
        for tag in shared:
            page = page.replace(tag, "")  # the comparison's own copy, checked below
        assert page.count("<script") == page.count('<script type="text/javascript">') + page.count("<script>")  # no src=
        page = re.sub(r"<script\b[^>]*>.*?</script>", "", page, flags=re.S)  # the inlined library's own strings
        tags = re.findall(r"<(?:script|link|img|iframe)\b[^>]*>", page)
        assert not [t for t in tags if re.search(r"\b(?:src|href)\s*=\s*['\"]?(?:https?:)?//", t)], k
        assert [h for h in re.findall(r"<a [^>]*href='([^']+)'", page) if "//" in h] == []
        assert f"anic {anic.__version__}" in page
    # a comparison's entries have their own pages, linked from it, and all share one copy of Plotly
    assert (dirs / "compare" / "anic" / "report.html").is_file() and "href='anic/report.html'" in (
        dirs / "compare" / "report.html"
    ).read_text()
    js = dirs / "compare" / "plotly.min.js"
    assert js.stat().st_size > 1e6 and "Plotly" in js.read_text()[:5000]
    assert shared[0] in (dirs / "compare" / "report.html").read_text()
    for n in ("anic", "impedance_ct"):
        page = dirs / "compare" / n / "report.html"
        assert shared[1] in page.read_text() and page.stat().st_size < js.stat().st_size  # the library is not in it


def tmp_path_factory_page(dirs) -> str:
    """The study's page written into another directory beside it: its commands name the study from there."""
    out = dirs / "pages" / "study.html"
    out.parent.mkdir(exist_ok=True)
    return anic.write_report(dirs / "study", out).read_text()


def test_a_studys_rerun_command_reproduces_its_worst_run(dirs):
    rows = {r["run"]: r for r in read_rows(dirs / "study")}
    page = (dirs / "study" / "report.html").read_text()
    first = int(re.search(r"<table class='metrics' id='worst'>.*?<tr><th>(\d+)</th>", page, re.S).group(1))
    over = rerun_overrides(dirs / "study", first)
    assert over and all(f"--set {k}=" in page for k in over)
    # relative to the page's directory (issue 31): a page that is sent still reruns from where it is unpacked
    cmds = re.findall(r"<code class='rerun'>(.*?)</code>", page)
    assert cmds and all(c.startswith("anic run config.toml --set ") and str(dirs) not in c for c in cmds), cmds[:1]
    elsewhere = tmp_path_factory_page(dirs)
    assert "anic run ../study/config.toml --set " in elsewhere
    res = anic.run(dirs / "study" / "config.toml", over)
    for key in ("rms_pos_err_free_m", "rms_force_err_contact_N", "max_abs_voltage_V"):
        assert res.metrics[key] is not None and math.isclose(res.metrics[key], rows[first][key], rel_tol=1e-6), key


# --------------------------------------------------------------------------- in a real browser


@pytest.fixture(scope="module")
def browser():
    if CHROMIUM is None:
        pytest.skip("Chromium is not installed (Debian's chromium package; .ci/run installs it where apt-get works)")
    sync = pytest.importorskip("playwright.sync_api", reason="playwright is not installed (pip install -e '.[test]')")
    with sync.sync_playwright() as p:
        b = p.chromium.launch(
            executable_path=CHROMIUM,
            args=[
                "--no-sandbox",
                "--disable-gpu",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--no-first-run",
            ],
        )
        yield b
        b.close()


def _not_blank(png: bytes) -> bool:
    from PIL import Image

    a = np.asarray(Image.open(io.BytesIO(png)).convert("L"), dtype=float)
    return a.size > 0 and a.std() > 3.0


def _json_values(kind: str, d: Path) -> dict:
    """The values the page's cells claim, looked up in the directory's own JSON by their key."""
    if kind == "run":
        return json.loads((d / "metrics.json").read_text())
    if kind == "compare":
        res = json.loads((d / "comparison.json").read_text())
        return {f"{n}.{k}": v for n, m in res.items() for k, v in m.items()}
    src = json.loads((d / ("summary.json" if kind == "study" else "tune.json")).read_text())

    def flat(x, pre=""):
        out = {}
        for k, v in x.items() if isinstance(x, dict) else []:
            out.update(flat(v, f"{pre}{k}.")) if isinstance(v, dict) else out.__setitem__(f"{pre}{k}", v)
        return out

    return flat(src)


@pytest.mark.parametrize("kind, plots", [("run", 3), ("compare", 2), ("study", 2), ("tuning", 1)])
def test_each_page_renders_in_chromium(dirs, browser, kind, plots):
    d = dirs / kind
    page = browser.new_page(viewport={"width": 1200, "height": 900})
    errors, outside = [], []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("requestfailed", lambda r: errors.append(f"failed request {r.url[:80]}"))
    page.on("request", lambda r: outside.append(r.url) if not r.url.startswith(("file:", "data:", "about:")) else None)
    page.goto((d / "report.html").as_uri())
    page.wait_for_load_state("load")
    page.wait_for_selector(".js-plotly-plot .main-svg", timeout=20_000)
    assert errors == [] and outside == []
    # every figure decoded and drawn
    imgs = page.query_selector_all("figure img")
    assert imgs, "no figures"
    for img in imgs:
        assert img.evaluate("i => i.complete && i.naturalWidth > 0"), img.get_attribute("alt")
        assert _not_blank(img.screenshot()), img.get_attribute("alt")
    # every interactive plot drawn, with its traces
    divs = page.query_selector_all(".js-plotly-plot")
    assert len(divs) == plots
    for div in divs:
        assert div.evaluate("d => d.querySelectorAll('.scatterlayer .trace').length") >= 1
        assert _not_blank(div.screenshot())
    # the numbers of the page are the directory's numbers
    cells = page.eval_on_selector_all("[data-key]", "els => els.map(e => [e.dataset.key, e.dataset.value])")
    truth = _json_values(kind, d)
    checked = 0
    for key, raw in cells:
        if key in truth:
            v, t = json.loads(raw), truth[key]
            assert v == t or (isinstance(v, float) and isinstance(t, float) and math.isnan(v) and math.isnan(t)), key
            checked += 1
    assert checked >= 4, cells
    page.close()
