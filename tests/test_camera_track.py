"""`pantilt track --camera`'s loop (camera/follower.py: follow_camera, CameraFollower) on the simulated
camera stepped on virtual time (camera_stepped.py): real rendering from the emulated servos' positions,
real JPEG, real OpenCV ArUco detection; the reference is each frame's ground truth (where the target
really is in the picture, from simcam's own projection, checked against cv2.projectPoints in
test_simcam_render.py), never the tracker's own estimate.

320x240 at 60 deg: 1 px is 0.19 deg; an encoder tick (0.088 deg) is 0.46 px.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from camera_stepped import SMALL_CAMERA, SteppedCamera, scene_of, stepped_head

from pantilt.controller.camera.detect import make_detector
from pantilt.controller.camera.follower import CameraFollower, follow_camera

pytestmark = pytest.mark.slow     # virtual time, but a few seconds each: every frame is rendered and detected

CENTRE_PX = (160.0, 120.0)


def _run(scene, camera=SMALL_CAMERA, duration_s: float = 3.0, **stepped):
    """follow_camera for `duration_s` (or until the camera dies): (per delivered frame (scene t, the
    target's true distance from the centre in px or None when out of view, head pan, head tilt),
    the follower, what follow_camera returned, the session's state after)."""
    with stepped_head(camera) as (live, sim, head_config):
        feed = SteppedCamera(live, sim, head_config, scene, **stepped)
        follower = CameraFollower(live, make_detector("aruco:7"))
        dead = follow_camera(live, follower, feed, duration_s=duration_s)
        rows = []
        for index in feed.delivered:
            truth = feed.truth(index)
            target = truth["target"]
            error = None if not target["in_view"] else math.hypot(target["pixel"][0] - CENTRE_PX[0],
                                                                  target["pixel"][1] - CENTRE_PX[1])
            rows.append((truth["scene_t_s"], error, truth["head"]["pan_deg"], truth["head"]["tilt_deg"]))
        return rows, follower, dead, live.state()


def _errors(rows, from_s, to_s=math.inf):
    return [e for t, e, _, _ in rows if from_s <= t < to_s]


def test_a_still_target_off_centre_is_acquired_and_centred():
    rows, follower, dead, state = _run(scene_of((0, 12, 6)), duration_s=2.5)
    assert dead is None
    assert rows[0][1] > 50            # it starts well off the centre (pan 12, tilt 6 from pan 0, tilt 0)
    late = _errors(rows, 1.0)
    assert all(e is not None and e < 1.0 for e in late), late
    # the head points at the target: where the truth says it is (the camera has no misalignment)
    assert abs(rows[-1][2] - 12.0) < 0.2 and abs(rows[-1][3] - 6.0) < 0.2, rows[-1]
    assert follower.stats.total().detection_rate == 1.0 and state.settled


def test_a_crossing_target_is_followed_within_a_pixel_with_its_motion_fed_forward():
    # 20 deg/s across the picture, picture 100 ms old when it arrives (and the configured latency_s)
    rows, follower, dead, _ = _run(scene_of((0, -20, 5, 20)), duration_s=3.5)
    late = _errors(rows, 1.0)
    assert all(e is not None for e in late)
    rms = math.sqrt(np.mean(np.square(late)))
    assert rms < 1.0 and max(late) < 2.0, (rms, max(late))
    assert rows[-1][2] > 40.0       # it went along: from pan -20 at 20 deg/s for over 3 s


def test_without_the_latency_the_head_never_settles_on_a_crossing_target():
    # the camera serves pictures 100 ms old; a camera: section saying latency_s 0 takes the pose at
    # their arrival (what trackers that ignore the latency do): the head's own motion is taken for the target's
    scene = scene_of((0, -20, 5, 20))
    on = _errors(_run(scene, duration_s=3.5)[0], 1.0)
    off_rows = _run(scene, dataclasses.replace(SMALL_CAMERA, latency_s=0.0), duration_s=3.5)[0]
    off = [e if e is not None else 160.0 for e in _errors(off_rows, 1.0)]     # out of view: at least the edge
    rms_on, rms_off = (math.sqrt(np.mean(np.square(e))) for e in (on, off))
    assert rms_off > 20 * rms_on and rms_off > 10.0, (rms_on, rms_off)


def test_a_target_lost_is_held_for_then_reacquired_when_it_comes_back():
    # in view at pan 5; at 1.5 s it jumps out of the picture (pan 80), at 3.5 s it is back at pan 9, tilt 4
    scene = scene_of((0, 5, 3), (1.5, 5, 3), (1.5001, 80, 3), (3.5, 80, 3), (3.5001, 9, 4))
    rows, follower, dead, state = _run(scene, duration_s=5.5)
    assert dead is None
    held = [(pan, tilt) for t, _, pan, tilt in rows if 1.6 <= t < 3.5]
    assert all(e is None for e in _errors(rows, 1.6, 3.5))        # out of view all that time
    # camera.on_lost hold (SMALL_CAMERA): it stays where it last saw it, it does not run on
    assert all(abs(pan - 5.0) < 0.3 and abs(tilt - 3.0) < 0.3 for pan, tilt in held), held[::10]
    back = _errors(rows, 4.5)
    assert back and all(e is not None and e < 1.0 for e in back), back
    assert abs(rows[-1][2] - 9.0) < 0.2 and abs(rows[-1][3] - 4.0) < 0.2


def test_a_camera_that_stops_delivering_stops_the_head_and_is_reported():
    camera = dataclasses.replace(SMALL_CAMERA, lost_timeout_s=10.0)
    with stepped_head(camera) as (live, sim, head_config):
        feed = SteppedCamera(live, sim, head_config, scene_of((0, -10, 5, 10)), die_at_s=1.5, dead_after_s=1.0)
        follower = CameraFollower(live, make_detector("aruco:7"))
        dead = follow_camera(live, follower, feed, duration_s=30.0)
        ended_s = live.now_s()
        assert dead is not None and "simulated camera: no frame for 1 s" in str(dead)
        # it ended soon after the last frame (latency 0.1 s + the dead-man's 1 s + the stop), not at --duration
        assert ended_s - feed.frames.start_s < 1.5 + 0.1 + 1.0 + 1.0
        state = live.state()
        assert state.settled and state.pan_dps == 0.0 and state.tilt_dps == 0.0
        # at rest: the read-back no longer changes
        before = live.pose_at(live.now_s() - 0.2)
        live.run_for(1.0)
        after = live.pose_at(live.now_s())
        assert before is not None and after is not None and abs(after[0] - before[0]) < 0.05
        assert head_config.pan.min_deg <= after[0] <= head_config.pan.max_deg


def _overshoot_deg(rows, target_pan_deg: float) -> float:
    return max(pan for _, _, pan, _ in rows) - target_pan_deg


def test_pictures_held_up_by_a_busy_machine_do_not_make_the_head_swing_when_the_camera_stamps_them():
    # each picture reaches the reader up to 0.5 s late, at random (a machine too busy to read it at
    # once: what made `pantilt track` swing round a still marker, issue 25). The simulated camera's
    # stream stamps each picture when it is taken (X-Timestamp, on our monotonic clock): the pose is
    # taken at that time, however late the picture came, and the head settles on the marker.
    for seed in range(3):
        rows, follower, dead, state = _run(scene_of((0, 12, 6)), duration_s=4.0, held_up_s=0.5, stamped=True,
                                           seed=seed)
        assert dead is None and _overshoot_deg(rows, 12.0) < 0.5, (seed, _overshoot_deg(rows, 12.0))
        late = _errors(rows, 3.0)
        assert late and all(e is not None and e < 1.5 for e in late), (seed, late)
    # the same pictures timed by their arrival (a camera that does not stamp them, and pantilt before
    # it read the stamps): taken for younger than they are, the head chases its own motion
    swings = [_overshoot_deg(_run(scene_of((0, 12, 6)), duration_s=4.0, held_up_s=0.5, seed=seed)[0], 12.0)
              for seed in range(3)]
    assert min(swings) > 5.0, swings


def test_a_camera_stamping_on_our_clock_needs_no_latency_and_a_wrong_one_does_not_matter():
    # the camera serves pictures at once (latency 0); the camera: section says 0.1 s. Stamped on our
    # clock (the simulated camera's X-Timestamp), the stamp is the picture's time and the crossing
    # target is followed as closely as with the latency right; timed by arrival, the wrong latency
    # takes each picture for 0.1 s older than it is, and the head lags the target by 2 deg and more
    scene = scene_of((0, -20, 5, 20))
    stamped = _errors(_run(scene, duration_s=3.5, latency_s=0.0, stamped=True)[0], 1.0)
    arrival_rows = _run(scene, duration_s=3.5, latency_s=0.0)[0]
    arrival = [e if e is not None else 160.0 for e in _errors(arrival_rows, 1.0)]
    rms_stamped, rms_arrival = (math.sqrt(np.mean(np.square(e))) for e in (stamped, arrival))
    assert all(e is not None for e in stamped) and rms_stamped < 1.0 and max(stamped) < 2.0, rms_stamped
    assert rms_arrival > 5.0, rms_arrival
