"""The simulated camera served over HTTP on the emulated head, read by OpenCV's FFmpeg capture as a
real IP camera is: frames at the set rate, the marker where the truth says, a move seen as the
projection says, latency, the server's refusals and its clean shutdown.

Real time is the point here (a camera and a stream): every wait is on a condition with a generous
deadline, and no assertion is about how long something took, only about what each frame shows and
the time stamps the server gave it (a frame is never served before capture + latency)."""
import contextlib
import http.client
import json
import os
import threading
import time
import urllib.error
import urllib.request

import cv2
import numpy as np
import pytest
from conftest import head_on
from scipy.spatial.transform import Rotation
from simcam_helpers import centre_of, detect_markers

from pantilt.controller import Head
from pantilt.controller.cli.sim_camera import CAMERA_NICE
from pantilt.controller.runtime.sim_factory import head_servo_specs
from pantilt.controller.settings.model import DEFAULT_HEAD
from pantilt.controller.simcam.camera_model import CameraModel
from pantilt.controller.simcam.on_bus import camera_on_bus
from pantilt.controller.simcam.scene import Scene, Target, Waypoint
from pantilt.controller.simcam.server import BOUNDARY, MAX_STREAMS, CameraServer
from pantilt.drivers.units import JointUnits
from pantilt.sim.bus import SimBus

pytestmark = pytest.mark.slow            # real-time streams and an HTTP server

DEADLINE_S = 30.0
SCENE = Scene(Target(dictionary="DICT_4X4_50", marker_id=7, size_m=0.3), (Waypoint(0.0, 5.0, 2.0, 3.0),))


def wait_for(condition, what: str, deadline_s: float = DEADLINE_S):
    """condition()'s first truthy value, polled until `deadline_s` passes (then the test fails)."""
    end = time.monotonic() + deadline_s
    while time.monotonic() < end:
        value = condition()
        if value:
            return value
        time.sleep(0.02)
    pytest.fail(f"no {what} within {deadline_s:g} s")


@contextlib.contextmanager
def camera_on_emulator(*, fps=30.0, latency_s=0.0, scene=SCENE, model=CameraModel(), nice=None):
    """(SimBus, CameraServer) serving the default head's servos and a camera on it."""
    with SimBus(head_servo_specs(DEFAULT_HEAD)) as sim:
        with camera_on_bus(sim, DEFAULT_HEAD, model=model, scene=scene, fps=fps, latency_s=latency_s,
                           nice=nice) as server:
            yield sim, server


def get_json(server: CameraServer, path: str):
    host, port = server.address
    try:
        with urllib.request.urlopen(f"http://{host}:{port}{path}", timeout=10) as reply:
            return reply.status, json.loads(reply.read())
    except urllib.error.HTTPError as err:
        with err:
            return err.code, json.loads(err.read())


def detect(image, marker_id=7):
    """The centre of marker `marker_id` in a BGR image (None: not found)."""
    corners = detect_markers(image).get(marker_id)
    return None if corners is None else centre_of(corners)


def reference_pixel(model: CameraModel, truth_target, pan_deg, tilt_deg):
    """cv2.projectPoints of the target's true base-frame position, the camera posed by scipy."""
    position = truth_target["distance_m"] * np.array(truth_target["direction_base"])
    optical = np.array([[0, -1, 0], [0, 0, -1], [1, 0, 0]], float) @ \
        Rotation.from_euler("ZY", [pan_deg, -tilt_deg], degrees=True).as_matrix().T
    rvec, _ = cv2.Rodrigues(optical)
    pixel, _ = cv2.projectPoints(position.reshape(1, 1, 3), rvec, np.zeros(3), model.camera_matrix(),
                                 model.dist_coeffs())
    return pixel.reshape(2)


class Capture:
    """cv2.VideoCapture on the FFmpeg backend, released at the end of the block."""

    def __init__(self, url: str):
        self.cap = cv2.VideoCapture(url, cv2.CAP_FFMPEG)

    def __enter__(self):
        assert self.cap.isOpened(), "OpenCV did not open the stream"
        return self

    def __exit__(self, *exc):
        self.cap.release()

    def read(self):
        ok, image = self.cap.read()
        assert ok, "OpenCV could not read a frame"
        return image


def test_opencv_reads_every_frame_the_camera_makes_one_per_slot_of_the_rate():
    fps = 20.0
    # the target crosses at 4 deg/s: ~2 px a frame, so each image tells which frame it is
    crossing = Scene(SCENE.target, (Waypoint(0.0, -20.0, 0.0, 3.0, pan_dps=4.0),))
    with camera_on_emulator(fps=fps, scene=crossing) as (_, server):
        with Capture(server.url) as capture:
            found = [detect(capture.read()) for _ in range(30)]
        last = get_json(server, "/truth")[1]["frame"]
        truths = [get_json(server, f"/truth?frame={k}") for k in range(max(0, last - 300), last + 1)]
        frames = server.frames
    kept = [t for status, t in truths if status == 200]
    assert all(f is not None for f in found), "a frame without the marker"
    pixels = np.array([t["target"]["pixel"] for t in kept])
    seen = []
    for u, v in found:
        nearest = int(np.argmin(np.abs(pixels[:, 0] - u)))
        assert abs(pixels[nearest, 0] - u) < 0.8 and abs(pixels[nearest, 1] - v) < 1.0
        seen.append(kept[nearest])
    indices = [t["frame"] for t in seen]
    # OpenCV got distinct frames in their order, each the next one the camera made
    assert indices == sorted(set(indices)), indices
    made = [t["frame"] for t in kept]
    assert np.median(np.diff([made.index(k) for k in indices])) == 1, (indices, made)
    # the camera made one frame per slot of the rate, but for the slots it reported skipped (a
    # machine too busy to render in time skips a slot rather than fall behind)
    assert made[-1] - made[0] + 1 - len(made) <= frames.dropped
    # each on the rate's grid and never early: frame k is captured at start + k / fps or later
    for t in seen:
        assert t["capture_s"] >= frames.start_s + t["frame"] / fps - 1e-6


def test_with_the_head_still_opencv_finds_the_marker_at_the_true_pixel():
    with camera_on_emulator() as (_, server), Capture(server.url) as capture:
        image = capture.read()
        status, truth = get_json(server, "/truth")
    assert status == 200
    assert truth["head"] == {"pan_deg": 0.0, "tilt_deg": 0.0}
    found = detect(image)
    assert found is not None, "no marker 7 in the frame"
    np.testing.assert_allclose(found, truth["target"]["pixel"], atol=1.0)
    np.testing.assert_allclose(truth["target"]["pixel"], reference_pixel(CameraModel(), truth["target"], 0.0, 0.0),
                               atol=1e-3)
    assert found[0] < CameraModel().cx and found[1] < CameraModel().cy    # 5 deg left and 2 deg up of the boresight


def test_after_a_move_the_marker_moves_as_the_projection_says():
    model = CameraModel()
    # the camera below the head's control loop in this process, as `pantilt sim` runs it (CAMERA_NICE)
    with camera_on_emulator(fps=15.0, nice=CAMERA_NICE) as (sim, server):
        with Capture(server.url) as capture:
            before = detect(capture.read())
        with Head.open(head_on(sim.port_path)) as head:
            head.move_to(pan_deg=12.0, tilt_deg=-6.0, speed_dps=90.0)
            # the servos end their profile within a tick of the goal: wait for a frame captured there
            wait_for(lambda: (lambda h: abs(h["pan_deg"] - 12.0) < 0.1 and abs(h["tilt_deg"] + 6.0) < 0.1)(
                get_json(server, "/truth")[1]["head"]), "frame at the goal")
            status = head.status()
        pan, tilt = status.joints["pan"].angle_deg, status.joints["tilt"].angle_deg
        # a frame within 0.1 deg may still be a tick before the servo's last one: wait for the rest pose
        wait_for(lambda: (lambda h: abs(h["pan_deg"] - pan) < 1e-9 and abs(h["tilt_deg"] - tilt) < 1e-9)(
            get_json(server, "/truth")[1]["head"]), "a frame at the pose read back at rest")
        # a new connection starts at the latest frame: one captured at the goal (the head holds still)
        with Capture(server.url) as capture:
            after = detect(capture.read())
            truth = get_json(server, "/truth")[1]
    assert truth["head"]["pan_deg"] == pytest.approx(pan, abs=1e-9)      # the read-back the driver sees
    assert truth["head"]["tilt_deg"] == pytest.approx(tilt, abs=1e-9)
    np.testing.assert_allclose(after, reference_pixel(model, truth["target"], pan, tilt), atol=1.0)
    # panning left 12 deg moves a target right; tilting down 6 deg moves it up
    assert after[0] - before[0] > 100 and before[1] - after[1] > 40


def read_parts(server: CameraServer, count: int):
    """(headers, jpeg, arrival monotonic s) of `count` parts of /stream.mjpg, read by hand."""
    host, port = server.address
    connection = http.client.HTTPConnection(host, port, timeout=10)
    try:
        connection.request("GET", "/stream.mjpg")
        reply = connection.getresponse()
        assert reply.status == 200
        assert reply.getheader("Content-Type") == f"multipart/x-mixed-replace; boundary={BOUNDARY}"
        parts = []
        for _ in range(count):
            assert reply.readline().strip() == f"--{BOUNDARY}".encode()
            headers = {}
            while (line := reply.readline().strip()):
                name, _, value = line.decode().partition(":")
                headers[name.strip().lower()] = value.strip()
            jpeg = reply.read(int(headers["content-length"]))
            arrival = time.monotonic()
            assert reply.read(2) == b"\r\n"
            parts.append((headers, jpeg, arrival))
        return parts
    finally:
        connection.close()


def test_a_frame_shows_the_pose_at_its_capture_and_is_served_a_latency_later():
    latency_s = 0.3
    with camera_on_emulator(latency_s=latency_s) as (sim, server):
        pan = sim.servo(1)
        units = JointUnits.of(DEFAULT_HEAD.pan)
        # the pan servo turns on its own, slowly (Profile Velocity 2 = 2.7 deg/s, for 9 s): the marker
        # (5 deg left) moves ~27 px/s across the picture and stays in it
        pan.write_register("Profile Velocity", 2)
        pan.write_register("Torque Enable", 1)
        pan.write_register("Goal Position", units.deg_to_ticks(25.0))
        parts = read_parts(server, 20)
        truths = {int(h["x-frame-index"]): get_json(server, f"/truth?frame={h['x-frame-index']}")[1]
                  for h, _, _ in parts}
    captures = sorted((t["capture_s"], t["target"]["pixel"], t["head"]["pan_deg"]) for t in truths.values())
    compared = 0
    for headers, jpeg, arrival in parts:
        truth = truths[int(headers["x-frame-index"])]
        assert float(headers["x-capture-time"]) == pytest.approx(truth["capture_s"], abs=1e-6)
        assert arrival >= truth["capture_s"] + latency_s          # never served before its latency
        found = detect(cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR))
        assert found is not None
        # what the frame shows is the truth at its capture (the pose then), to a pixel ...
        np.testing.assert_allclose(found, truth["target"]["pixel"], atol=1.0)
        # ... not the pose when it was served: a frame captured then shows the target elsewhere
        later = [(pixel, pan_deg) for capture_s, pixel, pan_deg in captures
                 if capture_s >= truth["capture_s"] + latency_s]
        if later and abs(later[0][1] - truth["head"]["pan_deg"]) > 0.5:      # the head moved meanwhile
            assert abs(found[0] - later[0][0][0]) > 4.0
            compared += 1
    assert compared > 0


def test_bad_requests_are_answered_and_the_server_keeps_serving():
    with camera_on_emulator() as (_, server):
        wait_for(lambda: get_json(server, "/truth")[0] == 200, "first frame")
        assert get_json(server, "/nothing") == (404, {"error": "no such path '/nothing'; try /stream.mjpg, "
                                                             "/frame.jpg, /truth, /truth.ndjson"})
        status, body = get_json(server, "/truth?frame=abc")
        assert status == 400 and "frame must be a frame index" in body["error"]
        status, body = get_json(server, "/truth?when=now")
        assert status == 400 and "unknown query field 'when'" in body["error"]
        status, body = get_json(server, "/truth?frame=99999999")
        assert status == 404 and "not served yet" in body["error"]
        host, port = server.address
        request = urllib.request.Request(f"http://{host}:{port}/truth", data=b"{}", method="POST")
        with pytest.raises(urllib.error.HTTPError) as refused:
            urllib.request.urlopen(request, timeout=10)
        refused.value.close()
        assert refused.value.code == 405
        with urllib.request.urlopen(f"http://{host}:{port}/frame.jpg", timeout=10) as reply:
            image = cv2.imdecode(np.frombuffer(reply.read(), np.uint8), cv2.IMREAD_COLOR)
        assert image.shape == (480, 640, 3) and detect(image) is not None


def test_streams_beyond_the_limit_are_refused_and_the_camera_keeps_serving():
    with camera_on_emulator(fps=5.0) as (_, server):
        wait_for(lambda: get_json(server, "/truth")[0] == 200, "first frame")
        host, port = server.address
        connections = [http.client.HTTPConnection(host, port, timeout=10) for _ in range(MAX_STREAMS + 1)]
        replies = []
        try:
            for connection in connections:
                connection.request("GET", "/truth.ndjson")
                replies.append(connection.getresponse())
            statuses = [reply.status for reply in replies]
            assert statuses == [200] * MAX_STREAMS + [503]
            assert json.loads(replies[-1].read()) == {"error": f"already serving {MAX_STREAMS} streams"}
            assert get_json(server, "/truth")[0] == 200
        finally:
            for reply in replies:
                reply.close()
            for connection in connections:
                connection.close()
        # the places come back once their clients leave
        wait_for(lambda: stream_status(server) == 200, "a stream place freed")


def stream_status(server: CameraServer) -> int:
    connection = http.client.HTTPConnection(*server.address, timeout=10)
    try:
        connection.request("GET", "/truth.ndjson")
        with connection.getresponse() as reply:
            return reply.status
    finally:
        connection.close()


def test_truth_stream_has_every_frame_in_order():
    with camera_on_emulator(fps=15.0) as (_, server):
        host, port = server.address
        connection = http.client.HTTPConnection(host, port, timeout=10)
        try:
            connection.request("GET", "/truth.ndjson")
            reply = connection.getresponse()
            records = [json.loads(reply.readline()) for _ in range(10)]
        finally:
            connection.close()
    indices = [r["frame"] for r in records]
    assert indices == sorted(set(indices))
    assert all(r["target"]["id"] == 7 and r["target"]["in_view"] for r in records)


def test_close_ends_open_streams_and_a_stalled_client():
    with camera_on_emulator(fps=30.0) as (_, server):
        capture = cv2.VideoCapture(server.url, cv2.CAP_FFMPEG)
        host, port = server.address
        stalled = http.client.HTTPConnection(host, port, timeout=20)   # asks for the stream, never reads it
        try:
            assert capture.isOpened() and capture.read()[0]
            stalled.request("GET", "/stream.mjpg")
            reply = stalled.getresponse()
            wait_for(lambda: server.frames.captured > 30, "a second of frames")
            server.close()        # returns with both connected; the leak check: no thread or socket left
            server.close()        # idempotent
            reply.read()          # what was sent, then the end: the server closed the stream
            assert reply.isclosed()
        finally:
            stalled.close()
            capture.release()


def test_the_camera_threads_run_at_the_nice_value_asked_for():
    """`pantilt sim --camera` runs the camera below the emulator and its clients (CAMERA_NICE)."""
    before = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
    with SimBus(head_servo_specs(DEFAULT_HEAD)) as sim, camera_on_bus(sim, DEFAULT_HEAD, fps=5.0, nice=12) as server:
        wait_for(lambda: get_json(server, "/truth")[0] == 200, "first frame")     # a request thread too
        names = ("pantilt-simcam-frames", "pantilt-simcam-http")
        threads = {t.name: t.native_id for t in threading.enumerate() if t.name in names}
        assert set(threads) == set(names)
        assert os.getpriority(os.PRIO_PROCESS, threading.get_native_id()) == before   # this thread: unchanged
        expected = max(before, 12)                 # never raised above what the process has (a niced run)
        assert {name: os.getpriority(os.PRIO_PROCESS, tid) for name, tid in threads.items()} == \
            dict.fromkeys(names, expected)
