"""The web console's live picture and click-to-center over HTTP and its WebSocket (no page): a
simulated camera on the console's own emulator, its ground truth (`/truth`) the reference. Real time
is the point (a camera, a stream, a server): every wait is on a condition with a generous deadline."""
from __future__ import annotations

import json
import math
import re
import struct

import httpx
import pytest
from cli_run import run_in_process
from web_camera_support import CAMERA, camera_head, home_and_rest, served_with_camera, truth_at_rest
from web_support import at_rest, served, wait_for
from websockets.sync.client import connect

from pantilt.controller.web.camera_api import IN_FLIGHT
from pantilt.controller.web.camera_feed import KEPT_FRAMES

pytestmark = [pytest.mark.slow, pytest.mark.module_owned_resources]
pytest.importorskip("cv2")


@pytest.fixture(scope="module")
def web():
    with served_with_camera() as (s, camera_url):
        yield s, camera_url


def camera_socket(s):
    return connect(s.url.replace("http://", "ws://") + "api/camera/live", origin=s.url.rstrip("/"))


def next_frame(ws, timeout_s: float = 30.0) -> tuple[dict, bytes]:
    """The next frame's header and JPEG (status messages skipped)."""
    while True:
        message = ws.recv(timeout=timeout_s)
        if isinstance(message, bytes):
            length = struct.unpack(">I", message[:4])[0]
            return json.loads(message[4:4 + length]), message[4 + length:]


def newest_frame_number(s) -> int:
    with camera_socket(s) as ws:
        header, _ = next_frame(ws)
        return header["number"]


def test_frames_come_as_jpegs_with_the_detection_where_the_truth_has_the_marker(web):
    import cv2
    import numpy as np

    s, camera_url = web
    home_and_rest(s)
    expected = truth_at_rest(s, camera_url)["target"]["pixel"]
    with camera_socket(s) as ws:
        for _ in range(3):       # a few frames, each acknowledged as the page does
            header, jpeg = next_frame(ws)
            ws.send(json.dumps({"ack": header["number"]}))
    image = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert image.shape == (480, 640, 3) and (header["width"], header["height"]) == (640, 480)
    found = header["detection"]
    assert found["label"] == "aruco 7"
    assert math.dist(found["pixel"], expected) < 1.0, (found, expected)


def test_a_click_on_the_marker_centres_it(web):
    s, camera_url = web
    home_and_rest(s)
    seen = truth_at_rest(s, camera_url)["target"]
    reply = httpx.post(s.url + "api/camera/click", json={"pixel": seen["pixel"], "frame": newest_frame_number(s)})
    assert reply.status_code == 200, reply.text
    # the pose aimed at is the marker's direction (the scene's: 8 deg left, 4 deg up)
    assert abs(reply.json()["pan"] - seen["pan_deg"]) < 0.05 and abs(reply.json()["tilt"] - seen["tilt_deg"]) < 0.05
    wait_for(lambda: abs(s.servo_deg(1) - seen["pan_deg"]) < 0.2, 30, "the head to turn to the marker")
    wait_for(lambda: at_rest(s), 30, "the head to rest")
    centred = truth_at_rest(s, camera_url)["target"]["pixel"]
    # within an encoder tick (0.088 deg, 0.85 px at 640 px over 60 deg) of the principal point, each axis
    assert math.dist(centred, (CAMERA.cx_px, CAMERA.cy_px)) < 2.0, centred


def test_a_click_on_a_picture_of_the_moving_head_is_aimed_with_the_pose_it_was_taken_from(web):
    s, _ = web
    home_and_rest(s)
    assert httpx.post(s.url + "api/command", json={"jog": {"pan": 2}, "timeout": 30}).status_code == 200
    wait_for(lambda: s.servo_deg(1) > 0.3, 30, "the head panning (past its acceleration)")
    with camera_socket(s) as ws:
        header = wait_for(lambda: (h := next_frame(ws)[0])["detection"] and h, 30, "a picture with the marker")
    shown_at_deg = s.servo_deg(1)
    wait_for(lambda: s.servo_deg(1) > shown_at_deg + 2.0, 30, "the head to turn 2 deg past that picture")
    reply = httpx.post(s.url + "api/camera/click", json={"pixel": header["detection"]["pixel"],
                                                         "frame": header["number"]})
    assert reply.status_code == 200, reply.text
    httpx.post(s.url + "api/stop")
    # the marker's direction (the scene's 8 deg, 4 deg), not 2 deg or more beyond it as the pose at the
    # click's arrival would have it; slowly (2 deg/s), so that a picture grabbed up to 250 ms late (its
    # rendering and reading on a loaded machine: the grab time stands for capture + latency) still
    # lands within 0.5 deg
    aimed = reply.json()
    assert abs(aimed["pan"] - 8.0) < 0.5 and abs(aimed["tilt"] - 4.0) < 0.3, aimed
    assert aimed["from"]["pan"] < shown_at_deg + 0.5, aimed
    wait_for(lambda: at_rest(s), 30, "the head to rest")


def test_a_click_on_an_older_frame_is_aimed_with_its_pose_after_the_head_moved_and_its_session_closed(web):
    s, camera_url = web
    home_and_rest(s)
    at_home = truth_at_rest(s, camera_url)["target"]["pixel"]

    def picture_taken_at_home(ws):   # not one still on its way from before (a loaded machine's reader lags)
        header, _ = next_frame(ws)
        ws.send(json.dumps({"ack": header["number"]}))
        return header["detection"] and math.dist(header["detection"]["pixel"], at_home) < 1.0 and header

    with camera_socket(s) as ws:
        header = wait_for(lambda: picture_taken_at_home(ws), 30, "a picture taken at home")
    httpx.post(s.url + "api/move_to", json={"pan": -10, "tilt": -5, "speed": 90})
    wait_for(lambda: abs(s.servo_deg(1) + 10) < 0.1 and abs(s.servo_deg(2) + 5) < 0.1, 30, "the move")
    wait_for(lambda: s.console.snapshot()["mode"] == "idle", 30, "the live session to close at rest")
    reply = httpx.post(s.url + "api/camera/click", json={"pixel": header["detection"]["pixel"],
                                                         "frame": header["number"]})
    assert reply.status_code == 200, reply.text
    aimed = reply.json()     # from home, where that picture was taken: at the marker (8 deg, 4 deg)
    assert abs(aimed["pan"] - 8.0) < 0.3 and abs(aimed["tilt"] - 4.0) < 0.3, aimed
    wait_for(lambda: abs(s.servo_deg(1) - 8.0) < 0.3, 30, "the head at the marker")


@pytest.mark.parametrize(("body", "status", "words"), [
    ({"pixel": [700, 10], "frame": "NEWEST"}, 400, "pixel[0] 700: outside the picture's 0..640 px"),
    ({"pixel": [10, -3], "frame": "NEWEST"}, 400, "pixel[1] -3: outside the picture's 0..480 px"),
    ({"pixel": [10, 10], "frame": 10 ** 6}, 400, "frame 1000000: not one of the frames shown lately"),
    ({"pixel": [10, 10]}, 400, "frame: expected the number of the frame clicked"),
    ({"pixel": [10], "frame": 1}, 400, "pixel: expected [u, v]"),
    ({"pixel": [10, "x"], "frame": 1}, 400, "pixel[1]: expected a number"),
    ({"pixel": [10, 10], "frame": 1, "pan": 3}, 400, "unknown key 'pan'"),
])
def test_a_bad_click_is_refused_naming_the_field_and_nothing_moves(web, body, status, words):
    s, _ = web
    home_and_rest(s)
    if body.get("frame") == "NEWEST":
        body = dict(body, frame=newest_frame_number(s))
    reply = httpx.post(s.url + "api/camera/click", json=body)
    assert reply.status_code == status and words in reply.json()["error"], reply.text
    assert at_rest(s) and abs(s.servo_deg(1)) < 0.1 and abs(s.servo_deg(2)) < 0.1


def test_a_click_names_a_frame_of_the_last_few_seconds(web):
    s, _ = web
    old = newest_frame_number(s)
    wait_for(lambda: newest_frame_number(s) > old + KEPT_FRAMES, 120, f"{KEPT_FRAMES} more frames")
    reply = httpx.post(s.url + "api/camera/click", json={"pixel": [320, 240], "frame": old})
    assert reply.status_code == 400 and f"frame {old}: not one of the frames shown lately" in reply.json()["error"]


def test_a_click_while_a_move_runs_is_refused_and_stop_still_wins(web):
    s, _ = web
    home_and_rest(s)
    number = newest_frame_number(s)
    assert httpx.post(s.url + "api/move_to", json={"pan": 60, "tilt": 0, "speed": 5}).status_code == 202
    reply = httpx.post(s.url + "api/camera/click", json={"pixel": [100, 100], "frame": number})
    assert reply.status_code == 409 and "press STOP" in reply.json()["error"]
    assert httpx.post(s.url + "api/stop").json()["stopped"] == "move"
    wait_for(lambda: s.console.snapshot()["job"] is None, 30, "the move to end on STOP")
    wait_for(lambda: at_rest(s), 30, "the head to rest")
    assert s.servo_deg(1) < 30.0          # stopped on the way: neither at the move's end nor the click's


def test_a_viewer_that_does_not_acknowledge_gets_no_more_than_the_window(web):
    s, _ = web
    feed = s.camera
    with camera_socket(s) as ws:
        first = [next_frame(ws)[0]["number"] for _ in range(IN_FLIGHT)]
        prepared = feed.prepared
        wait_for(lambda: feed.prepared >= prepared + 10, 60, "ten more frames prepared")
        with pytest.raises(TimeoutError):
            next_frame(ws, timeout_s=0.5)          # nothing more sent: none was acknowledged
        ws.send(json.dumps({"ack": first[-1]}))
        later, _ = next_frame(ws)
    assert later["number"] >= prepared + 10          # the newest, not the next in line


def test_without_a_camera_the_page_has_none_and_a_click_is_404():
    with served() as s:
        assert httpx.get(s.url + "api/camera").json() == {"enabled": False}
        reply = httpx.post(s.url + "api/camera/click", json={"pixel": [1, 1], "frame": 1})
        assert reply.status_code == 404 and "--camera SOURCE" in reply.json()["error"]


def test_a_click_on_a_picture_the_camera_model_does_not_describe_is_refused():
    from pantilt.controller.settings.camera_config import CameraConfig
    from pantilt.controller.simcam.camera_model import CameraModel

    head = camera_head(CameraConfig.from_hfov(320, 240, 60.0))
    with served_with_camera(head=head, model=CameraModel(640, 480, 60.0)) as (s, _):
        reply = httpx.post(s.url + "api/camera/click", json={"pixel": [1, 1], "frame": newest_frame_number(s)})
        assert reply.status_code == 400, reply.text
        assert "pictures are 640x480 px but the camera: section says 320x240" in reply.json()["error"]
        assert at_rest(s)


def test_the_pictures_size_is_answered_before_any_page_watches():
    from pantilt.controller.settings.camera_config import CameraConfig
    from pantilt.controller.simcam.camera_model import CameraModel

    # the camera: section says 320x240, the camera sends 640x480: the pictures' size is the answer
    head = camera_head(CameraConfig.from_hfov(320, 240, 60.0))
    with served_with_camera(head=head, model=CameraModel(640, 480, 60.0)) as (s, _):
        first = httpx.get(s.url + "api/camera").json()
        assert first["width"] in (320, 640) and first["height"] in (240, 480), first    # known from the start
        wait_for(lambda: (lambda i: (i["width"], i["height"]) == (640, 480))(httpx.get(s.url + "api/camera").json()),
                 30, "the pictures' own size")
        assert s.camera.newest() is None and s.camera.prepared == 0      # no page watched: nothing was prepared


def test_without_a_picture_the_size_is_the_camera_models():
    from camera_scenes import MjpegServer, moving_disc_frame

    from pantilt.controller.settings.camera_config import CameraConfig
    from pantilt.controller.web.camera_feed import CameraFeed

    with MjpegServer(moving_disc_frame) as camera:
        feed = CameraFeed(camera.url, camera=CameraConfig.from_hfov(200, 100, 60.0))   # its pictures: 320x240
        feed.close()       # no source and nothing prepared (as while a dead camera is opened again)
    assert feed.size_px() == (200, 100)
    with MjpegServer(moving_disc_frame) as camera:
        unmodelled = CameraFeed(camera.url)
        unmodelled.close()
    assert unmodelled.size_px() is None


def test_the_picture_socket_answers_anything_but_an_ack_with_an_error_and_goes_on(web):
    s, _ = web
    with camera_socket(s) as ws:
        header, _ = next_frame(ws)
        for bad, words in (("hello", "not JSON"), ('{"ack": "1"}', "takes {\"ack\": N} only"),
                           (b"\x00", "a binary message")):
            ws.send(bad)
            while isinstance(message := ws.recv(timeout=30), bytes) or json.loads(message)["type"] != "error":
                pass
            assert words in json.loads(message)["error"], message
        ws.send(json.dumps({"ack": header["number"]}))
        assert next_frame(ws)[0]["number"] > header["number"]


def test_a_click_needs_the_camera_section():
    with served_with_camera(head=camera_head(None)) as (s, _):
        reply = httpx.post(s.url + "api/camera/click", json={"pixel": [1, 1], "frame": newest_frame_number(s)})
        assert reply.status_code == 400 and "add a camera: section" in reply.json()["error"]
        assert at_rest(s)


@pytest.mark.parametrize(("args", "words"), [
    (("--camera", "/no/such/video.mp4"), "camera /no/such/video.mp4: no such file"),
    (("--camera", "ftp://x/y"), "unknown scheme ftp://"),
    (("--camera", "0", "--detect", "colour:1-2"), "--detect 'colour:1-2': unknown detector"),
    (("--detect", "aruco"), "--detect needs --camera SOURCE"),
])
def test_a_bad_camera_or_detector_is_one_line_and_exit_2(args, words):
    result = run_in_process("web", "--sim", "--listen", "127.0.0.1:0", *args)
    assert result.returncode == 2, result
    assert words in result.stderr and len(result.stderr.strip().splitlines()) == 1, result.stderr


def test_a_bad_detector_offers_no_flag_pantilt_web_does_not_take():
    refused = run_in_process("web", "--sim", "--listen", "127.0.0.1:0", "--camera", "0", "--detect", "colour:1-2")
    assert refused.returncode == 2 and "unknown detector" in refused.stderr, refused
    flags = re.findall(r"--[a-z][a-z-]*", refused.stderr.split("unknown detector", 1)[1])
    for flag in flags:       # each flag the message offers, given to pantilt web, is not an unknown argument
        offered = run_in_process("web", "--sim", "--listen", "127.0.0.1:0", flag, "x", "--camera", "0")
        assert "unrecognized arguments" not in offered.stderr, (flag, offered.stderr)


def test_a_camera_that_stops_delivering_is_said_and_opened_again_and_the_head_is_left_alone():
    import contextlib

    from camera_scenes import MjpegServer, moving_disc_frame

    from pantilt.controller.web.camera_feed import CameraFeed

    @contextlib.contextmanager
    def stalling_camera(sim):      # 5 frames a connection, then silence (a hung camera)
        with MjpegServer(moving_disc_frame, stall_after=5) as camera, \
                CameraFeed(camera.url, dead_after_s=0.5) as feed:
            yield feed

    with served(camera=stalling_camera) as s, camera_socket(s) as ws:
        statuses = []

        def status_said(wanted) -> bool:
            message = ws.recv(timeout=30)
            if isinstance(message, str):
                statuses.append(json.loads(message)["status"])
            return bool(statuses) and wanted(statuses[-1])

        wait_for(lambda: status_said(lambda t: t is not None and "no frame for 0.5 s" in t), 60, "the dead camera said")
        assert statuses[-1].startswith("camera http://127.0.0.1:")
        wait_for(lambda: status_said(lambda t: t is None), 60, "the camera back after it was opened again")
        assert s.console.snapshot()["mode"] == "idle" and at_rest(s)
