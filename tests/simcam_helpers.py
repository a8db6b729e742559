"""OpenCV's ArUco detector as the simulated camera's tests use it: sub-pixel corners, and the
marker's centre where its diagonals cross (the projection of its centre: the mean of the corners
is off it by up to ~0.7 px on a marker 20 deg off the axis, by perspective)."""
import cv2
import numpy as np


def detect_markers(image, dictionary: str = "DICT_4X4_50") -> dict[int, np.ndarray]:
    """{marker id: its 4 corners (4, 2) in ArUco's order} found in a BGR image."""
    parameters = cv2.aruco.DetectorParameters()
    parameters.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary)), parameters)
    corners, ids, _ = detector.detectMarkers(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY))
    return {} if ids is None else {int(i): c.reshape(4, 2).astype(float) for i, c in zip(ids.ravel(), corners)}


def centre_of(corners: np.ndarray) -> np.ndarray:
    """Where the diagonals corner 0 - corner 2 and corner 1 - corner 3 cross."""
    p0, p1, p2, p3 = corners
    along = np.linalg.solve(np.column_stack([p2 - p0, p1 - p3]), p1 - p0)[0]
    return p0 + along * (p2 - p0)
