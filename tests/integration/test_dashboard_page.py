"""The dashboard's page in headless chromium, in the default suite: a real router and ``imocap dashboard``, and real
PoseFrame/SegmentFrames messages and a liveliness token published on the bus by the test (the full demo is
test_dashboard_browser.py, marked slow). The page lists the subject, the skeleton moves, a curve updates, an
implausible joint is ringed, a phone-sized screen gets one column, and when the poses stop the view says so
instead of freezing."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from browser_helpers import BROWSER_MARKS, drawn_frames, newest_curve_time, open_page, view_shot, wait_until
from conftest import free_port

from imocap.bus import keys
from imocap.bus.codec import Pose, Segments, encode_pose, encode_segments
from imocap.core.body.joints import JOINT_INDEX

pytestmark = BROWSER_MARKS

SUBJECT = "clinic/p07"
KNEE = JOINT_INDEX["left_knee"]


class Patient(threading.Thread):
    """Publishes 60-Hz poses of a knee bending (left knee flagged implausible) and 10-Hz segment frames."""

    def __init__(self, session) -> None:
        super().__init__(daemon=True)
        self.session, self.stop = session, threading.Event()
        self.pose_pub = session.declare_publisher(keys.pose(SUBJECT))
        self.seg_pub = session.declare_publisher(keys.segments(SUBJECT))

    def run(self) -> None:
        sigma = np.full((24, 3), 0.04)
        sigma[KNEE] = 0.35  # uncertain: drawn red
        segs = ["pelvis", "left_knee"]
        k = 0
        while not self.stop.wait(1 / 60):
            rv = np.zeros((24, 3))
            rv[KNEE, 0] = 0.8 + 0.7 * np.sin(2 * np.pi * 0.5 * k / 60)
            t_ns = k * 16_666_667
            pose = Pose(
                SUBJECT, t_ns, rv, sigma, sigma, mode="full", model_id="birae-6param", implausible_joints=1 << KNEE
            )
            self.pose_pub.put(encode_pose(pose))
            if k % 6 == 0:
                q = np.tile([1.0, 0, 0, 0], (1, 2, 1))
                seg = Segments(SUBJECT, segs, np.array([t_ns]), q, np.full((1, 2), 0.01), np.array([[False, True]]))
                seg.sensors = ["pelvis", "left_lower_leg"]
                self.seg_pub.put(encode_segments(seg))
            k += 1


@pytest.fixture
def dashboard(processes, router):
    dash = processes.start(
        "dashboard", "dashboard", "--router", router.endpoint, "--listen", f"127.0.0.1:{free_port()}"
    )
    return dash.wait_for(r"dashboard: serving (http://\S+/)", timeout=60).group(1)


def test_live_subject_moving_body_curve_and_a_clear_state_when_poses_stop(dashboard, bus_session):
    token = bus_session.liveliness().declare_token(keys.alive("pose", "test"))
    patient = Patient(bus_session)
    patient.start()
    try:
        with open_page(dashboard) as page:
            item = page.locator(f'[data-subject="{SUBJECT}"]')
            item.wait_for(timeout=30_000)
            wait_until(lambda: "live" in item.text_content(), 20, f"{SUBJECT} listed as live")
            assert "clinic" in page.text_content("#subjects")  # grouped by site
            sensors = page.text_content("#sensors")
            assert "left_lower_leg (left_knee): stale" in sensors and "pelvis (pelvis): ok" in sensors
            assert "6-parameter" in page.text_content("#mode")

            wait_until(lambda: drawn_frames(page) > 2, 30, "poses drawn")
            first, n0 = view_shot(page), drawn_frames(page)
            wait_until(lambda: drawn_frames(page) > n0 + 3, 30, "more poses drawn")
            assert view_shot(page) != first  # the skeleton moves
            assert page.evaluate(f"imocapDash.body.rings[{KNEE}].visible")  # implausible: ringed
            colour = page.evaluate(f"imocapDash.body.joints[{KNEE}].material.color.getHex()")
            assert colour == 0xEF4444  # total σ √2·0.35 rad = 28° ≥ 17.2°: red

            t0 = wait_until(lambda: newest_curve_time(page), 20, "the knee curve has angles")
            wait_until(lambda: newest_curve_time(page) > t0 + 0.5, 20, "the knee curve got newer angles")
            flexion = page.evaluate("imocapDash.curves[0].deg.map((a) => a[0])")
            assert max(flexion) - min(flexion) > 20  # the knee bends: flexion/extension moves

            page.set_viewport_size({"width": 390, "height": 844})  # a phone: one column, body first, no sideways scroll
            wait_until(lambda: page.evaluate("document.documentElement.scrollWidth") <= 390, 5, "fits 390 px")
            body_top = page.locator("#body").bounding_box()["y"]
            assert body_top < page.locator("#people").bounding_box()["y"]
            page.set_viewport_size({"width": 1100, "height": 900})

            patient.stop.set()
            token.undeclare()
            overlay = page.locator("#overlay")
            wait_until(lambda: overlay.is_visible() and "no pose from" in overlay.text_content(), 10, "said")
            wait_until(lambda: "pose service is down" in overlay.text_content(), 10, "the pose service is down")
            wait_until(lambda: "no pose for" in item.text_content(), 5, "the list says so too")
    finally:
        patient.stop.set()
