"""Detectors: where the target is in a frame, as the pixel (u, v) the tracker centres.

Each detector is `detect(image) -> Detection | None` on a BGR image (None: not found in it). KIND, as
`pantilt track --detect KIND` takes it:

    aruco[:ID]     an ArUco marker (cv2.aruco, dictionary DICT_4X4_50 unless another is given): its
                   centre, the mean of its four corners; without ID, the marker nearest the previous
                   detection when several are in view (the largest at first)
    color:H1-H2    a blob whose hue is in H1..H2 degrees (0-360, wrapping: 340-20 is red), with
                   saturation and value above floors: the centroid of the largest such contour
                   above an area floor
    face           the largest frontal face found by OpenCV's Haar cascade (OpenCV 4; OpenCV 5
                   moved the cascades to opencv-contrib: refused with a line saying so)

A detector program (`--detector CMD`) is `external.ExternalDetector`. A bad KIND is one UsageError
line naming it and what is allowed.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Protocol

import cv2
import numpy as np

from ..errors import UsageError
from ..safe_text import brief_repr

KINDS = "aruco[:ID], color:H1-H2 (hue in degrees, 0-360) or face"
DEFAULT_DICTIONARY = "DICT_4X4_50"
SATURATION_FLOOR = 80         # of 255: greys and pastels are not a colour target
VALUE_FLOOR = 50              # of 255: nor is the dark
AREA_FLOOR_PX = 30.0          # a blob smaller than this is noise
FACE_CASCADE = "haarcascade_frontalface_default.xml"
MIN_MARKER_DISTANCE_RATE = 0.05


@dataclass(frozen=True)
class Detection:
    """A target found: its pixel (u right, v down, px), its size (px: a marker's side, a blob's
    equivalent diameter, a face's width), a confidence in 0..1, what was found (`label`, for the overlay
    and the trace), its outline (corner pixels, when known) and, from a detector program, its capture time
    on the monotonic clock (None: the frame's own time)."""

    u_px: float
    v_px: float
    size_px: float
    confidence: float
    label: str
    outline_px: tuple[tuple[float, float], ...] = ()
    capture_s: float | None = None


class Detector(Protocol):
    label: str

    def detect(self, image: np.ndarray) -> Detection | None: ...


@dataclass(frozen=True)
class DetectorSpec:
    """A parsed KIND: `kind` ("aruco", "color", "face"), a marker id, a hue range in degrees."""

    kind: str
    marker_id: int | None = None
    hue_deg: tuple[float, float] | None = None


def parse_kind(text: str, *, or_else: str | None = None) -> DetectorSpec:
    """The DetectorSpec of a KIND string (module docstring); UsageError naming it and the kinds allowed
    (and `or_else`, the caller's other way to name a detector, such as `--detector CMD`)."""
    given = brief_repr(text)
    name, _, argument = text.strip().partition(":")
    name = name.lower()
    if name == "aruco":
        if not argument:
            return DetectorSpec("aruco")
        if not re.fullmatch(r"\d{1,4}", argument):
            raise UsageError(f"--detect {given}: the marker ID must be a whole number, 0 or more (aruco:7); "
                             f"allowed: {KINDS}")
        return DetectorSpec("aruco", marker_id=int(argument))
    if name == "color":
        match = re.fullmatch(r"\s*(\d+(?:\.\d*)?)\s*-\s*(\d+(?:\.\d*)?)\s*", argument)
        if not match or not all(0 <= float(h) <= 360 for h in match.groups()):
            raise UsageError(f"--detect {given}: give the hue range as color:H1-H2, degrees in 0-360 "
                             f"(color:100-140 for green, 340-20 for red); allowed: {KINDS}")
        low, high = (float(h) for h in match.groups())
        return DetectorSpec("color", hue_deg=(low, high))
    if name == "face" and not argument:
        return DetectorSpec("face")
    other = f", or {or_else}" if or_else else ""    # pantilt web has no --detector: say it only where it exists
    raise UsageError(f"--detect {given}: unknown detector; allowed: {KINDS}{other}")


def make_detector(kind: str | DetectorSpec, *, dictionary: str = DEFAULT_DICTIONARY) -> Detector:
    """The detector for KIND (a string or a parsed DetectorSpec); `dictionary`: the ArUco dictionary's name."""
    spec = parse_kind(kind) if isinstance(kind, str) else kind
    if spec.kind == "aruco":
        _check_marker_id(spec.marker_id, dictionary)
        return ArucoDetector(spec.marker_id, dictionary)
    if spec.kind == "color":
        assert spec.hue_deg is not None
        return ColorDetector(*spec.hue_deg)
    return FaceDetector()


def aruco_dictionary(name: str):
    """OpenCV's predefined ArUco dictionary `name` (DICT_4X4_50, ...); UsageError listing them if unknown."""
    known = sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_") and isinstance(getattr(cv2.aruco, n), int))
    if name not in known:
        raise UsageError(f"ArUco dictionary {brief_repr(name)} is unknown; allowed: {', '.join(known)}")
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))


def _check_marker_id(marker_id: int | None, dictionary: str) -> None:
    """UsageError for an ID beyond the dictionary: such a marker does not exist, so it would never be found."""
    count = aruco_dictionary(dictionary).bytesList.shape[0]
    if marker_id is not None and marker_id >= count:
        raise UsageError(f"--detect 'aruco:{marker_id}': {dictionary} has marker IDs 0..{count - 1} only")


class ArucoDetector:
    """ArUco markers of one dictionary; `marker_id` None: any, the one nearest the previous detection."""

    def __init__(self, marker_id: int | None = None, dictionary: str = DEFAULT_DICTIONARY):
        parameters = cv2.aruco.DetectorParameters()
        # the default 0.125 drops a marker whose white margin's outline is also a candidate (a printed
        # marker on a textured scene: 2 % of placements in tests/test_camera_detect.py); 0.05 keeps it
        parameters.minMarkerDistanceRate = MIN_MARKER_DISTANCE_RATE
        # sub-pixel corners: a marker at a fractional place is found to 0.12 px, not 0.4 px (same cost)
        parameters.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        self._detector = cv2.aruco.ArucoDetector(aruco_dictionary(dictionary), parameters)
        self.marker_id = marker_id
        self.label = "aruco" if marker_id is None else f"aruco {marker_id}"
        self._previous: tuple[float, float] | None = None

    def detect(self, image: np.ndarray) -> Detection | None:
        corners, ids, _ = self._detector.detectMarkers(_gray(image))
        if ids is None or len(ids) == 0:
            return None
        found = [(int(i), c.reshape(4, 2).astype(float)) for i, c in zip(ids.ravel(), corners)
                 if self.marker_id is None or int(i) == self.marker_id]
        if not found:
            return None
        marker_id, quad = min(found, key=self._rank)
        u_px, v_px = quad.mean(axis=0)
        self._previous = (float(u_px), float(v_px))
        side_px = float(np.mean(np.linalg.norm(quad - np.roll(quad, 1, axis=0), axis=1)))
        return Detection(float(u_px), float(v_px), side_px, 1.0, f"aruco {marker_id}",
                         tuple((float(u), float(v)) for u, v in quad))

    def _rank(self, found: tuple[int, np.ndarray]) -> float:
        quad = found[1]
        if self._previous is None:
            return -cv2.contourArea(quad.astype(np.float32))     # the largest first
        return float(np.hypot(*(quad.mean(axis=0) - self._previous)))


class ColorDetector:
    """The largest blob whose hue lies in low_deg..high_deg (wrapping past 360) above the S/V floors."""

    def __init__(self, low_deg: float, high_deg: float, *, area_floor_px: float = AREA_FLOOR_PX):
        self.low_deg, self.high_deg, self.area_floor_px = low_deg, high_deg, area_floor_px
        self.label = f"color {low_deg:g}-{high_deg:g}"

    def mask(self, image: np.ndarray) -> np.ndarray:
        """The pixels of the hue range (255) and the rest (0)."""
        hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)     # 8-bit hue is degrees / 2 (0..179)
        low, high = round(self.low_deg / 2) % 180, round(self.high_deg / 2) % 180
        if self.high_deg - self.low_deg >= 359:
            low, high = 0, 179
        ranges = [(low, high)] if low <= high else [(low, 179), (0, high)]
        masks = [cv2.inRange(hsv, (lo, SATURATION_FLOOR, VALUE_FLOOR), (hi, 255, 255)) for lo, hi in ranges]
        return masks[0] if len(masks) == 1 else cv2.bitwise_or(masks[0], masks[1])

    def detect(self, image: np.ndarray) -> Detection | None:
        contours, _ = cv2.findContours(self.mask(image), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        if not contours:
            return None
        largest = max(contours, key=cv2.contourArea)
        moments = cv2.moments(largest)
        area_px = moments["m00"]
        if area_px < self.area_floor_px:
            return None
        (_, _), radius_px = cv2.minEnclosingCircle(largest)
        fill = area_px / (math.pi * radius_px ** 2) if radius_px > 0 else 0.0     # 1: a disc
        outline = tuple((float(p[0][0]), float(p[0][1])) for p in largest[:: max(1, len(largest) // 32)])
        return Detection(moments["m10"] / area_px, moments["m01"] / area_px, 2.0 * math.sqrt(area_px / math.pi),
                         min(1.0, fill), self.label, outline)


class FaceDetector:
    """The largest frontal face by OpenCV's Haar cascade (its shipped `haarcascade_frontalface_default.xml`)."""

    label = "face"

    def __init__(self, cascade_path: str | None = None):
        path = cascade_path or _shipped_cascade()
        classifier = getattr(cv2, "CascadeClassifier", None)
        if classifier is None:
            raise UsageError(f"--detect face: OpenCV {cv2.__version__} has no Haar cascade detector (OpenCV 5 "
                             "moved it to opencv-contrib); install opencv-python-headless<5, or use --detector CMD")
        self._cascade = classifier(path)
        if self._cascade.empty():
            raise UsageError(f"--detect face: the Haar cascade {path} cannot be loaded")

    def detect(self, image: np.ndarray) -> Detection | None:
        faces = self._cascade.detectMultiScale(cv2.equalizeHist(_gray(image)), scaleFactor=1.1, minNeighbors=5)
        if len(faces) == 0:
            return None
        x, y, w, h = max((tuple(int(n) for n in f) for f in faces), key=lambda f: f[2] * f[3])
        outline = ((x, y), (x + w, y), (x + w, y + h), (x, y + h))
        return Detection(x + w / 2.0, y + h / 2.0, float(w), 1.0, "face",
                         tuple((float(u), float(v)) for u, v in outline))


def _shipped_cascade() -> str:
    folder = getattr(getattr(cv2, "data", None), "haarcascades", "")
    return folder + FACE_CASCADE


def _gray(image: np.ndarray) -> np.ndarray:
    return image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
