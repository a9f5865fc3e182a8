"""Headless chromium for the dashboard's tests: Debian's /usr/bin/chromium (or IMOCAP_CHROMIUM) driven by
Playwright, never a downloaded browser. ``BROWSER_MARKS`` skip a module, with the reason, where either is missing."""

from __future__ import annotations

import contextlib
import os
import shutil
import time

import pytest

CHROMIUM = os.environ.get("IMOCAP_CHROMIUM", "/usr/bin/chromium")

BROWSER_MARKS = [
    pytest.mark.integration,
    pytest.mark.skipif(
        not (os.path.exists(CHROMIUM) or shutil.which(CHROMIUM)),
        reason=f"no chromium at {CHROMIUM} (apt-get install chromium; or set IMOCAP_CHROMIUM)",
    ),
]


@contextlib.contextmanager
def open_page(url: str, width: int = 1100, height: int = 900):
    """A page of ``url`` in headless chromium; fails at the end if the page raised a script error."""
    sync_api = pytest.importorskip("playwright.sync_api", reason="no playwright (pip install -e '.[dev]')")
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": width, "height": height})
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(url)
        try:
            yield page
        finally:
            browser.close()
        assert not errors, errors


def view_shot(page) -> bytes:
    """A screenshot of the 3D view (a clip of the page: no wait for the element to be 'stable' under load)."""
    view = page.locator("#view3d canvas")
    view.scroll_into_view_if_needed()
    return page.screenshot(clip=view.bounding_box(), animations="allow")


def wait_until(predicate, timeout: float, what: str, step: float = 0.25):
    """predicate()'s first truthy value, polled every ``step`` s; AssertionError naming ``what`` on timeout."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(step)
    raise AssertionError(f"not within {timeout:g} s: {what}")


def drawn_frames(page) -> int:
    return page.evaluate("(window.imocapStats || {frames: 0}).frames")


def newest_curve_time(page, k: int = 0):
    return page.evaluate(f"imocapDash.curves[{k}].t.length ? imocapDash.curves[{k}].t.at(-1) : null")
