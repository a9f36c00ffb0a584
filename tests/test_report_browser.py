"""The HTML report in a real browser: Debian's headless chromium driven by playwright.

Opens index.html and a run page from file:// (no server), and checks: no console errors or
page errors, no request leaves file:// / data:, every image decodes (naturalWidth > 0), the
tables list the expected run_ids, sorting by a column works, and a screenshot is a real PNG.

Needs /usr/bin/chromium (``.ci/install-browser``) and the ``playwright`` Python package (used
only as a driver of that chromium: no browser download). Without them the test skips with the
reason, unless the CI environment variable is set, where their absence is a failure.
"""
from __future__ import annotations

import importlib.util
import os
import struct
from pathlib import Path

import pytest

from test_report import HOSTILE, make_batch  # the batch of honest small simulations

from cosim.report import write_report

CHROMIUM = Path("/usr/bin/chromium")
FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def _require_browser():
    problems = []
    if not CHROMIUM.exists():
        problems.append(f"{CHROMIUM} is missing (run .ci/install-browser)")
    if importlib.util.find_spec("playwright") is None:
        problems.append("the playwright package is missing (pip install playwright)")
    if problems:
        if os.environ.get("CI"):
            pytest.fail("CI is set but the browser test cannot run: " + "; ".join(problems))
        pytest.skip("; ".join(problems))


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    assert data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


@pytest.fixture(scope="module")
def browser_page(tmp_path_factory):
    _require_browser()
    from playwright.sync_api import sync_playwright

    tmp = tmp_path_factory.mktemp("browser")
    folder = tmp / "batch"
    ids = make_batch(folder)
    index = write_report(folder)
    with sync_playwright() as pw:
        ctx = pw.chromium.launch_persistent_context(
            str(tmp / "profile"), executable_path=str(CHROMIUM), headless=True, args=FLAGS,
            viewport={"width": 1280, "height": 900})
        try:
            page = ctx.new_page()
            log = {"console": [], "errors": [], "requests": []}
            page.on("console", lambda m: log["console"].append((m.type, m.text)))
            page.on("pageerror", lambda e: log["errors"].append(str(e)))
            page.on("request", lambda r: log["requests"].append(r.url))
            yield page, log, folder, ids, index, tmp
        finally:
            ctx.close()


def _open(page, log, path: Path):
    for v in log.values():
        v.clear()
    page.goto(path.as_uri(), wait_until="load")
    page.wait_for_function("Array.from(document.images).every(i => i.complete)")


def _check_clean(page, log, path):
    assert page.evaluate("document.compatMode") == "CSS1Compat", f"{path} renders in quirks mode"
    errors = [t for kind, t in log["console"] if kind == "error"] + log["errors"]
    assert not errors, f"{path}: console errors {errors}"
    foreign = [u for u in log["requests"] if not u.startswith(("file://", "data:"))]
    assert not foreign, f"{path} requested {foreign}"
    images = page.evaluate("Array.from(document.images).map(i => [i.alt, i.naturalWidth])")
    assert images, f"{path} shows no figure"
    broken = [alt for alt, w in images if not w > 0]
    assert not broken, f"{path}: images that did not load: {broken}"
    return images


def test_index_in_browser(browser_page):
    page, log, folder, ids, index, tmp = browser_page
    _open(page, log, index)
    images = _check_clean(page, log, index)
    assert any("Liftoff" in alt for alt, _ in images)
    listed = page.eval_on_selector_all("#summary tbody tr td:first-child",
                                       "cells => cells.map(c => c.textContent)")
    assert sorted(listed) == sorted(ids)
    # The hostile run_id is text, not markup: no element was created from it.
    assert HOSTILE in listed and page.evaluate("document.scripts.length") == 1
    assert page.evaluate("document.querySelectorAll('img[src=x]').length") == 0
    shot = tmp / "index.png"
    page.screenshot(path=str(shot), full_page=True)
    w, h = _png_size(shot)
    assert w >= 1000 and h > 900 and shot.stat().st_size > 10_000
    # Sorting: clicking a metric header orders the rows by its SI value, twice reverses.
    col = page.evaluate("""Array.from(document.querySelectorAll('#summary thead th'))
                           .findIndex(th => th.textContent.startsWith('settling_time_x'))""")
    assert col >= 0
    values_js = f"""Array.from(document.querySelectorAll('#summary tbody tr'))
        .map(r => r.cells[{col}].dataset.sort).filter(v => v !== undefined).map(Number)"""
    header = page.locator("#summary thead th").nth(col)
    header.click()
    up = page.evaluate(values_js)
    header.click()
    down = page.evaluate(values_js)
    assert len(up) == 3 and up == sorted(up) and down == sorted(up, reverse=True)
    papers = page.inner_text("#papers")
    assert "not run" in papers and "paper 002 section 5, Fig. 8(a)" in papers


def test_run_page_in_browser(browser_page):
    page, log, folder, ids, index, tmp = browser_page
    run_page = folder / "liftoff_vssvs" / "index.html"
    _open(page, log, run_page)
    images = _check_clean(page, log, run_page)
    assert {"Rotor position", "Coil currents", "VSSVS saturation p(t) and u_s(t)"} <= {
        alt for alt, _ in images}
    metrics = page.inner_text("#metrics")
    assert "settling_time_x" in metrics and "ms" in metrics
    page.click("text=batch index")
    page.wait_for_load_state("load")
    assert page.url == index.as_uri()
    shot = tmp / "run.png"
    _open(page, log, run_page)
    page.screenshot(path=str(shot), full_page=True)
    w, h = _png_size(shot)
    assert w >= 1000 and h > 900 and shot.stat().st_size > 10_000
