"""The web console's live picture in a real browser (headless Debian Chromium driven by Playwright):
the simulated camera on the console's own emulator, the picture on the page's canvas, the detection
shown with it, and a click on the marker in the picture centring it. What the head did is read
from the simulated camera's ground truth (`/truth`, rendered from the emulated servos' positions)
and the emulator, never from the page."""
from __future__ import annotations

import math
import os

import pytest
from browser_support import new_page
from web_camera_support import CAMERA, home_and_rest, served_with_camera, truth_at_rest
from web_support import CHROMIUM, at_rest, wait_for

pytestmark = [pytest.mark.slow, pytest.mark.skipif(not os.path.exists(CHROMIUM), reason="needs the chromium package"),
              pytest.mark.module_owned_resources]
pytest.importorskip("playwright.sync_api")
pytest.importorskip("cv2")

# the darkest and brightest grey on the canvas inside the box of the marker's corners (its cells)
MARKER_LUMINANCE = """(c, pts) => {
  const ctx = c.getContext('2d');
  const lum = ([u, v]) => { const d = ctx.getImageData(Math.round(u), Math.round(v), 1, 1).data;
                            return (d[0] + d[1] + d[2]) / 3; };
  const xs = pts.map(p => p[0]), ys = pts.map(p => p[1]);
  const [u0, v0, u1, v1] = [Math.min(...xs), Math.min(...ys), Math.max(...xs), Math.max(...ys)];
  const inside = [];
  for (let u = u0 + 2; u < u1 - 2; u += 2) for (let v = v0 + 2; v < v1 - 2; v += 2) inside.push(lum([u, v]));
  return [Math.min(...inside), Math.max(...inside)];
}"""


@pytest.fixture(scope="module")
def web():
    with served_with_camera() as (s, camera_url):
        yield s, camera_url


@pytest.fixture
def page(browser, web):
    s, _ = web
    home_and_rest(s)
    context, pg = new_page(browser, viewport={"width": 1400, "height": 1000})
    pg.goto(s.url)
    wait_for(lambda: int(pg.get_by_test_id("camera").get_attribute("data-frame") or 0) > 0, 30, "a picture")
    yield pg
    context.close()


def page_point(pg, u_px: float, v_px: float) -> tuple[float, float]:
    """Where on the page the picture's pixel (u, v) is (OpenCV's pixels: 0 is the first pixel's centre)."""
    canvas = pg.get_by_test_id("camera")
    box = canvas.bounding_box()
    scale_x = box["width"] / float(canvas.evaluate("c => c.width"))
    scale_y = box["height"] / float(canvas.evaluate("c => c.height"))
    return box["x"] + (u_px + 0.5) * scale_x, box["y"] + (v_px + 0.5) * scale_y


def test_the_page_shows_the_picture_and_the_detection_where_the_marker_is(page, web):
    s, camera_url = web
    expected = truth_at_rest(s, camera_url)["target"]["pixel"]
    shown = wait_for(lambda: page.get_by_test_id("camera-detection").get_attribute("data-pixel"), 30,
                     "a detection on the page")
    assert "aruco 7" in page.get_by_test_id("camera-detection").inner_text()
    assert math.dist([float(c) for c in shown.split(",")], expected) < 1.0, (shown, expected)
    # the canvas shows the camera's picture: the marker's black and white where the truth has its corners
    corners = truth_at_rest(s, camera_url)["target"]["corners_px"]
    spread = page.get_by_test_id("camera").evaluate(MARKER_LUMINANCE, corners)
    assert spread[0] < 60 and spread[1] > 190, spread


def test_a_click_on_the_marker_in_the_picture_centres_it(page, web):
    s, camera_url = web
    seen = truth_at_rest(s, camera_url)["target"]
    x, y = page_point(page, *seen["pixel"])
    page.mouse.click(x, y)
    wait_for(lambda: abs(s.servo_deg(1) - seen["pan_deg"]) < 0.3 and abs(s.servo_deg(2) - seen["tilt_deg"]) < 0.3,
             30, "the head to turn to the clicked marker")
    wait_for(lambda: at_rest(s), 30, "the head to rest")
    centred = truth_at_rest(s, camera_url)["target"]["pixel"]
    # a click lands on a whole CSS pixel (up to half a pixel off) and the servos on an encoder tick (0.85 px)
    assert math.dist(centred, (CAMERA.cx_px, CAMERA.cy_px)) < 2.0, centred
    # and the page shows the marker centred too, once a frame from the new pose is on it
    wait_for(lambda: (p := page.get_by_test_id("camera-detection").get_attribute("data-pixel"))
             and math.dist([float(c) for c in p.split(",")], centred) < 1.0, 30, "the page's detection centred")

