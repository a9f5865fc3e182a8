"""The dashboard end to end: the real demo (hub-sim → ingest → fusion → anatomy → pose → store → dashboard) and
Debian's chromium, headless, driven by Playwright (executable /usr/bin/chromium; no browser is downloaded).

One demo and one page serve every test of this module, in order: the page lists the demo subject, the skeleton
moves (two screenshots differ), a joint curve updates, the guided calibration is completed from the page, and a
recorded session is opened, scrubbed and exported.
"""

from __future__ import annotations

import re
import time
from urllib.parse import urljoin

import pytest
from browser_helpers import BROWSER_MARKS, drawn_frames, newest_curve_time, open_page, view_shot, wait_until
from conftest import Processes, free_port

# the demo's start-up alone is 40-100 s on the 2-core machine; tests/integration/test_dashboard_page.py keeps the
# page's core checks in the default suite
pytestmark = [*BROWSER_MARKS, pytest.mark.slow]


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    ps = Processes()
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    wd = tmp_path_factory.mktemp("dashboard-demo")
    proc = ps.start("demo", "demo", "--seconds", "600", "--router", endpoint, "--workdir", str(wd))
    try:
        proc.wait_for("demo: running", timeout=300)
        url = proc.wait_for(r"demo: dashboard at (http://\S+/)", timeout=5).group(1)
        yield proc, url
    finally:
        ps.stop_all()


@pytest.fixture(scope="module")
def page(demo):
    with open_page(demo[1]) as pg:
        yield pg


def test_page_lists_the_demo_subject_as_live(page):
    item = page.locator('[data-subject="demo/s01"]')
    item.wait_for(timeout=30_000)
    wait_until(lambda: "live" in item.text_content(), 30, "demo/s01 listed as live")
    assert page.locator("#bus").text_content() == "bus up"
    assert "pose/" in page.locator("#services").text_content()


def test_the_skeleton_moves(page):
    wait_until(lambda: drawn_frames(page) > 2, 30, "poses drawn")
    first = view_shot(page)
    n0 = drawn_frames(page)
    wait_until(lambda: drawn_frames(page) > n0 + 3, 30, "three more poses drawn")
    assert view_shot(page) != first
    assert page.locator("#overlay").is_hidden()


def test_a_joint_curve_updates(page):
    t0 = wait_until(lambda: newest_curve_time(page), 20, "the first curve has angles")
    wait_until(lambda: newest_curve_time(page) > t0 + 0.5, 20, "the curve got newer angles")
    sigma = page.evaluate("imocapDash.curves[0].sig.at(-1)")
    assert len(sigma) == 3 and max(sigma) > 0  # the ±1σ band has a width


def test_the_calibration_workflow_is_completed_from_the_page(page):
    page.click("#cal-start")
    wait_until(lambda: "waiting" in page.text_content("#cal-state"), 10, "calibration started")
    # the page captures once a second until the subject stands still (the demo's I-pose or rest, every 30 s)
    wait_until(lambda: "captured" in page.text_content("#cal-state"), 60, "a still window captured")
    assert page.is_enabled("#cal-accept")
    assert page.text_content("#cal-quality").strip()  # the quality figures are shown
    page.click("#cal-accept")
    wait_until(lambda: "accepted" in page.text_content("#cal-state"), 10, "calibration accepted")
    assert "done" in page.get_attribute("#step-accept", "class")


def test_a_recorded_session_is_opened_scrubbed_and_exported(page):
    page.click("#hist-refresh")
    wait_until(lambda: "session file" in page.text_content("#hist-state"), 90, "sessions listed")
    page.click("#hist-open")
    wait_until(lambda: "opened" in page.text_content("#hist-state"), 90, page.text_content("#hist-state"))
    frames = int(re.search(r"(\d+) pose frames", page.text_content("#hist-state")).group(1))
    assert frames > 60
    scrub = page.locator("#hist-scrub")
    shot0 = view_shot(page)
    scrub.fill(str(int(scrub.get_attribute("max")) // 2))
    time.sleep(0.5)
    assert view_shot(page) != shot0
    csv = page.request.get(urljoin(page.url, page.get_attribute("#export-csv", "href")), timeout=90_000)
    assert csv.ok and csv.text().startswith("t_s,flags,mode,pelvis_rx_rad")
    page.click("#hist-live")
