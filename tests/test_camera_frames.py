"""Frame sources on real OpenCV: a video file written here and read back, an http:// MJPEG stream from a
tiny server (multipart/x-mixed-replace, as IP cameras serve it) read with the FFmpeg backend, a stream
that stops delivering (the dead-camera error), bad sources (one line each), and the recorder."""
import socket

import cv2
import numpy as np
import pytest
from camera_scenes import MjpegServer, disc_at, moving_disc_frame, paste_marker, textured

from pantilt.controller.camera.detect import make_detector
from pantilt.controller.camera.frames import FrameSource, parse_source
from pantilt.controller.camera.overlay import VideoRecorder, draw_overlay
from pantilt.controller.errors import CameraError, UsageError

pytestmark = pytest.mark.slow     # real capture: threads, files, sockets, a second or more each

DEADLINE_S = 60.0                 # generous: a frame or an error comes long before on any machine


def write_video(path, count: int, fps: float = 30.0) -> None:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (320, 240))
    assert writer.isOpened()
    for index in range(count):
        writer.write(moving_disc_frame(index))
    writer.release()


def frames_until_the_end(source: FrameSource) -> tuple[list, CameraError]:
    seen, frame = [], None
    while True:
        try:
            frame = source.next_frame(frame, timeout_s=DEADLINE_S)
        except CameraError as ended:
            return seen, ended
        seen.append(frame)


def test_a_video_file_is_read_back_frame_by_frame_with_the_disc_where_it_was_drawn(tmp_path):
    path = tmp_path / "disc.mp4"
    write_video(path, 40)
    detector = make_detector("color:100-140")
    with FrameSource(str(path)) as source:
        assert (source.width_px, source.height_px) == (320, 240)
        seen, ended = frames_until_the_end(source)
        fps = source.fps
    assert seen and "the video ended after 40 frames" in str(ended) and str(path) in str(ended)
    indices = [f.index for f in seen]
    assert indices == sorted(set(indices)) and indices[-1] == 39
    assert all(b.capture_s > a.capture_s for a, b in zip(seen, seen[1:]))
    for frame in seen:                      # each frame is the file's frame of that number
        found = detector.detect(frame.image)
        u, v = disc_at(frame.index)
        assert abs(found.u_px - u) < 1.0 and abs(found.v_px - v) < 1.0, frame.index
    assert 0 < fps <= 40                    # delivered at the file's 30 fps, never faster


def test_only_the_newest_frame_is_kept_for_a_slow_consumer(tmp_path):
    path = tmp_path / "disc.mp4"
    write_video(path, 200, fps=100)
    with FrameSource(str(path)) as source:
        first = source.next_frame(timeout_s=DEADLINE_S)
        while (latest := source.latest()).index < first.index + 10:   # the consumer takes nothing meanwhile
            source.next_frame(latest, timeout_s=DEADLINE_S)
        newest = source.next_frame(first, timeout_s=DEADLINE_S)
    assert newest.index >= first.index + 10    # not first + 1: older frames were dropped, not queued


def test_an_mjpeg_stream_is_read_through_ffmpeg_with_the_marker_where_it_was_drawn():
    image = textured(seed=1)
    true_u, true_v = paste_marker(image, 7, 120, 70)
    with MjpegServer(lambda i: image) as server, FrameSource(server.url, dead_after_s=10.0) as source:
        frames, frame = [], None
        while len(frames) < 5:
            frame = source.next_frame(frame, timeout_s=DEADLINE_S)
            frames.append(frame)
        assert source.fps > 0
    found = make_detector("aruco:7").detect(frames[-1].image)
    assert abs(found.u_px - true_u) < 1.0 and abs(found.v_px - true_v) < 1.0
    assert [f.index for f in frames] == sorted(set(f.index for f in frames))


def test_a_moving_target_on_the_stream_is_seen_in_order_on_its_path():
    detector = make_detector("color:100-140")
    with MjpegServer(moving_disc_frame, period_s=0.04) as server, FrameSource(server.url, dead_after_s=10.0) as source:
        frames, frame = [], None
        while len(frames) < 8:
            frame = source.next_frame(frame, timeout_s=DEADLINE_S)
            frames.append(frame)
    path_u = [disc_at(i)[0] for i in range(60)]           # the disc moves 4 px a part along v = 120
    seen_u = []
    for frame in frames:
        found = detector.detect(frame.image)
        nearest = min(path_u, key=lambda u: abs(u - found.u_px))
        assert abs(found.u_px - nearest) < 1.0 and abs(found.v_px - 120) < 1.0    # a part as it was drawn
        seen_u.append(found.u_px)
    assert all(b > a for a, b in zip(seen_u, seen_u[1:]))  # each newer than the last: in order, none twice


@pytest.mark.parametrize("hang_up", [False, True], ids=["stalls", "hangs-up"])
def test_a_stream_that_stops_delivering_is_a_dead_camera_naming_the_source(hang_up):
    with MjpegServer(moving_disc_frame, stall_after=8, hang_up=hang_up) as server, \
            FrameSource(server.url, dead_after_s=1.0) as source:
        frame = None
        with pytest.raises(CameraError) as dead:
            for _ in range(1000):                 # bounded: the error comes after at most 8 frames
                frame = source.next_frame(frame, timeout_s=DEADLINE_S)   # TimeoutError: no dead-man
        assert frame is not None and frame.index <= 7
    message = str(dead.value)
    assert message.startswith(f"camera {server.url}: ") and "\n" not in message
    assert "no frame for 1 s" in message or "stopped delivering after" in message


def closed_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_bad_sources_are_one_line_naming_the_source(tmp_path):
    not_video = tmp_path / "notes.txt"
    not_video.write_text("not a video\n")
    url = f"http://127.0.0.1:{closed_port()}/stream.mjpg"
    cases = {
        "": "camera source is empty; give a device index",
        "ftp://host/x": "unknown scheme ftp://",
        "/dev/video97": "camera /dev/video97: no such device",
        str(tmp_path / "missing.mp4"): "no such file",
        str(tmp_path): "not a video file",
        str(not_video): "cannot be opened (not a video OpenCV can read)",
        url: f"camera {url}: cannot be opened (not reachable or not a video stream)",
        "97": "camera 97: cannot be opened (no such camera, or it is busy)",
    }
    for source, says in cases.items():
        with pytest.raises(UsageError) as refused:
            FrameSource(source, open_timeout_s=5.0)
        assert says in str(refused.value) and "\n" not in str(refused.value), source


def test_sources_are_told_apart():
    assert (parse_source("0").kind, parse_source("0").target) == ("device", 0)
    assert parse_source("rtsp://cam.local/live").kind == "stream"
    assert parse_source("HTTP://cam.local/x.mjpg").kind == "stream"


def test_a_recording_holds_the_overlaid_frames(tmp_path):
    path = tmp_path / "run.mp4"
    detector = make_detector("color:100-140")
    with VideoRecorder(path, (320, 240), 30.0) as recorder:
        for index in range(12):
            image = moving_disc_frame(index)
            recorder.write(draw_overlay(image, detector.detect(image)))
    capture = cv2.VideoCapture(str(path))
    read_back = []
    while (got := capture.read())[0]:
        read_back.append(got[1])
    capture.release()
    assert len(read_back) == 12 and read_back[0].shape == (240, 320, 3)
    crosshair = read_back[5][110:130, 150:170].astype(int)        # white lines drawn on the texture
    assert (crosshair.min(axis=2) > 200).sum() >= 10
    untouched = moving_disc_frame(5)[110:130, 150:170].astype(int)
    assert (untouched.min(axis=2) > 200).sum() < 10


def test_a_recording_path_that_cannot_be_written_is_one_line(tmp_path):
    (tmp_path / "taken.mp4").mkdir()
    cases = {
        tmp_path / "missing" / "run.mp4": "the directory",
        tmp_path / "taken.mp4": "is a directory",
        tmp_path / "run.txt": "give a file name ending in .mp4 or .avi",
        "/proc/pantilt-run.mp4": "OpenCV cannot write a video there",     # a directory even root cannot write in
    }
    for path, says in cases.items():
        with pytest.raises(UsageError) as refused:
            VideoRecorder(path, (320, 240), 30.0)
        assert str(refused.value).startswith(f"--record {path}: ") and says in str(refused.value), path
        assert "\n" not in str(refused.value)
    assert not (tmp_path / "run.txt").exists() and not (tmp_path / "missing").exists()


def test_a_recorder_takes_gray_and_resized_frames_and_closes_twice(tmp_path):
    recorder = VideoRecorder(tmp_path / "run.avi", (160, 120), 10.0)
    recorder.write(np.zeros((240, 320), np.uint8))
    recorder.close()
    recorder.close()
    assert recorder.frames == 1 and (tmp_path / "run.avi").stat().st_size > 0
