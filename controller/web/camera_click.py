"""Click-to-center: a point clicked on the live picture becomes the pose that puts it on the picture's
principal point, sent as a live command of the console (`Console.command`: the same service, owner
rules and STOP as every other command; refused while a job runs).

    {"pixel": [u, v], "frame": N}      u right, v down, OpenCV's pixels of frame N as the page showed it

The pixel is turned into a direction with the pose the head had *when frame N was taken* (its grab
time less `camera.latency_s`), so a click on a picture of a moving head points where that picture
looked. That pose is found as the frame is prepared for the page (`frame_pose`, a few ms after its
grab): from the live session's pose history, or, with no session running (the head resting since
the console closed it), where the servos were last read resting. The pose aimed at allows for the
camera's misalignment (`camera/model.aim_pose`) and is checked against the joint limits before
anything moves. A pose, not a pixel target: the pixel tracker follows a detector's stream (it
coasts, then runs `camera.on_lost`, a scan or home, a second after the last detection); a click
names one point, centred and held.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from ..camera import model
from ..errors import UsageError
from ..live.wire_json import describe, known_keys, number
from .camera_feed import CameraFeed

if TYPE_CHECKING:                  # OpenCV is an extra: frames.py is imported only with a camera
    from ..camera.frames import Frame

NO_CAMERA_MODEL = ("a click needs the camera model: add a camera: section to the head configuration "
                   "(width_px, height_px, hfov_deg; see docs/camera.md)")
KEYS = ("pixel", "frame")


def click_target(console, feed: CameraFeed, body: Any) -> dict:
    """The pose (pan, tilt, deg) that centres the clicked point, commanded; UsageError naming the
    field at fault (nothing moves then)."""
    camera = console.config.camera
    if camera is None:
        raise UsageError(NO_CAMERA_MODEL)
    u_px, v_px, number = _parsed(body)
    shown = feed.shown(number)
    if shown is None:
        raise UsageError(f"frame {number}: not one of the frames shown lately (a click names a frame of "
                         "the last few seconds)")
    if (shown.width_px, shown.height_px) != (camera.width_px, camera.height_px):
        raise UsageError(f"the camera's pictures are {shown.width_px}x{shown.height_px} px but the camera: "
                         f"section says {camera.width_px}x{camera.height_px}: its pixels cannot be aimed at")
    if not 0.0 <= u_px <= camera.width_px:
        raise UsageError(f"pixel[0] {u_px:g}: outside the picture's 0..{camera.width_px} px")
    if not 0.0 <= v_px <= camera.height_px:
        raise UsageError(f"pixel[1] {v_px:g}: outside the picture's 0..{camera.height_px} px")
    pan_deg, tilt_deg = shown.pose_deg if shown.pose_deg is not None else _rest_pose(console)
    direction = model.pixel_to_direction(camera, pan_deg, tilt_deg, u_px, v_px)
    aim_pan, aim_tilt = model.aim_pose(camera, direction)
    aim_pan += 360.0 * round((pan_deg - aim_pan) / 360.0)       # the turn nearest the head's pan
    if not console.config.pan.contains(aim_pan):
        aim_pan = math.remainder(aim_pan, 360.0)
    console.command({"pan": aim_pan, "tilt": aim_tilt})
    return {"pan": aim_pan, "tilt": aim_tilt, "from": {"pan": pan_deg, "tilt": tilt_deg}}


def _parsed(body: Any) -> tuple[float, float, int]:
    known_keys(body, frozenset(KEYS), "a click")
    pixel, frame = body.get("pixel"), body.get("frame")
    if not isinstance(pixel, list) or len(pixel) != 2:
        raise UsageError(f"pixel: expected [u, v] (pixels, u right, v down), got {describe(pixel)}")
    if isinstance(frame, bool) or not isinstance(frame, int) or not 0 <= frame < 2 ** 53:
        raise UsageError(f"frame: expected the number of the frame clicked (a whole number), got {describe(frame)}")
    return number("pixel[0]", pixel[0]), number("pixel[1]", pixel[1]), frame


def frame_pose(console, frame: Frame) -> tuple[float, float] | None:
    """The head's pose when the camera's `frame` was taken, asked as the frame is prepared: from the
    running session's read-back history at the picture's time (camera/frames.py's `taken_at_s`: its
    stamp, or its arrival less `camera.latency_s`; the session's first reading for a moment just
    before it began: the head was resting), else where the servos were last read resting (None
    before the first reading)."""
    from ..camera.frames import taken_at_s  # a frame came: OpenCV is there

    camera = console.config.camera
    t_s = taken_at_s(frame, camera.latency_s if camera is not None else 0.0)
    live = console.service.live_if_running()
    if live is not None:
        span = live.poses.span_s()
        pose = live.pose_at(max(t_s, span[0])) if span is not None else None
        if pose is not None:
            return float(pose[0]), float(pose[1])
    state = console.snapshot()
    pan_deg, tilt_deg = state.get("pan"), state.get("tilt")
    return None if pan_deg is None or tilt_deg is None else (float(pan_deg), float(tilt_deg))


def _rest_pose(console) -> tuple[float, float]:
    """Where the servos are now (a frame whose pose was not known as it was prepared: at rest)."""
    joints = console.service.status().joints
    pan_deg, tilt_deg = joints["pan"].angle_deg, joints["tilt"].angle_deg
    if pan_deg is None or tilt_deg is None or not (math.isfinite(pan_deg) and math.isfinite(tilt_deg)):
        raise UsageError("the head's pose cannot be read back: a click cannot be aimed")
    return float(pan_deg), float(tilt_deg)
