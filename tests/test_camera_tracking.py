"""Pixel targets on the emulated head, on virtual time: a synthetic camera in the test sees the true
target from the emulator's own servo positions (its registers, not pantilt's read-back), and
delivers each picture's detection LATENCY_S later with its age, as a real camera and detector do.

The reference for where the target is, is the test's own formula; the picture's pixel is made by the
camera model (checked against OpenCV in test_camera_model.py). The camera runs in the loop's
`on_state` (every third tick, ~33 fps at 100 Hz), so what it sees and when is the same on any machine.

Virtual time for a live session: `virtual_live` runs a LiveSession on port `sim`'s VirtualBus, whose
clock is the loop's (runtime/engine.py); the session is stepped: its ticks run in the test's thread
while a wait (`wait_for(..., live=)`, `wait_settled`) runs them, in head time.
"""
from __future__ import annotations

import contextlib
import dataclasses
import math
import types

import numpy as np
import pytest
from test_live_session import PATIENT_S, config_on, wait_for

from pantilt.controller import Head
from pantilt.controller.camera import model
from pantilt.controller.camera.tracker import PixelTracker
from pantilt.controller.geometry import kinematics as kin
from pantilt.controller.live.commands import CommandError
from pantilt.controller.runtime import live_session, sim_factory
from pantilt.controller.settings.camera_config import CameraConfig

LATENCY_S = 0.1
RATE_DPS = 20.0
CAMERA = CameraConfig.from_hfov(640, 480, 60.0, latency_s=LATENCY_S, lost_timeout_s=0.6)
TICKS_PER_DEG = 4096 / 360.0      # X-series (the e-Manual); the default head's zero is 2048


class VirtualLive(types.SimpleNamespace):
    live: live_session.LiveSession
    sim: sim_factory.VirtualSim

    def servo_deg(self, servo_id: int) -> float:
        return (self.sim.bus.servo(servo_id).read_register("Present Position") - 2048) / TICKS_PER_DEG


@contextlib.contextmanager
def virtual_live(monkeypatch, camera: CameraConfig | None = CAMERA):
    """A started live session of the default head (with `camera`) on virtual time (module docstring)."""
    head_config = dataclasses.replace(config_on(sim_factory.SIM_PORT), camera=camera)
    with sim_factory.virtual_sim() as sim, Head.open(head_config) as head:
        # stepped: the loop's ticks run in this thread when a wait steps it (wait_for(..., live=))
        with live_session.LiveSession(head.config, head._session) as live:
            yield VirtualLive(live=live, sim=sim)


class SyntheticCamera:
    """Pictures of a target at `direction_at(t)` (t from the camera's first tick) from the
    emulator's servo positions, every third tick; each detection handed to `send(u, v, age_s)`
    LATENCY_S after its picture (at that tick), with its age."""

    def __init__(self, v: VirtualLive, send, direction_at, duration_s: float, camera: CameraConfig = CAMERA):
        self.v, self.send, self.direction_at, self.camera = v, send, direction_at, camera
        self.pending: list[tuple[float, np.ndarray]] = []
        self.errors_px: list[tuple[float, float]] = []     # (t since start, the target's distance from the centre)
        self.ticks = 0
        self.start_s: float | None = None     # the first tick it sees: the run is the same whenever it starts
        self.duration_s = duration_s
        self.done = False
        v.live.on_state = self.on_state

    def on_state(self, state) -> None:
        self.ticks += 1
        if self.done:
            return
        now_s = self.v.live.now_s()
        if self.start_s is None:
            self.start_s = now_s
        if now_s - self.start_s > self.duration_s:
            self.done = True
            return
        if self.ticks % 3 == 0:     # a picture
            uv = model.direction_to_pixel(self.camera, self.v.servo_deg(1), self.v.servo_deg(2),
                                          self.direction_at(now_s - self.start_s))
            self.errors_px.append((now_s - self.start_s, math.hypot(uv[0] - self.camera.cx_px,
                                                                    uv[1] - self.camera.cy_px)))
            self.pending.append((now_s, uv))
        while self.pending and self.pending[0][0] <= now_s - LATENCY_S + 1e-9:
            taken_s, (u, v) = self.pending.pop(0)
            if 0 <= u <= self.camera.width_px and 0 <= v <= self.camera.height_px:   # in the picture
                self.send(float(u), float(v), now_s - taken_s)

    def run(self) -> None:
        wait_for(lambda: self.done, PATIENT_S, "the synthetic camera's run", live=self.v.live)
        self.v.live.on_state = None

    def rms_px(self, from_s: float) -> float:
        return math.sqrt(np.mean([e * e for t, e in self.errors_px if t >= from_s]))

    def max_px(self, from_s: float) -> float:
        return max(e for t, e in self.errors_px if t >= from_s)


def crossing(t_s: float) -> np.ndarray:
    return kin.boresight(-22.0 + RATE_DPS * t_s, 8.0)


def crossing_residual_px(monkeypatch, compensate: bool) -> tuple[float, float]:
    """(RMS, max) pixel error of a target crossing at RATE_DPS, after a second of acquisition."""
    with virtual_live(monkeypatch) as v:
        v.live.target(-25.0, 5.0)
        assert v.live.wait_settled(PATIENT_S)
        tracker = PixelTracker(v.live, compensate_latency=compensate)
        camera = SyntheticCamera(v, lambda u, w, age: tracker.look_at_pixel(u, w, age_s=age),
                                 crossing, duration_s=2.6)
        camera.run()
        return camera.rms_px(1.0), camera.max_px(1.0)


def test_latency_compensation_keeps_a_crossing_target_centred_and_without_it_the_error_is_many_times_larger(
        monkeypatch):
    rms_on, max_on = crossing_residual_px(monkeypatch, compensate=True)
    rms_off, max_off = crossing_residual_px(monkeypatch, compensate=False)
    # 1 px is 0.1 deg at 640 px over 60 deg, an encoder tick 0.088 deg (0.9 px): within a tick.
    # Without the compensation (the pose now for a picture 0.1 s old) the head never settles on
    # the target: its own motion feeds back into the estimate, and the target leaves the picture.
    assert rms_on < 1.5 and max_on < 3.0, (rms_on, max_on)
    assert rms_off > 20 * rms_on, (rms_on, rms_off, max_off)


def test_a_target_crossing_is_followed_through_live_look_at_pixel_with_the_configured_latency(monkeypatch):
    # the session's own tracker: no age given, so the camera's latency_s is the picture's age
    with virtual_live(monkeypatch) as v:
        live = v.live
        live.target(-25.0, 5.0)
        assert live.wait_settled(PATIENT_S)
        camera = SyntheticCamera(v, lambda u, w, age: live.look_at_pixel(u, w), crossing, duration_s=2.0)
        camera.run()
        assert camera.rms_px(1.0) < 1.5, camera.errors_px
        end_s = camera.start_s + camera.duration_s       # the loop ran on meanwhile: at the camera's end
        direction, omega_dps = live.pixel_tracker().estimate(end_s)
        # where the target is now and how it moves: 20 deg/s about the vertical (the part of a rate
        # along the direction itself moves nothing and cannot be seen: compare the motion d' = omega x d)
        truth = crossing(camera.duration_s)
        # (within about a tick's motion, 0.2 deg at 20 deg/s: the read-back is stamped when it is read)
        assert math.degrees(math.atan2(np.linalg.norm(np.cross(direction, truth)), np.dot(direction, truth))) < 0.3
        np.testing.assert_allclose(np.cross(omega_dps, direction), np.cross([0.0, 0.0, RATE_DPS], direction),
                                   atol=0.5)


def test_a_pixel_in_json_is_taken_by_live_command_as_on_follows_stdin(monkeypatch):
    with virtual_live(monkeypatch) as v:
        # 160 px right of and 120 px above the centre of a still picture: a still target there
        pan_seen, tilt_seen = (float(a) for a in kin.principal_angles(
            model.pixel_to_direction(CAMERA, 0.0, 0.0, 480.0, 120.0)))
        v.live.command({"pixel": [480.0, 120.0], "age_s": 0.0})
        wait_for(lambda: abs(v.servo_deg(1) - pan_seen) < 0.1 and abs(v.servo_deg(2) - tilt_seen) < 0.1,
                 PATIENT_S, "the head to centre the pixel", live=v.live)
        assert pan_seen < -10.0 and tilt_seen > 5.0        # to the right (pan down) and up


def test_a_detectors_first_line_read_as_the_session_begins_is_taken_not_refused(monkeypatch):
    # `my_detector | pantilt follow`: the detector's first lines wait in the pipe while pantilt
    # starts, and are read as the session begins, 80 ms old: before its first reading of the pose,
    # while the head had not been moved yet (runtime/pose_history.py: BEFORE_FIRST_S)
    with virtual_live(monkeypatch) as v:
        first_s = v.live.poses.span_s()[0]
        assert v.live.now_s() - 0.08 < first_s           # the picture is older than the history
        pan_seen, tilt_seen = (float(a) for a in kin.principal_angles(
            model.pixel_to_direction(CAMERA, 0.0, 0.0, 480.0, 120.0)))
        v.live.command({"pixel": [480.0, 120.0], "age_s": 0.08})
        wait_for(lambda: abs(v.servo_deg(1) - pan_seen) < 0.1 and abs(v.servo_deg(2) - tilt_seen) < 0.1,
                 PATIENT_S, "the head to centre the pixel", live=v.live)
        assert v.live.pixel_tracker().detections == 1


def test_a_lost_target_holds_then_goes_home(monkeypatch):
    # the decisions (held where last estimated, not carried on; then on_lost) are test_camera_tracker.py's;
    # here they reach the servos
    camera = dataclasses.replace(CAMERA, on_lost="home", lost_timeout_s=1.5)
    with virtual_live(monkeypatch, camera) as v:
        live = v.live
        live.target(-30.0, 5.0)
        assert live.wait_settled(PATIENT_S)
        live.look_at_pixel(400.0, 240.0, age_s=0.0)       # 80 px right of the centre: pan -38.2 deg
        pan_seen = -30.0 - math.degrees(math.atan(80.0 / CAMERA.fx_px))
        wait_for(lambda: abs(v.servo_deg(1) - pan_seen) < 0.1, PATIENT_S, "the head on the target", live=v.live)
        live.command({"lost": True})
        lost_s = live.now_s()
        wait_for(lambda: abs(v.servo_deg(1)) < 0.1 and abs(v.servo_deg(2)) < 0.1, PATIENT_S, "the head at home",
                 live=v.live)
        # from the pose history afterwards: held where it was seen until lost_timeout_s, then home
        held = [live.pose_at(lost_s + dt) for dt in (0.1, 0.5, 0.9)]
        assert all(p is not None and abs(p[0] - pan_seen) < 0.1 and abs(p[1] - 5.0) < 0.1 for p in held), held


def test_a_target_lost_without_a_word_is_held_then_scanned_for(monkeypatch):
    camera = dataclasses.replace(CAMERA, on_lost="scan", scan_offsets_deg=((-10.0, 0.0), (10.0, 0.0)),
                                 scan_speed_dps=30.0)
    with virtual_live(monkeypatch, camera) as v:
        v.live.look_at_pixel(320.0, 240.0, age_s=0.0)       # seen once, in the middle, then never again
        seen = (v.servo_deg(1), v.servo_deg(2))
        # the scan sweeps pan +-10 deg around where it was seen, tilt unchanged
        wait_for(lambda: v.servo_deg(1) < seen[0] - 9.0, PATIENT_S, "the scan to reach its left end", live=v.live)
        wait_for(lambda: v.servo_deg(1) > seen[0] + 9.0, PATIENT_S, "the scan to reach its right end", live=v.live)
        assert abs(v.servo_deg(2) - seen[1]) < 0.2


def test_pixels_the_camera_cannot_have_seen_are_refused_and_change_nothing(monkeypatch):
    with virtual_live(monkeypatch) as v:
        live = v.live
        with pytest.raises(CommandError, match=r"pixel\[0\] 641: outside the picture's 0..640 px"):
            live.look_at_pixel(641.0, 10.0)
        with pytest.raises(CommandError, match=r"pixel\[1\] -1: outside"):
            live.command({"pixel": [10, -1]})
        with pytest.raises(CommandError, match="in the future"):
            live.command({"pixel": [10, 10], "t_capture_s": live.now_s() + 5.0})
        with pytest.raises(CommandError, match="no read-back pose"):
            live.command({"pixel": [10, 10], "t_capture_s": live.now_s() - 9.9})
        assert live.state().mode == "hold" and live.pixel_tracker().detections == 0


def test_a_pixel_needs_the_camera_model(monkeypatch):
    with virtual_live(monkeypatch, camera=None) as v:
        with pytest.raises(CommandError, match="needs the camera model: add a camera: section"):
            v.live.look_at_pixel(10.0, 10.0)
