"""The web console in a real browser: headless Debian Chromium driven by Playwright, the page found by
its data-testid attributes; what the head did is read back from the emulator, never from the page."""
from __future__ import annotations

import math
import os

import httpx
import pytest
from browser_support import new_page
from web_support import CHROMIUM, at_rest, served, wait_for

pytestmark = [pytest.mark.slow, pytest.mark.skipif(not os.path.exists(CHROMIUM), reason="needs the chromium package"),
              pytest.mark.module_owned_resources]   # the console keeps its head open: checked at module end
pytest.importorskip("playwright.sync_api")


@pytest.fixture(scope="module")
def web():
    with served() as s:
        yield s


@pytest.fixture
def page(browser, web):
    settle(web)
    context, pg = new_page(browser, viewport={"width": 1280, "height": 900})
    pg.goto(web.url)
    yield pg
    context.close()


def settle(s):
    httpx.post(s.url + "api/stop")
    wait_for(lambda: s.console.snapshot()["job"] is None, 30, "the job to end")
    wait_for(lambda: at_rest(s), 30, "the head to rest")


def readout(pg, name: str) -> float | None:
    text = pg.get_by_test_id(f"{name}-readout").inner_text()
    try:
        return float(text)
    except ValueError:
        return None


def test_the_page_shows_the_angles_read_back(page, web):
    httpx.post(web.url + "api/move_to", json={"pan": 17.5, "tilt": -8.25, "speed": 90})
    wait_for(lambda: abs(web.servo_deg(1) - 17.5) < 0.2 and abs(web.servo_deg(2) + 8.25) < 0.2, 30, "the move")
    wait_for(lambda: web.console.snapshot()["job"] is None, 30, "the move to end")
    wait_for(lambda: (p := readout(page, "pan")) is not None and abs(p - web.servo_deg(1)) < 0.1
             and abs(readout(page, "tilt") - web.servo_deg(2)) < 0.1, 30, "the page to show the read-back angles")


def test_holding_jog_right_moves_pan_and_releasing_stops_it(page, web):
    button = page.get_by_test_id("jog-right")
    start = web.servo_deg(1)
    button.hover()
    page.mouse.down()
    wait_for(lambda: web.servo_deg(1) < start - 3, 20, "pan to move while jog-right is held")
    page.mouse.up()
    released = web.servo_deg(1)
    wait_for(lambda: at_rest(web), 10, "the head to stop on release")
    # the default jog speed (20 deg/s) at the configured deceleration overshoots the release by little
    assert abs(web.servo_deg(1) - released) < 8
    wait_for(lambda: abs(readout(page, "pan") - web.servo_deg(1)) < 0.1, 15, "the readout to follow")


def test_closing_the_page_mid_jog_stops_the_head(browser, web):
    settle(web)
    context, pg = new_page(browser)
    pg.goto(web.url)
    wait_for(lambda: pg.get_by_test_id("pan-readout").inner_text() not in ("—", ""), 20, "live angles")
    start = web.servo_deg(2)
    pg.get_by_test_id("jog-up").hover()
    pg.mouse.down()
    wait_for(lambda: web.servo_deg(2) > start + 2, 20, "tilt to move while jog-up is held")
    context.close()          # the tab goes away with the button still held
    wait_for(lambda: at_rest(web), 10, "the head to stop once the page is gone")
    assert web.console.snapshot()["fault"] is None


def test_stop_mid_sequence(page, web):
    page.get_by_test_id("run-patrol").click()
    wait_for(lambda: (web.console.snapshot()["job"] or {}).get("name") == "patrol", 20, "the sequence to start")
    wait_for(lambda: not at_rest(web, 0.1, 0.2), 30, "the sequence to move the head")
    page.get_by_test_id("stop").click()
    wait_for(lambda: web.console.snapshot()["job"] is None, 15, "the sequence to end on STOP")
    wait_for(lambda: at_rest(web), 15, "the head to rest")
    assert web.console.snapshot()["fault"] is None


def test_a_click_on_the_sky_chart_looks_there(page, web):
    wait_for(lambda: readout(page, "pan") is not None, 20, "live angles")
    chart = page.get_by_test_id("sky-chart")
    box = chart.bounding_box()
    outer_deg = float(chart.get_attribute("data-outer-deg"))
    margin_px = float(chart.get_attribute("data-margin-px"))
    width_px = float(chart.evaluate("c => c.width"))
    scale = box["width"] / width_px
    radius = (min(box["width"], box["height"]) / 2 - margin_px * scale)
    az_deg, el_deg = 30.0, 40.0       # azimuth counter-clockwise from the top, elevation from the horizon
    r = (90.0 - el_deg) / outer_deg * radius
    x = box["x"] + box["width"] / 2 - r * math.sin(math.radians(az_deg))
    y = box["y"] + box["height"] / 2 - r * math.cos(math.radians(az_deg))
    page.mouse.click(x, y)
    wait_for(lambda: abs(web.servo_deg(1) - az_deg) < 1.0 and abs(web.servo_deg(2) - el_deg) < 1.0, 30,
             "the head to look where the chart was clicked")


def test_moveto_form(page, web):
    page.get_by_test_id("moveto-pan").fill("-12")
    page.get_by_test_id("moveto-tilt").fill("6")
    page.get_by_test_id("moveto-go").click()
    wait_for(lambda: abs(web.servo_deg(1) + 12) < 0.2 and abs(web.servo_deg(2) - 6) < 0.2, 30, "the move")
    page.get_by_test_id("moveto-tilt").fill("130")
    page.get_by_test_id("moveto-go").click()       # the browser itself lets it through (no max): the server refuses
    wait_for(lambda: "above the tilt limit" in page.locator("#message").inner_text(), 15, "the refusal")
    assert abs(web.servo_deg(2) - 6) < 0.2


def test_a_fault_on_the_emulator_appears_on_the_page(browser):
    with served() as s:
        context, pg = new_page(browser)
        pg.goto(s.url)
        pg.get_by_test_id("jog-left").hover()
        pg.mouse.down()
        wait_for(lambda: s.console.snapshot()["mode"] == "live", 20, "the jog to start a live session")
        s.sim.servo(1).inject_hardware_error("overload")
        fault = pg.get_by_test_id("fault")
        fault.wait_for(state="visible")
        pg.mouse.up()
        text = fault.inner_text()
        # as the CLI says it: which servo, what happened, what to do (the kind itself is named when the
        # Hardware Error Status could be read back in time, "unknown" otherwise: both are the driver's words)
        assert text.startswith("error: servo 1 (pan): hardware error: ") and "pantilt reboot 1" in text
        context.close()


def test_the_token_is_required_on_a_non_loopback_bind(browser):
    with served(token="browser-token-1", host="0.0.0.0", loopback=False) as s:
        context, pg = new_page(browser)
        response = pg.goto(s.url)
        assert response.status == 401 and "token" in pg.content()
        pg.goto(s.url + "?token=browser-token-1")
        wait_for(lambda: pg.get_by_test_id("pan-readout").inner_text() not in ("—", ""), 20,
                 "live angles with the token")
        assert abs(float(pg.get_by_test_id("pan-readout").inner_text()) - s.servo_deg(1)) < 0.2
        context.close()
