"""The pixel tracker's decisions (camera/tracker.py) on a stand-in session with a clock and a pose
history the test sets: the latency compensation, the fitted rate, and what a lost target does.
Deterministic: no loop, no waiting. The reference for every direction is the test's own formula,
the pixels are made by the camera model (checked against OpenCV in test_camera_model.py)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pytest

from pantilt.controller.camera import model
from pantilt.controller.camera.tracker import COAST_S, PixelTracker
from pantilt.controller.geometry import kinematics as kin
from pantilt.controller.motion.targets import JointTarget, LookAtTarget
from pantilt.controller.settings.camera_config import CameraConfig
from pantilt.controller.settings.model import DEFAULT_HEAD, HeadConfig

CAMERA = CameraConfig.from_hfov(640, 480, 60.0, latency_s=0.1, lost_timeout_s=1.0)


@dataclass
class StandIn:
    """A live session's clock, pose history (a function of time) and track(); nothing moves."""

    pose_of: object = lambda t: (0.0, 0.0)
    t_s: float = 100.0
    period_s: float = 0.01
    head: HeadConfig = field(default_factory=lambda: DEFAULT_HEAD)
    providers: list = field(default_factory=list)

    def now_s(self) -> float:
        return self.t_s

    def pose_at(self, t_s: float):
        return self.pose_of(t_s)

    def track(self, provider) -> None:
        self.providers.append(provider)


def angle_deg(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return math.degrees(math.atan2(np.linalg.norm(np.cross(a, b)), np.dot(a, b)))


def target_at(t_s: float) -> np.ndarray:
    return kin.boresight(-5.0 + 20.0 * (t_s - 100.0), 3.0)     # crossing at 20 deg/s


def feed(live: StandIn, tracker: PixelTracker, until_s: float, age_s: float = 0.1, fps: float = 30.0) -> None:
    """Detections of `target_at` in pictures taken `age_s` before they arrive, at the pose then."""
    while live.t_s < until_s:
        live.t_s += 1.0 / fps
        taken_s = live.t_s - age_s
        u, v = model.direction_to_pixel(CAMERA, *live.pose_of(taken_s), target_at(taken_s))
        tracker.look_at_pixel(float(u), float(v), age_s=age_s)


def test_the_pose_at_the_capture_time_makes_the_direction_and_the_pose_now_would_be_off_by_the_heads_motion():
    # the head pans at 30 deg/s while the target crosses at 20 deg/s: the picture 0.1 s old was
    # taken 3 deg of head motion ago
    live = StandIn(pose_of=lambda t: (-10.0 + 30.0 * (t - 100.0), 0.0))
    on, off = PixelTracker(live, CAMERA), PixelTracker(live, CAMERA, compensate_latency=False)
    for tracker in (on, off):
        live.t_s = 100.0
        feed(live, tracker, 100.5)
    now_s = live.t_s
    # (a pan at tilt 3 deg is a small circle, fitted by a line over 0.4 s: 0.01 deg, a tenth of a px)
    assert angle_deg(on.estimate(now_s)[0], target_at(now_s)) < 0.03
    # without it: the head's 3 deg over the latency, less the target's 2 deg it was not extrapolated by
    assert angle_deg(off.estimate(now_s)[0], target_at(now_s)) == pytest.approx(1.0, abs=0.1)
    omega_on = on.estimate(now_s)[1]
    np.testing.assert_allclose(np.cross(omega_on, target_at(now_s)), np.cross([0, 0, 20.0], target_at(now_s)),
                               atol=0.2)


def test_the_provider_leads_the_target_by_a_tick_with_its_rate():
    live = StandIn()
    tracker = PixelTracker(live, CAMERA)
    feed(live, tracker, 100.5)
    command = tracker(live.t_s)
    assert isinstance(command.target, LookAtTarget)
    assert angle_deg(command.target.direction, target_at(live.t_s + live.period_s)) < 0.03
    rate = np.cross(command.omega_dps, command.target.direction)
    np.testing.assert_allclose(rate, np.cross([0, 0, 20.0], command.target.direction), atol=0.2)
    assert live.providers and all(p is tracker for p in live.providers)    # each detection re-arms track()


def test_a_misaligned_camera_is_aimed_so_the_target_is_in_the_middle_of_the_picture():
    camera = CameraConfig.from_hfov(640, 480, 60.0, mount_rpy_deg=(0.5, 1.0, -2.0))
    live = StandIn()
    tracker = PixelTracker(live, camera)
    tracker.look_at_pixel(500.0, 100.0, age_s=0.0)
    seen = model.pixel_to_direction(camera, 0.0, 0.0, 500.0, 100.0)
    command = tracker(live.t_s)
    pan, tilt = (float(a) for a in kin.principal_angles(command.target.direction))
    np.testing.assert_allclose(model.direction_to_pixel(camera, pan, tilt, seen), [320.0, 240.0], atol=1e-6)


@pytest.mark.parametrize("on_lost", ["hold", "home", "scan"])
def test_a_lost_target_is_held_where_it_was_then_on_lost(on_lost):
    camera = CameraConfig.from_hfov(640, 480, 60.0, lost_timeout_s=1.0, on_lost=on_lost,
                                    scan_offsets_deg=((-10.0, 0.0), (10.0, 0.0)), scan_speed_dps=10.0)
    live = StandIn()
    tracker = PixelTracker(live, camera)
    feed(live, tracker, 100.5, age_s=0.0)
    last_seen_s = live.t_s
    lost_s = last_seen_s + 0.05
    live.t_s = lost_s
    tracker.lost()
    held = tracker(lost_s + 0.01)
    # held still (no rate) where the target was when it was lost, not carried on at 20 deg/s
    assert isinstance(held.target, JointTarget) and not held.moving
    assert angle_deg(kin.boresight(held.target.pan_deg, held.target.tilt_deg), target_at(lost_s)) < 0.05
    assert tracker(last_seen_s + 0.9) == held
    after = tracker(last_seen_s + 1.5)
    if on_lost == "hold":
        assert after == held
    elif on_lost == "home":
        assert after.target == JointTarget(0.0, 0.0) and not after.moving
    else:     # 0.5 s into the scan at 10 deg/s: 5 deg left of the hold, sweeping left
        assert after.target.pan_deg == pytest.approx(held.target.pan_deg - 5.0)
        assert after.target.tilt_deg == pytest.approx(held.target.tilt_deg)
        assert (after.pan_rate_dps, after.tilt_rate_dps) == (pytest.approx(-10.0), 0.0)
    # a detection ends it: tracking again
    live.t_s = last_seen_s + 2.0
    tracker.look_at_pixel(320.0, 240.0, age_s=0.0)
    resumed = tracker(live.t_s)
    assert isinstance(resumed.target, LookAtTarget) and not resumed.moving     # a new sighting: a new fit
    assert angle_deg(resumed.target.direction, (1.0, 0.0, 0.0)) < 1e-9


def test_detections_that_stop_coming_are_coasted_over_then_held():
    live = StandIn()
    tracker = PixelTracker(live, CAMERA)
    feed(live, tracker, 100.5, age_s=0.0)
    last_s = live.t_s
    coasting = tracker(last_s + COAST_S * 0.8)
    assert isinstance(coasting.target, LookAtTarget) and coasting.moving      # a few dropped frames
    held = tracker(last_s + COAST_S + 0.1)
    assert isinstance(held.target, JointTarget) and not held.moving
    assert tracker(last_s + COAST_S + 0.3) == held


def test_a_near_target_is_aimed_through_the_offset_cameras_centre():
    # a camera 8 cm above and 3 cm left of the axes, a target 1.2 m away: parallax of a few degrees
    camera = CameraConfig.from_hfov(640, 480, 60.0, offset_m=(0.0, 0.03, 0.08))
    live = StandIn(pose_of=lambda t: (10.0, 5.0))
    tracker = PixelTracker(live, camera)
    tracker.look_at_pixel(200.0, 300.0, age_s=0.0, distance_m=1.2)
    point = 1.2 * model.pixel_to_direction(camera, 10.0, 5.0, 200.0, 300.0, distance_m=1.2)
    pan, tilt = (float(a) for a in kin.principal_angles(tracker(live.t_s).target.direction))
    np.testing.assert_allclose(model.direction_to_pixel(camera, pan, tilt, point, distance_m=1.2), [320.0, 240.0],
                               atol=1e-6)
    # the target's direction from the axes is the near point's, off the pixel's ray by the parallax
    direction = tracker.estimate(live.t_s)[0]
    assert angle_deg(direction, point) < 1e-9
    assert angle_deg(direction, model.pixel_to_direction(camera, 10.0, 5.0, 200.0, 300.0)) > 2.0
