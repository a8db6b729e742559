"""The overlay (the image centre's crosshair, the detection, the pixel error) and `--record FILE.mp4`.

`draw_overlay` returns a copy of the frame with, in the image's own pixels: a crosshair at the aim
point (the image centre unless `centre_px` says otherwise, e.g. the camera model's cx, cy), the
detection's outline and a cross at its pixel, a line from the aim point to it, and a text line
with what was found and the pixel error (du, dv) = target - aim point. `VideoRecorder` writes such
frames to an MP4 (OpenCV's FFmpeg writer, fourcc mp4v: the one of this build that writes .mp4;
avc1/H264 do not open) and refuses a path it cannot write with one UsageError line.
"""
from __future__ import annotations

import os

import cv2
import numpy as np

from ..errors import OutputError, UsageError
from ..safe_text import printable
from .detect import Detection

CENTRE_COLOUR = (255, 255, 255)     # BGR
TARGET_COLOUR = (0, 255, 0)
LOST_COLOUR = (0, 0, 255)
FOURCC = {".mp4": "mp4v", ".avi": "MJPG"}


def pixel_error(detection: Detection, centre_px: tuple[float, float]) -> tuple[float, float]:
    """(du, dv) in px: where the target is, less the aim point (u right, v down)."""
    return detection.u_px - centre_px[0], detection.v_px - centre_px[1]


def draw_overlay(image: np.ndarray, detection: Detection | None, *, centre_px: tuple[float, float] | None = None,
                 text: str = "") -> np.ndarray:
    """A copy of `image` (BGR) with the crosshair, the detection and its pixel error drawn (module docstring);
    `text` is added to the status line (the frame rate, say)."""
    out = image.copy() if image.ndim == 3 else cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    height, width = out.shape[:2]
    cu, cv = centre_px if centre_px is not None else ((width - 1) / 2.0, (height - 1) / 2.0)
    arm = max(6, min(width, height) // 20)
    centre = (round(cu), round(cv))
    cv2.line(out, (centre[0] - arm, centre[1]), (centre[0] + arm, centre[1]), CENTRE_COLOUR, 1, cv2.LINE_8)
    cv2.line(out, (centre[0], centre[1] - arm), (centre[0], centre[1] + arm), CENTRE_COLOUR, 1, cv2.LINE_8)
    if detection is None:
        status = "lost"
        colour = LOST_COLOUR
    else:
        colour = TARGET_COLOUR
        du, dv = pixel_error(detection, (cu, cv))
        status = f"{printable(detection.label)} error {du:+.1f} {dv:+.1f} px"
        target = (round(detection.u_px), round(detection.v_px))
        if len(detection.outline_px) >= 3:
            polygon = np.round(np.array(detection.outline_px)).astype(np.int32).reshape(-1, 1, 2)
            cv2.polylines(out, [polygon], True, colour, 2, cv2.LINE_8)
        cv2.drawMarker(out, target, colour, cv2.MARKER_CROSS, arm, 2)
        cv2.line(out, centre, target, colour, 1, cv2.LINE_AA)
    line = f"{status}  {text}".strip()
    cv2.putText(out, line, (8, height - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(out, line, (8, height - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.5, colour, 1, cv2.LINE_AA)
    return out


class VideoRecorder:
    """Frames of `size_px` (width, height) written to `path` (.mp4, or .avi) at `fps`. A context
    manager; `close()` is idempotent. UsageError (one line naming the path) when it cannot be written."""

    def __init__(self, path: str | os.PathLike, size_px: tuple[int, int], fps: float, *, flag: str = "--record"):
        self.path = os.fspath(path)
        shown = f"{flag} {printable(self.path)}"
        suffix = os.path.splitext(self.path)[1].lower()
        if suffix not in FOURCC:
            raise UsageError(f"{shown}: give a file name ending in {' or '.join(FOURCC)}")
        _check_writable(shown, self.path)
        width, height = (int(n) for n in size_px)
        if width <= 0 or height <= 0 or not 0 < fps <= 1000:
            raise UsageError(f"{shown}: frame size {width}x{height} px at {fps:g} fps cannot be recorded")
        self.size_px = (width, height)
        self._writer: cv2.VideoWriter | None = cv2.VideoWriter(self.path, cv2.VideoWriter.fourcc(*FOURCC[suffix]),
                                                               float(fps), self.size_px)
        if not self._writer.isOpened():
            self._writer = None
            raise UsageError(f"{shown}: OpenCV cannot write a video there")
        self.frames = 0

    def __enter__(self) -> VideoRecorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def write(self, image: np.ndarray) -> None:
        """One frame (resized to the recording's size if it differs); OutputError once closed."""
        if self._writer is None:
            raise OutputError(f"cannot write the recording {self.path}: it is closed")
        if (image.shape[1], image.shape[0]) != self.size_px:
            image = cv2.resize(image, self.size_px)
        self._writer.write(image if image.ndim == 3 else cv2.cvtColor(image, cv2.COLOR_GRAY2BGR))
        self.frames += 1

    def close(self) -> None:
        """Finish the file (its index is written here: a recording not closed does not play)."""
        if self._writer is not None:
            self._writer.release()
            self._writer = None


def _check_writable(shown: str, path: str) -> None:
    real = os.path.realpath(path)
    directory = os.path.dirname(real)
    if os.path.isdir(real):
        raise UsageError(f"{shown}: is a directory; give a file name")
    if os.path.exists(real) and not os.path.isfile(real):
        raise UsageError(f"{shown}: is not a regular file; refusing to write to it")
    if not os.path.isdir(directory):
        raise UsageError(f"{shown}: the directory {os.path.dirname(os.path.abspath(path))} does not exist")
    if not os.access(directory, os.W_OK) or (os.path.exists(real) and not os.access(real, os.W_OK)):
        raise UsageError(f"{shown}: not writable")
