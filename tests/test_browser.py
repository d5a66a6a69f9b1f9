"""The HTML report as a reader sees it: loaded from file:// in a real headless Chromium (Debian's
chromium and chromium-driver, which `make test` installs when missing), driven by Selenium.

Every image loads (naturalWidth > 0), the browser logs no console error, every internal link
(#anchor or a relative file) resolves, every figure sits right after a table or another figure,
and a screenshot of the first screen is kept: in the test's tmp folder and, for a person to
look at, in out/test-artefacts/report-first-screen.png (git-ignored).

The interactive views (view.html of run, replay, compare and identify) likewise: the plot renders with no
console error, its series have points, its reversal and trigger markers are those of the page's
data (the trace's exact times), and clicking a reversal's link zooms the time axis to it, where
the series are then drawn sample by sample; a screenshot of each zoomed view is kept in
out/test-artefacts/.

Without chromium the test is skipped with a message saying how to install it - except under
CI (the CI variable set), where a missing browser is a failure: there it must run.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from urllib.parse import unquote, urlparse

import pytest
from typer.testing import CliRunner

from milrig.cli import app

REPO = Path(__file__).resolve().parents[1]
ARTEFACTS = REPO / "out" / "test-artefacts"
SCREEN = (1280, 900)
CHROMIUM_FLAGS = ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                  "--disable-background-networking", "--disable-component-update",
                  "--disable-sync", "--no-first-run", "--disable-default-apps",
                  "--disable-extensions", f"--window-size={SCREEN[0]},{SCREEN[1]}")


def _missing(what: str) -> None:
    message = (f"{what}: the browser test needs Debian's chromium and chromium-driver "
               "(make test installs them: apt-get install -y chromium chromium-driver) and "
               "selenium (the dev extra)")
    if os.environ.get("CI"):
        pytest.fail(message)
    pytest.skip(message)


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> Path:
    """A small report: Table 2 over two seeds (its two figures, its tables and links)."""
    out = tmp_path_factory.mktemp("browser-report")
    res = CliRunner().invoke(app, ["reproduce", "table2", "--seeds", "2", "--out", str(out)])
    assert res.exit_code == 0, (res.output, res.exception)
    return out / "report.html"


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    driver_path = shutil.which("chromedriver")
    if chromium is None or driver_path is None:
        _missing("no chromium" if chromium is None else "no chromedriver")
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        _missing("no selenium")
    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    for flag in CHROMIUM_FLAGS:
        options.add_argument(flag)
    options.add_argument(f"--user-data-dir={tmp_path_factory.mktemp('chromium-profile')}")
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(options=options, service=Service(executable_path=driver_path))
    driver.set_page_load_timeout(60)
    try:
        yield driver
    finally:
        driver.quit()


@pytest.fixture(scope="module")
def page(browser, report):
    browser.get(report.as_uri())
    browser.execute_script("return document.readyState")
    return browser


def test_every_image_loads(page, report):
    images = page.execute_script(
        "return Array.from(document.images).map(i => [i.alt, i.complete, i.naturalWidth]);")
    pngs = sorted(p.stem for p in report.parent.glob("*.png"))
    assert sorted(alt for alt, _, _ in images) == pngs
    broken = [alt for alt, complete, width in images if not complete or width <= 0]
    assert not broken, broken


def test_no_console_errors(page):
    page.execute_script("return 1;")
    errors = [e for e in page.get_log("browser") if e.get("level") == "SEVERE"]
    assert not errors, errors


def test_every_internal_link_resolves(page, report):
    links = page.execute_script(
        "return Array.from(document.links).map(a => [a.getAttribute('href'), a.href]);")
    assert links, "the report links nothing"
    assert any(h.startswith("#") for h, _ in links), "no contents links"
    for href, resolved in links:
        url = urlparse(resolved)
        assert url.scheme == "file", f"{href}: leaves the report ({resolved})"
        target = Path(unquote(url.path))
        if href.startswith("#"):
            assert target == report, href
            found = page.execute_script("return document.getElementById(arguments[0]) !== null;",
                                        unquote(url.fragment))
            assert found, f"{href}: no element with that id"
        else:
            assert target.exists(), f"{href}: {target} does not exist"


def test_each_figure_follows_its_table(page):
    """A figure sits beside what it illustrates: right after a table or another figure."""
    before = page.execute_script(
        "return Array.from(document.querySelectorAll('figure')).map(f => "
        "f.previousElementSibling ? f.previousElementSibling.tagName : null);")
    assert before, "no figure"
    assert set(before) <= {"TABLE", "FIGURE"}, before


def test_screenshot_of_the_first_screen(page, tmp_path):
    shot = tmp_path / "report-first-screen.png"
    assert page.save_screenshot(str(shot))
    data = shot.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
    width = int.from_bytes(data[16:20], "big")
    assert width >= SCREEN[0] // 2, width
    ARTEFACTS.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(shot, ARTEFACTS / shot.name)


# --- view.html: the interactive views of run, replay, compare and identify --------------------------------

VIEW_WAIT = 30   # s: plotly.js parses 4.8 MB of script first
VIEWS = ("run", "replay", "compare", "identify")


@pytest.fixture(scope="module")
def view_pages(tmp_path_factory) -> dict[str, Path]:
    """The views of a short compensated run, of its replay, of a small compare and of the
    identification of an uncompensated log with a rest lead-in."""
    out = tmp_path_factory.mktemp("browser-views")
    short = ["--set", "sim.duration=6"]
    for args in (["run", "--set", "compensator.kind=complete", *short, "--out", str(out / "run")],
                 ["replay", str(out / "run" / "trace.parquet"), "--out", str(out / "replay")],
                 ["compare", "--kinds", "none,complete", "--seeds", "1", "--vary", "none", *short,
                  "--out", str(out / "compare")],
                 ["run", "--set", "scenario.rest=2", "--set", "sim.duration=14", "--out",
                  str(out / "log")],
                 ["identify", str(out / "log" / "trace.parquet"), "--no-plant", "--out",
                  str(out / "identify")]):
        res = CliRunner().invoke(app, args)
        assert res.exit_code == 0, (args, res.output, res.exception)
    return {name: out / name / "view.html" for name in VIEWS}


def _open_view(browser, path: Path):
    from selenium.webdriver.support.ui import WebDriverWait

    browser.get_log("browser")   # drop what earlier pages logged
    browser.get(path.as_uri())
    WebDriverWait(browser, VIEW_WAIT).until(lambda d: d.execute_script(
        "var g = document.getElementById('milrig-view');"
        "return g !== null && g.getAttribute('data-ready') === '1';"))
    return browser


PLOT_STATE = """
var g = document.getElementById('milrig-view');
return {range: g._fullLayout.xaxis.range.slice(),
        traces: g._fullData.map(function (t) {
          return {name: t.name, meta: t.meta || null, n: t.x ? t.x.length : 0,
                  x: (t.meta && t.meta.marker) ? Array.from(t.x) : null}; }),
        svgTraces: g.querySelectorAll('.scatterlayer .trace').length};
"""


@pytest.mark.parametrize("name", VIEWS)
def test_a_view_renders_its_trace_and_markers(browser, view_pages, name):
    from milrig.io import views

    page = _open_view(browser, view_pages[name])
    errors = [e for e in page.get_log("browser") if e.get("level") == "SEVERE"]
    assert not errors, errors
    state = page.execute_script(PLOT_STATE)
    series = [t for t in state["traces"] if t["meta"] and t["meta"].get("series")]
    assert series and all(t["n"] > 100 for t in series), series
    assert state["svgTraces"] >= len(series)
    data = views.read_data(view_pages[name])
    marks = {t["meta"]["marker"]: t for t in state["traces"]
             if t["meta"] and t["meta"].get("marker")}
    assert marks["reversal"]["x"] == pytest.approx(data["reversals"], abs=1e-9)
    assert len(data["reversals"]) > 10
    triggers = sorted(x for t in state["traces"] if t["meta"] and
                      t["meta"].get("marker") == "trigger" for x in t["x"])
    expected = sorted(x for v in data["triggers"].values() for x in v)
    assert triggers and triggers == pytest.approx(expected, abs=1e-9)
    if name != "compare":
        assert "window" in marks and len(marks["window"]["x"]) > 4 * len(data["window"]["start"])


@pytest.mark.parametrize("name", VIEWS)
def test_a_reversals_link_zooms_to_it(browser, view_pages, name):
    from milrig.io import views

    page = _open_view(browser, view_pages[name])
    before = page.execute_script(PLOT_STATE)
    links = page.find_elements("css selector", "a.reversal")
    data = views.read_data(view_pages[name])
    assert len(links) == len(data["reversals"])
    i = len(links) // 2
    page.execute_script("arguments[0].scrollIntoView(); arguments[0].click();", links[i])
    t = data["reversals"][i]
    from selenium.webdriver.support.ui import WebDriverWait

    WebDriverWait(page, 10).until(lambda d: d.execute_script(
        "return document.getElementById('milrig-view')._fullLayout.xaxis.range[0];") > 0.5 *
        (before["range"][0] + t))
    after = page.execute_script(PLOT_STATE)
    assert after["range"] == pytest.approx([t - views.ZOOM_HALF, t + views.ZOOM_HALF], abs=1e-6)
    assert before["range"][1] - before["range"][0] > 4.0   # the whole trace before
    # zoomed in, the series are drawn sample by sample (0.3 s at 1 kHz), not as the envelope
    series = [s for s in after["traces"] if s["meta"] and s["meta"].get("series")]
    assert all(300 <= s["n"] <= 310 for s in series), [s["n"] for s in series]
    errors = [e for e in page.get_log("browser") if e.get("level") == "SEVERE"]
    assert not errors, errors
    shot = ARTEFACTS / f"view-{name}-zoomed.png"
    ARTEFACTS.mkdir(parents=True, exist_ok=True)
    assert page.save_screenshot(str(shot))
