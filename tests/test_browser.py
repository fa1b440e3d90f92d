"""The HTML reports in a real browser: headless Chromium opens each one.

Checks per page: it loads without console errors; every figure rendered (a Plotly graph
in each figure block, with traces that have data, and drawn: SVG paths for the Bode
diagrams and heat maps, a WebGL canvas of non-zero size for the 3-D mode shapes); a hover
shows values; a legend click toggles a variant; the 3-D animation plays; a screenshot is
written under the test's temporary directory. The analyze page's tables show the numbers
of ``summary.json`` and embed it verbatim. A page with a broken figure must fail the same
checks (the checks can fail).

Browser: Debian's ``chromium`` and ``chromium-driver`` (``.ci/run`` installs them) through
selenium; never a downloaded browser. Without them the tests skip, saying why, except on
CI (``CI=true``), where they fail.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import re
import shutil
import tempfile
import time
from pathlib import Path

import pytest

from platvib.cli.main import main

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMEDRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"
FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    # WebGL (the 3-D mode shapes) on the CPU: SwiftShader, shipped with Chromium
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--window-size=1300,1000",
)


def _no_browser(reason: str):
    text = f"no headless browser: {reason} (apt-get install chromium chromium-driver)"
    if os.environ.get("CI") == "true":
        pytest.fail(f"CI must run the browser test: {text}")
    pytest.skip(text)


@pytest.fixture(scope="module")
def browser():
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError as exc:
        _no_browser(f"selenium is not installed ({exc})")
    for path in (CHROMIUM, CHROMEDRIVER):
        if not os.path.isfile(path):
            _no_browser(f"{path} is missing")
    profile = tempfile.mkdtemp(prefix="platvib-chromium-")
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in FLAGS + (f"--user-data-dir={profile}",):
        opts.add_argument(flag)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    try:
        driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
    except Exception as exc:  # a browser that cannot start is no browser
        _no_browser(f"Chromium did not start: {exc}")
    driver.set_page_load_timeout(300)
    driver.set_script_timeout(120)
    yield driver
    driver.quit()
    shutil.rmtree(profile, ignore_errors=True)


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    """One report per command, made by the command line (small problems, a few seconds)."""
    d = tmp_path_factory.mktemp("reports")
    sweep = d / "sweep"
    runs = {
        "analyze": ["analyze", "--out", str(d / "out")],
        "modes": ["modes", "--modes", "1,2,5"],
        "frf": ["frf", "--output", "ee_z", "--points", "80", "--log"],
        "isolate": ["isolate", "--configs", "default", "--points", "60", "--no-plots"],
        "verify": ["verify", "--rigid", "--fmin", "5", "--fmax", "20", "--points", "3"],
        "map": ["map", str(sweep), "--x", "theta2", "--y", "theta3", "--value", "f1_hz"],
    }
    runs["verify"] += ["--linear", "--no-plot"]
    runs["map"] += ["-o", str(d / "map.png")]
    grid = "theta2=-1.5:-0.5:5,theta3=0.5:1.5:4"
    pages = {}
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        assert main(["sweep", "--grid", grid, "--out", str(sweep), "--json"]) == 0
        for name, argv in runs.items():
            pages[name] = d / f"{name}.html"
            assert main(argv + ["--json", "--html", str(pages[name])]) == 0, name
    return pages, d


# --------------------------------------------------------------------------- page checks

_FIGURES_JS = """
const out = [];
for (const block of document.querySelectorAll('.platvib-figure')) {
  const gd = block.querySelector('.js-plotly-plot');
  if (!gd) { out.push({id: block.dataset.figure, plot: false}); continue; }
  const traces = (gd._fullData || []).map(t => {
    const v = t.type === 'heatmap' ? t.z : t.x;
    return {type: t.type || 'scatter', points: v ? v.length : 0, visible: t.visible};
  });
  const canvases = Array.from(gd.querySelectorAll('canvas')).map(c => c.width * c.height);
  const paths = Array.from(gd.querySelectorAll('.scatterlayer .trace path.js-line'))
      .filter(p => (p.getAttribute('d') || '').length > 10).length;
  const heat = gd.querySelectorAll('.heatmaplayer image, .hm image').length;
  out.push({id: gd.id, plot: true, traces: traces, canvases: canvases, paths: paths,
            heat: heat, frames: (gd._transitionData && gd._transitionData._frames || []).length,
            three: !!(gd._fullLayout && gd._fullLayout.scene)});
}
return out;
"""


def _severe(driver) -> list[str]:
    return [e["message"] for e in driver.get_log("browser") if e["level"] == "SEVERE"]


def _wait(driver, script: str, timeout: float = 60.0, stop=None):
    """Poll a JS expression until it is truthy, or ``stop()`` is; return its value (or the
    last one)."""
    end = time.monotonic() + timeout
    value = None
    while time.monotonic() < end:
        value = driver.execute_script(script)
        if value or (stop is not None and stop()):
            return value
        time.sleep(0.25)
    return value


def check_page(driver, path: Path, shot: Path) -> list[dict]:
    """Open a report; assert no console error and every figure drawn; write a screenshot."""
    driver.get_log("browser")  # drop what an earlier page left
    driver.get(path.resolve().as_uri())
    blocks = driver.execute_script("return document.querySelectorAll('.platvib-figure').length")
    assert blocks > 0, f"{path.name}: no figure on the page"
    # a figure is drawn once Plotly has laid it out (2-D: SVG paths; 3-D: a canvas); a
    # console error ends the wait at once (a failed script never draws its figure)
    errors: list[str] = []

    def failed() -> bool:
        errors.extend(_severe(driver))
        return bool(errors)

    _wait(
        driver,
        "return Array.from(document.querySelectorAll('.platvib-figure')).every(b => {"
        " const g = b.querySelector('.js-plotly-plot'); return g && g._fullLayout; })",
        stop=failed,
    )
    figures = driver.execute_script(_FIGURES_JS)
    errors += _severe(driver)
    assert not errors, f"{path.name}: console errors: {errors}"
    assert len(figures) == blocks
    for fig in figures:
        assert fig["plot"], f"{path.name}: figure {fig['id']} was not rendered"
        shown = [t for t in fig["traces"] if t["visible"] is True]  # hidden ones carry no data
        assert shown and all(t["points"] > 0 for t in shown), fig
        if fig["three"]:
            assert fig["canvases"] and max(fig["canvases"]) > 0, f"{fig['id']}: no WebGL canvas"
            assert fig["frames"] > 0, f"{fig['id']}: no animation frames"
        elif any(t["type"] == "heatmap" for t in fig["traces"]):
            assert fig["heat"] > 0, f"{fig['id']}: heat map not drawn"
        else:
            assert fig["paths"] > 0, f"{fig['id']}: no curve drawn"
    driver.save_screenshot(str(shot))
    assert shot.stat().st_size > 10_000
    return figures


def _hover_bode(driver, div_id: str) -> str:
    """Move the real mouse over the magnitude panel; return the hover label's text."""
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    gd = driver.find_element(By.ID, div_id)
    driver.execute_script("arguments[0].scrollIntoView({block: 'center'})", gd)
    drag = gd.find_element(By.CSS_SELECTOR, ".nsewdrag")  # the first (magnitude) subplot
    for dx in (-0.3, 0.0, 0.3, -0.45, -0.15, 0.15, 0.45):
        ActionChains(driver).move_to_element_with_offset(
            drag, int(dx * drag.size["width"]), 0
        ).perform()
        text = _wait(
            driver,
            f"return Array.from(document.getElementById('{div_id}')"
            ".querySelectorAll('.hoverlayer text')).map(t => t.textContent).join(' | ')",
            timeout=5,
        )
        if text:
            return text
    return ""


def _legend_toggle(driver, div_id: str) -> tuple:
    """Click the first legend entry; return the first trace's visibility before and after."""
    from selenium.webdriver.common.by import By

    gd = driver.find_element(By.ID, div_id)
    vis = f"return document.getElementById('{div_id}')._fullData[0].visible"
    before = driver.execute_script(vis)
    gd.find_element(By.CSS_SELECTOR, ".legend .traces .legendtoggle").click()
    after = _wait(driver, vis + " === 'legendonly' ? 'legendonly' : ''", timeout=10)
    return before, after


# --------------------------------------------------------------------------- tests


@pytest.mark.slow
def test_analyze_report(browser, reports, tmp_path):
    pages, d = reports
    figures = check_page(browser, pages["analyze"], tmp_path / "analyze.png")
    bode = [f for f in figures if not f["three"]]
    three = [f for f in figures if f["three"]]
    assert len(bode) == 2 and len(three) == 2  # theta6 and ee_z; modes of both variants
    text = _hover_bode(browser, bode[1]["id"])
    assert "Hz" in text and "dB" in text and "m/m" in text, text
    assert _legend_toggle(browser, bode[1]["id"]) == (True, "legendonly")
    # the 3-D animation plays: the arm's drawn points move
    gd = three[0]["id"]
    arm = f"return JSON.stringify(document.getElementById('{gd}')._fullData.map(t => t.z))"
    start = browser.execute_script(arm)
    browser.execute_script(
        f"Array.from(document.getElementById('{gd}').querySelectorAll('.updatemenu-button'))"
        ".find(b => b.textContent.trim() === 'play').dispatchEvent(new MouseEvent('click', "
        "{bubbles: true}))"
    )
    moved = _wait(browser, arm + " !== " + json.dumps(start))
    assert moved, "the 3-D animation did not move"
    browser.save_screenshot(str(tmp_path / "analyze-playing.png"))
    assert not _severe(browser)
    # the numbers: embedded summary == summary.json; the tables show them
    summary = json.loads((d / "out" / "summary.json").read_text())
    embedded = json.loads(
        browser.execute_script("return document.getElementById('summary').textContent")
    )
    assert embedded == _nan_to_none(summary)
    for variant, entry in summary["variants"].items():
        rows = _table(browser, f"modes-{variant}")
        assert len(rows) == len(entry["natural_frequencies_hz"])
        for row, fn, fd, zeta in zip(
            rows,
            entry["natural_frequencies_hz"],
            entry["damped_frequencies_hz"],
            entry["damping_ratios"],
        ):
            assert [float(x) for x in row[1:4]] == pytest.approx([fn, fd, zeta], rel=1e-7)
    peaks = _table(browser, "peaks")
    for row in peaks:
        p = summary["variants"][row[0]]["peaks"][row[1]]
        assert row[5] in ("yes", "no") and (row[5] == "yes") == p["at_band_edge"]
        got = [float(x) for x in row[3:5] + row[6:8]]
        want = [p["magnitude"], p["frequency_hz"], p["grid_magnitude"], p["grid_frequency_hz"]]
        assert got == pytest.approx(want, rel=1e-7)
    assert len(peaks) == 2 * len(summary["variants"])


@pytest.mark.parametrize("name", ["modes", "frf", "isolate", "verify", "map"])
@pytest.mark.slow
def test_command_reports(browser, reports, tmp_path, name):
    pages, _ = reports
    figures = check_page(browser, pages[name], tmp_path / f"{name}.png")
    provenance = _table(browser, "provenance")
    assert any(row[0] == "command" and row[1].startswith("platvib ") for row in provenance)
    if name in ("frf", "isolate", "verify"):
        div = next(f["id"] for f in figures if not f["three"])
        assert "Hz" in _hover_bode(browser, div)
        if name != "frf":  # several variants: toggle one
            assert _legend_toggle(browser, div) == (True, "legendonly")
    if name == "modes":
        assert len(figures) == 1 and figures[0]["three"]
    if name == "frf":
        doc = json.loads(
            browser.execute_script("return document.getElementById('summary').textContent")
        )
        rows = _table(browser, "frf")
        assert [float(r[1]) for r in rows] == pytest.approx(doc["magnitude"], rel=1e-7)


@pytest.mark.slow
def test_broken_figure_fails_the_checks(browser, reports, tmp_path):
    """A figure whose script fails: the checks must see it (console error, no plot)."""
    pages, _ = reports
    text, count = re.subn(
        r'Plotly\.newPlot\(\s*"platvib-fig-1"',
        'Plotly.noSuchCall("platvib-fig-1"',
        pages["frf"].read_text(),
    )
    assert count == 1
    broken = tmp_path / "broken.html"
    broken.write_text(text)
    with pytest.raises(AssertionError, match="console errors|not rendered"):
        check_page(browser, broken, tmp_path / "broken.png")


def _table(driver, name: str) -> list[list[str]]:
    return driver.execute_script(
        f"return Array.from(document.querySelectorAll('table[data-name=\"{name}\"] tr'))"
        ".slice(1).map(r => Array.from(r.cells).map(c => c.textContent))"
    )


def _nan_to_none(obj):
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _nan_to_none(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_nan_to_none(v) for v in obj]
    return obj


@pytest.mark.slow
def test_control_report(browser, tmp_path):
    """``control --html`` (the simple page: its JSON document as a table, embedded)."""
    page = tmp_path / "control.html"
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        assert main(["control", "--controller", "skyhook", "--json", "--html", str(page)]) == 0
    browser.get_log("browser")
    browser.get(page.resolve().as_uri())
    assert not _severe(browser)
    embedded = json.loads(
        browser.execute_script("return document.getElementById('summary').textContent")
    )
    assert embedded == _nan_to_none(json.loads(out.getvalue()))
    assert len(_table(browser, "summary")) > 5
    browser.save_screenshot(str(tmp_path / "control.png"))


@pytest.mark.slow
def test_a_model_named_like_markup_is_text_on_the_page(browser, tmp_path):
    """A model named ``<!--<script>`` (the name check accepts it) broke the page's embedded
    JSON: the summary no longer parsed. The browser must show the name as text and parse
    the summary."""
    from platvib.model.spec import resolve_model_path

    name = "<!--<script>"
    text = resolve_model_path("paper").read_text()
    head, tail = text.split('name = "paper"', 1)
    model = tmp_path / "hostile.toml"
    model.write_text(f"{head}name = {json.dumps(name)}{tail}")
    page = tmp_path / "modes.html"
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        assert main(["modes", str(model), "--json", "--html", str(page)]) == 0
    check_page(browser, page, tmp_path / "modes.png")
    doc = browser.execute_script(
        "return JSON.parse(document.getElementById('summary').textContent)"
    )
    assert doc["model"] == name
    assert name in browser.execute_script("return document.querySelector('h1').textContent")
    provenance = _table(browser, "provenance")
    assert ["model", name] in [row[:2] for row in provenance]
