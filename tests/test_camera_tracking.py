"""Pixel targets on the emulated head: a synthetic camera in the test sees the true target from the
emulator's own servo positions (its registers, not pantilt's read-back), and delivers each picture's
detection LATENCY_S later with its age, as a real camera and detector do.

The reference for where the target is, is the test's own formula; the picture's pixel is made by the
camera model (checked against OpenCV in test_camera_model.py). The camera runs on the loop's ticks
(every third tick, ~33 fps at 100 Hz), waited for as conditions with generous deadlines.
"""
from __future__ import annotations

import dataclasses
import math
import threading

import numpy as np
import pytest
from test_live_session import PATIENT_S, config_on, servo_deg, wait_for

from pantilt.controller import Head
from pantilt.controller.camera import model
from pantilt.controller.camera.tracker import PixelTracker
from pantilt.controller.geometry import kinematics as kin
from pantilt.controller.live.commands import CommandError
from pantilt.controller.settings.camera_config import CameraConfig
from pantilt.sim.bus import SimBus

LATENCY_S = 0.1
RATE_DPS = 20.0
CAMERA = CameraConfig.from_hfov(640, 480, 60.0, latency_s=LATENCY_S, lost_timeout_s=0.6)


@pytest.fixture
def sim():
    with SimBus() as bus:
        yield bus


def head_with_camera(sim, camera: CameraConfig = CAMERA):
    return dataclasses.replace(config_on(sim.port_path), camera=camera)


class SyntheticCamera:
    """Pictures of a target at `direction_at(t)` from the emulator's servo positions, one every
    third tick; each detection is delivered LATENCY_S after its picture, with its true age."""

    def __init__(self, sim, live, send, direction_at, camera: CameraConfig = CAMERA):
        self.sim, self.live, self.send, self.direction_at, self.camera = sim, live, send, direction_at, camera
        self.ticks = threading.Semaphore(0)
        live.on_state = lambda state: self.ticks.release()
        self.pending: list[tuple[float, np.ndarray]] = []
        self.errors_px: list[tuple[float, float]] = []     # (t since start, the target's distance from the centre)

    def run_for(self, duration_s: float) -> None:
        start_s = self.live.now_s()
        tick = 0
        while True:
            assert self.ticks.acquire(timeout=PATIENT_S), "the loop stopped ticking"
            tick += 1
            if tick % 3:
                continue
            now_s = self.live.now_s()
            if now_s - start_s > duration_s:
                return
            pan, tilt = servo_deg(self.sim, 1), servo_deg(self.sim, 2)     # where the head really is
            uv = model.direction_to_pixel(self.camera, pan, tilt, self.direction_at(now_s))
            self.errors_px.append((now_s - start_s, math.hypot(uv[0] - self.camera.cx_px, uv[1] - self.camera.cy_px)))
            self.pending.append((now_s, uv))
            while self.pending and self.pending[0][0] <= now_s - LATENCY_S:
                taken_s, (u, v) = self.pending.pop(0)
                if 0 <= u <= self.camera.width_px and 0 <= v <= self.camera.height_px:   # in the picture
                    self.send(float(u), float(v), now_s - taken_s)

    def rms_px(self, from_s: float) -> float:
        return math.sqrt(np.mean([e * e for t, e in self.errors_px if t >= from_s]))


def crossing_residual_px(sim, compensate: bool) -> tuple[float, float]:
    """(RMS, max) pixel error of a target crossing at RATE_DPS, after a second of acquisition."""
    with Head.open(head_with_camera(sim)) as head, head.follow() as live:
        live.target(-25.0, 5.0)
        assert live.wait_settled(PATIENT_S)
        tracker = PixelTracker(live, compensate_latency=compensate)
        start_s = live.now_s()
        camera = SyntheticCamera(sim, live, lambda u, v, age: tracker.look_at_pixel(u, v, age_s=age),
                                 lambda t: kin.boresight(-22.0 + RATE_DPS * (t - start_s), 8.0))
        camera.run_for(2.6)
        return camera.rms_px(1.0), max(e for t, e in camera.errors_px if t >= 1.0)


def test_latency_compensation_keeps_a_crossing_target_centred_and_without_it_the_error_is_many_times_larger(sim):
    rms_on, max_on = crossing_residual_px(sim, compensate=True)
    rms_off, _ = crossing_residual_px(sim, compensate=False)
    # 1 px is 0.1 deg at 640 px over 60 deg; an encoder tick is 0.088 deg: within a few ticks
    assert rms_on < 3.0 and max_on < 8.0, (rms_on, max_on)
    assert rms_off > 4 * rms_on, (rms_on, rms_off)


def test_a_target_crossing_is_followed_through_live_look_at_pixel_with_the_configured_latency(sim):
    # the session's own tracker: no age given, so the camera's latency_s is the picture's age
    with Head.open(head_with_camera(sim)) as head, head.follow() as live:
        live.target(-25.0, 5.0)
        assert live.wait_settled(PATIENT_S)
        start_s = live.now_s()
        camera = SyntheticCamera(sim, live, lambda u, v, age: live.look_at_pixel(u, v),
                                 lambda t: kin.boresight(-22.0 + RATE_DPS * (t - start_s), 8.0))
        camera.run_for(2.0)
        assert camera.rms_px(1.0) < 3.0, camera.errors_px
        now_s = live.now_s()
        estimate = live.pixel_tracker().estimate(now_s)
        assert estimate is not None
        direction, omega_dps = estimate
        # where the target is now and how it moves: 20 deg/s about the vertical (the part of a rate
        # along the direction itself moves nothing and cannot be seen: compare the motion d' = omega x d)
        assert math.degrees(math.acos(min(1.0, float(np.dot(direction, kin.boresight(
            -22.0 + RATE_DPS * (now_s - start_s), 8.0)))))) < 0.5
        np.testing.assert_allclose(np.cross(omega_dps, direction), np.cross([0.0, 0.0, RATE_DPS], direction),
                                   atol=1.5)


def test_a_pixel_in_json_is_taken_by_live_command_as_on_follows_stdin(sim):
    with Head.open(head_with_camera(sim)) as head, head.follow() as live:
        wait_for(lambda: live.pose_at(live.now_s()) is not None, what="a first reading")
        # 160 px right of and 120 px above the centre of a still picture: a still target there
        pan_seen, tilt_seen = (float(a) for a in kin.principal_angles(
            model.pixel_to_direction(CAMERA, 0.0, 0.0, 480.0, 120.0)))
        live.command({"pixel": [480.0, 120.0], "age_s": 0.0})
        wait_for(lambda: abs(servo_deg(sim, 1) - pan_seen) < 0.2 and abs(servo_deg(sim, 2) - tilt_seen) < 0.2,
                 what="the head to centre the pixel")
        assert pan_seen < -10.0 and tilt_seen > 5.0        # to the right (pan down) and up


def test_a_lost_target_holds_then_goes_home(sim):
    camera = dataclasses.replace(CAMERA, on_lost="home")
    with Head.open(head_with_camera(sim, camera)) as head, head.follow() as live:
        live.target(-25.0, 5.0)
        assert live.wait_settled(PATIENT_S)
        start_s = live.now_s()
        synthetic = SyntheticCamera(sim, live, lambda u, v, age: live.look_at_pixel(u, v, age_s=age),
                                    lambda t: kin.boresight(-22.0 + RATE_DPS * (t - start_s), 8.0), camera)
        synthetic.run_for(1.2)
        live.on_state = None
        live.command({"lost": True})
        held = live.state().pan_deg
        lost_s = live.now_s()
        wait_for(lambda: abs(servo_deg(sim, 1)) < 0.2 and abs(servo_deg(sim, 2)) < 0.2, what="the head at home")
        # read from the pose history afterwards: held (not carried on at 20 deg/s, which would be 8 deg
        # on) until lost_timeout_s after the last detection, then home
        during_hold = live.pose_at(lost_s + 0.4)
        assert during_hold is not None and abs(during_hold[0] - held) < 1.5, (held, during_hold)


def test_a_target_lost_without_a_word_is_held_then_scanned_for(sim):
    camera = dataclasses.replace(CAMERA, on_lost="scan", scan_offsets_deg=((-10.0, 0.0), (10.0, 0.0)),
                                 scan_speed_dps=30.0)
    with Head.open(head_with_camera(sim, camera)) as head, head.follow() as live:
        wait_for(lambda: live.pose_at(live.now_s()) is not None, what="a first reading")
        live.look_at_pixel(320.0, 240.0, age_s=0.0)       # seen once, in the middle, then never again
        seen = (servo_deg(sim, 1), servo_deg(sim, 2))
        # the scan sweeps pan +-10 deg around where it was seen, tilt unchanged
        wait_for(lambda: servo_deg(sim, 1) < seen[0] - 9.0, what="the scan to reach its left end")
        wait_for(lambda: servo_deg(sim, 1) > seen[0] + 9.0, what="the scan to reach its right end")
        assert abs(servo_deg(sim, 2) - seen[1]) < 0.3


def test_pixels_the_camera_cannot_have_seen_are_refused_and_change_nothing(sim):
    with Head.open(head_with_camera(sim)) as head, head.follow() as live:
        wait_for(lambda: live.pose_at(live.now_s()) is not None, what="a first reading")
        with pytest.raises(CommandError, match=r"pixel\[0\] 641: outside the picture's 0..640 px"):
            live.look_at_pixel(641.0, 10.0)
        with pytest.raises(CommandError, match=r"pixel\[1\] -1: outside"):
            live.command({"pixel": [10, -1]})
        with pytest.raises(CommandError, match="in the future"):
            live.command({"pixel": [10, 10], "t_capture_s": live.now_s() + 5.0})
        with pytest.raises(CommandError, match="no read-back pose"):
            live.command({"pixel": [10, 10], "t_capture_s": live.now_s() - 9.9})
        assert live.state().mode == "hold" and live.pixel_tracker().detections == 0


def test_a_pixel_needs_the_camera_model(sim):
    with Head.open(config_on(sim.port_path)) as head, head.follow() as live:
        with pytest.raises(CommandError, match="needs the camera model: add a camera: section"):
            live.look_at_pixel(10.0, 10.0)


def test_the_web_console_takes_pixel_targets_as_its_websocket_does(sim):
    from pantilt.controller.web.console import Console

    console = Console(head_with_camera(sim)).start()
    try:
        console.command({"pixel": [160.0, 360.0], "age_s": 0.0})    # left of and below the centre
        pan_seen, tilt_seen = (float(a) for a in kin.principal_angles(
            model.pixel_to_direction(CAMERA, 0.0, 0.0, 160.0, 360.0)))
        wait_for(lambda: abs(servo_deg(sim, 1) - pan_seen) < 0.2 and abs(servo_deg(sim, 2) - tilt_seen) < 0.2,
                 what="the head to centre the pixel")
        assert pan_seen > 10.0 and tilt_seen < -5.0
        with pytest.raises(CommandError, match=r"a pixel target: unknown key 'pan'"):
            console.command({"pixel": [1, 2], "pan": 3})
    finally:
        console.close()


@pytest.mark.slow
def test_a_pixel_put_on_zenohs_target_key_is_followed(tmp_path):
    pytest.importorskip("zenoh")
    from test_zenoh_local import Served
    from test_zenoh_local import wait_for as wait_zenoh

    from pantilt.controller.network.remote import open_remote_head
    from pantilt.controller.settings.head_file import load_config

    path = tmp_path / "head.yaml"
    path.write_text("name: c\ncamera:\n  width_px: 640\n  height_px: 480\n  hfov_deg: 60\n")
    served = Served("c", config=load_config(str(path)))
    served.server.start()
    try:
        pan_seen, tilt_seen = (float(a) for a in kin.principal_angles(
            model.pixel_to_direction(CAMERA, 0.0, 0.0, 320.0, 100.0)))
        with open_remote_head("c", connect=[served.endpoint]) as head, head.follow() as live:
            live.command({"pixel": [320.0, 100.0], "age_s": 0.0})     # seen once, 140 px above the centre
            wait_zenoh(lambda: abs(head.state()["pan"] - pan_seen) < 0.2
                       and abs(head.state()["tilt"] - tilt_seen) < 0.2, "the head to centre the pixel")
        assert tilt_seen > 10.0
    finally:
        served.server.close()
