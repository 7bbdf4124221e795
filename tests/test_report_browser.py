"""The report as a reader sees it: a small real report opened in headless Chromium.

Asserts that every image loads (natural width > 0), every in-page link resolves to an element,
and the overview lists every section; the screenshot is kept under the test's temp dir
(``report.png``). Needs ``chromium`` and ``chromedriver`` (Debian packages ``chromium`` and
``chromium-driver``; ``.ci/run`` installs them when missing). Without them the test is skipped
on a workstation and fails under CI (``CI`` set), so CI cannot pass without running it.
"""
from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from validation.report import build_report

BROWSERS = ("chromium", "chromium-browser", "google-chrome")


def _tools() -> tuple[str, str]:
    browser = next((p for p in map(shutil.which, BROWSERS) if p), None)
    driver = shutil.which("chromedriver")
    if browser and driver:
        return browser, driver
    why = ("headless Chromium and chromedriver are needed (Debian: apt-get install chromium "
           f"chromium-driver); found browser={browser}, chromedriver={driver}")
    if os.environ.get("CI"):
        pytest.fail(why)
    pytest.skip(why)


@pytest.fixture(scope="module")
def browser():
    if os.environ.get("CI"):  # CI must run it: a missing selenium fails, never skips
        from selenium import webdriver
    else:
        webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.service import Service

    path, driver_path = _tools()
    opts = webdriver.ChromeOptions()
    opts.binary_location = path
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
              "--window-size=1400,1000", "--hide-scrollbars"):
        opts.add_argument(a)
    drv = webdriver.Chrome(service=Service(executable_path=driver_path), options=opts)
    drv.set_page_load_timeout(60)
    yield drv
    drv.quit()


_INSPECT = """
const imgs = Array.from(document.images).map(i => [i.getAttribute('src'), i.complete,
                                                    i.naturalWidth]);
const links = Array.from(document.querySelectorAll('a[href^="#"]')).map(a => {
    const id = decodeURIComponent(a.getAttribute('href').slice(1));
    return [a.getAttribute('href'), document.getElementById(id) !== null]; });
const overview = Array.from(document.querySelectorAll('#overview a')).map(
    a => a.getAttribute('href').slice(1));
const sections = Array.from(document.querySelectorAll('h2[id]')).map(h => h.id);
return {imgs: imgs, links: links, overview: overview, sections: sections,
        height: document.documentElement.scrollHeight};
"""


def inspect(drv, page: Path) -> dict:
    """Load ``page`` and return what a reader would meet: the images that did not load, the
    in-page links that lead nowhere, the overview's entries and the sections."""
    from selenium.webdriver.support.ui import WebDriverWait

    drv.get(page.resolve().as_uri())
    WebDriverWait(drv, 30).until(lambda d: d.execute_script(
        "return document.readyState === 'complete' && "
        "Array.from(document.images).every(i => i.complete)"))
    got = drv.execute_script(_INSPECT)
    return {"images": len(got["imgs"]),
            "broken_images": [s for s, done, w in got["imgs"] if not (done and w > 0)],
            "links": len(got["links"]),
            "dead_links": [h for h, ok in got["links"] if not ok],
            "overview": got["overview"], "sections": got["sections"], "height": got["height"]}


def screenshot(drv, path: Path) -> np.ndarray:
    """The whole page (beyond the window) as a PNG at ``path``; returns its pixels."""
    import base64

    import matplotlib.image as mpimg

    shot = drv.execute_cdp_cmd("Page.captureScreenshot",
                               {"format": "png", "captureBeyondViewport": True})
    path.write_bytes(base64.b64decode(shot["data"]))
    return mpimg.imread(path)


@pytest.fixture(scope="module")
def small_report(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("report")
    build_report(out, quick=True, only=["relaxation"], benchmarks=False, studies=False,
                 progress=lambda s: None)
    return out


def test_report_in_chromium_images_load_links_resolve_overview_is_complete(browser,
                                                                          small_report):
    got = inspect(browser, small_report / "index.html")
    assert got["images"] >= 1 and got["broken_images"] == []
    assert got["links"] >= 2 and got["dead_links"] == []
    assert got["sections"] == ["relaxation"]
    assert sorted(got["overview"]) == sorted(got["sections"])
    pixels = screenshot(browser, small_report / "report.png")
    assert pixels.shape[0] >= got["height"] * 0.99 and pixels.shape[1] == 1400
    assert pixels[..., :3].std() > 0.05  # not a blank page


def test_the_browser_check_catches_a_broken_image_a_dead_link_and_a_missing_row(
        browser, small_report):
    page = (small_report / "index.html").read_text()
    page = page.replace("<a href='#relaxation'>", "<a href='#nowhere'>", 1)
    page = page.replace("</body>", "<h2 id='extra'>Extra</h2><img src='missing.png'></body>")
    bad = small_report / "broken.html"
    bad.write_text(page)
    got = inspect(browser, bad)
    assert got["broken_images"] == ["missing.png"]
    assert got["dead_links"] == ["#nowhere"]
    assert sorted(got["overview"]) != sorted(got["sections"])
