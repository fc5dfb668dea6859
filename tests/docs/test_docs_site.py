"""The built documentation site in a real browser (headless Chromium).

Opens the home page, an API page, a gallery page and the search page (a
search for "quantizer" must find pages), and on each checks that the page
logged no console error and that every image loaded (``naturalWidth > 0``).

Needs the built site (``make docs``; ``FLEXQUANT_DOCS_HTML`` names another
folder), Chromium with its driver (Debian: ``apt-get install chromium
chromium-driver``) and selenium (``pip install ".[docs]"``); without any of
them the tests are skipped, saying which is missing. With
``FLEXQUANT_DOCS_SCREENSHOTS=DIR`` each page is also saved as a PNG there.
"""

from __future__ import annotations

import functools
import http.server
import os
import shutil
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]
SITE = Path(os.environ.get("FLEXQUANT_DOCS_HTML", ROOT / "docs" / "_build" / "html"))

PAGES = {
    "home": "index.html",
    "api": "generated/flexquant.HysteresisQuantizer.html",
    "gallery": "gallery/certified_region.html",
}

pytestmark = pytest.mark.browser


def _chromium() -> tuple[str, str] | None:
    browser = next(filter(None, map(shutil.which, ("chromium", "chromium-browser"))), None)
    driver = shutil.which("chromedriver")
    return (browser, driver) if browser and driver else None


@pytest.fixture(scope="module")
def site() -> Iterator[str]:
    """The built site served over HTTP on a free local port (search needs HTTP)."""
    if not (SITE / "index.html").is_file():
        pytest.skip(f"the site is not built ({SITE / 'index.html'} is missing; run `make docs`)")
    handler = functools.partial(_QuietHandler, directory=str(SITE))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}/"
    finally:
        server.shutdown()
        server.server_close()


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 - the base's name
        pass


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    webdriver = pytest.importorskip("selenium.webdriver", reason="selenium is not installed")
    found = _chromium()
    if found is None:
        pytest.skip(
            "Chromium or chromedriver is not installed (apt-get install chromium chromium-driver)"
        )
    binary, driver_path = found
    options = webdriver.ChromeOptions()
    options.binary_location = binary
    for arg in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage"):
        options.add_argument(arg)
    options.add_argument("--window-size=1280,1000")
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    service = webdriver.ChromeService(executable_path=driver_path)
    drv = webdriver.Chrome(options=options, service=service)
    drv.set_page_load_timeout(60)
    try:
        yield drv
    finally:
        drv.quit()


def _errors(drv: Any) -> list[str]:
    return [e["message"] for e in drv.get_log("browser") if e["level"] == "SEVERE"]


def _broken_images(drv: Any) -> list[str]:
    # Scroll through the page first, so that lazily loaded images are fetched.
    drv.execute_script("window.scrollTo(0, document.body.scrollHeight);")
    from selenium.webdriver.support.ui import WebDriverWait

    WebDriverWait(drv, 20).until(
        lambda d: d.execute_script("return Array.from(document.images).every(i => i.complete);")
    )
    broken: list[str] = drv.execute_script(
        "return Array.from(document.images).filter(i => !(i.naturalWidth > 0)).map(i => i.src);"
    )
    return broken


def _open(drv: Any, url: str, name: str) -> None:
    drv.get_log("browser")  # drop what earlier pages logged
    drv.get(url)
    shots = os.environ.get("FLEXQUANT_DOCS_SCREENSHOTS")
    if shots:
        Path(shots).mkdir(parents=True, exist_ok=True)
        drv.save_screenshot(str(Path(shots) / f"{name}.png"))


@pytest.mark.parametrize("name", list(PAGES))
def test_page_loads_cleanly(site: str, browser: Any, name: str) -> None:
    _open(browser, site + PAGES[name], name)
    assert "flexquant" in browser.title
    images = browser.execute_script("return document.images.length;")
    broken = _broken_images(browser)
    assert not broken, f"{name}: images that did not load: {broken}"
    errors = _errors(browser)
    assert not errors, f"{name}: console errors: {errors}"
    if name == "gallery":
        assert images >= 1, "the executed example shows no figure"
        assert "sphx-glr-download-jupyter" in browser.page_source, "no notebook download"
    if name == "api":
        assert "Parameters" in browser.page_source


def test_search_finds_the_quantizer(site: str, browser: Any) -> None:
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    _open(browser, site + "search.html?q=quantizer", "search")
    WebDriverWait(browser, 30).until(
        lambda d: d.find_elements(By.CSS_SELECTOR, "#search-results ul.search li")
    )
    hits = browser.find_elements(By.CSS_SELECTOR, "#search-results ul.search li a")
    titles = [h.text for h in hits]
    assert len(hits) >= 3, titles
    assert any("Quantizer" in t for t in titles), titles
    assert not _broken_images(browser)
    errors = _errors(browser)
    assert not errors, f"search: console errors: {errors}"
