"""Headless Chromium for the report's browser tests and the README's screenshot.

The distribution's ``chromium`` and ``chromedriver`` are driven by Selenium, with a fresh
profile and everything that would reach the network switched off (the page must need
none). :func:`require_browser` skips a test with the reason when one is missing, and
fails it instead where ``REPIK_REQUIRE_BROWSER=1`` (``.ci/run``).
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import os
import shutil
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

REQUIRE = "REPIK_REQUIRE_BROWSER"
FLAGS = (
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",  # WebGL (the 3-D scene) in software
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)


def programs() -> tuple[str | None, str | None]:
    """The paths of ``chromium`` and ``chromedriver`` (``None`` where missing)."""
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    return browser, shutil.which("chromedriver")


def missing() -> str | None:
    """Why no browser test can run here, or ``None``."""
    browser, driver = programs()
    if importlib.util.find_spec("selenium") is None:
        return "selenium is not installed (pip install -e '.[test]')"
    if browser is None or driver is None:
        return "no chromium/chromedriver on PATH (apt-get install chromium chromium-driver)"
    return None


def require_browser() -> None:
    """Skip (or, under ``REPIK_REQUIRE_BROWSER=1``, fail) when :func:`missing` says why."""
    import pytest

    reason = missing()
    if reason is None:
        return
    if os.environ.get(REQUIRE) == "1":
        pytest.fail(f"{REQUIRE}=1 but {reason}")
    pytest.skip(f"browser tests skipped: {reason}")


@contextlib.contextmanager
def chromium(width: int = 1200, height: int = 900) -> Iterator[Any]:
    """A headless Chromium session (a Selenium driver) with a fresh profile, closed after."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    browser, driver_path = programs()
    assert browser is not None and driver_path is not None, missing()
    profile = tempfile.mkdtemp(prefix="repik-chromium-")
    options = webdriver.ChromeOptions()
    options.binary_location = browser
    for flag in (*FLAGS, f"--user-data-dir={profile}", f"--window-size={width},{height}"):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(driver_path), options=options)
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


def open_page(driver: Any, page: Path, timeout: float = 120.0) -> float:
    """Load ``page`` from ``file://`` and wait until every ``.plot`` has been drawn by
    Plotly; the seconds it took."""
    begin = time.perf_counter()
    driver.get(page.resolve().as_uri())
    while time.perf_counter() - begin < timeout:
        if driver.execute_script(DRAWN):
            return time.perf_counter() - begin
        time.sleep(0.05)
    raise TimeoutError(f"{page}: the plots were not drawn within {timeout} s")


DRAWN = """
const plots = [...document.querySelectorAll('.plot .plotly-graph-div')];
return document.readyState === 'complete' && plots.length > 0
    && plots.every(gd => gd._fullLayout !== undefined && gd.querySelector('.main-svg'));
"""


def errors(driver: Any) -> list[dict[str, Any]]:
    """The browser console's entries at level SEVERE since the last call."""
    return [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]


def pixel_spread(png: bytes) -> float:
    """The standard deviation of a screenshot's grey levels (0 for a blank page)."""
    from matplotlib.image import imread

    pixels = np.asarray(imread(io.BytesIO(png), format="png"), dtype=np.float64)
    return float(pixels[..., :3].mean(axis=-1).std())
