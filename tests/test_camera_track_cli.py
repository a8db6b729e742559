"""`pantilt track --camera SOURCE --detect KIND` (and `--detector CMD`) through the command line: the
refusals (one line, exit 2, before the head moves), video files with a drawn face and a drawn disc
(where each frame has its target is known from the drawing), the detection columns of the trace,
the recording, a camera that stops (the dead-man: exit 1), a detector program, and the simulated
camera of `pantilt sim --camera` read over HTTP by OpenCV.

The tracking itself (acquisition, a crossing target, loss, latency) is test_camera_track.py's, on
virtual time; these run on the clock (the embedded emulator on a pty, real capture), so they wait
on conditions with generous deadlines and assert nothing about timing.
"""
from __future__ import annotations

import csv
import json
import math
import re
import signal
import subprocess
import sys
import textwrap
import time
import urllib.error
import urllib.request

import cv2
import pytest
from camera_scenes import MjpegServer, disc_at, drawn_face, moving_disc_frame, paste_marker, textured
from cli_run import run_in_process
from packaged_config import SLACK, write_packaged_config

from pantilt.controller.camera import model
from pantilt.controller.geometry import kinematics as kin
from pantilt.controller.settings.camera_config import CameraConfig

PATIENT_S = 60.0


def head_file(tmp_path, width_px=320, height_px=240, latency_s=0.0, name="head.yaml"):
    """The packaged configuration with a camera: section, and the slack of a loaded machine (these run
    on the wall clock: an expired Bus Watchdog is a fault of its own, tested elsewhere, and would
    end a run before the camera's own ending is seen)."""
    path = tmp_path / name
    write_packaged_config(path, SLACK)
    path.write_text(path.read_text(encoding="utf-8") + textwrap.dedent(f"""
        camera:
          width_px: {width_px}
          height_px: {height_px}
          hfov_deg: 60
          latency_s: {latency_s}
        """))
    return path


def video_file(tmp_path, frames, name="clip.avi", fps=30.0):
    path = tmp_path / name
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"MJPG"), fps, (320, 240))
    assert writer.isOpened()
    for image in frames:
        writer.write(image)
    writer.release()
    return path


def one_error_line(result, words):
    assert result.returncode == 2, (result.returncode, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pantilt track: error: ") and words in lines[0], result.stderr
    assert result.stdout == ""


@pytest.fixture
def clip(tmp_path):
    return video_file(tmp_path, [moving_disc_frame(i) for i in range(3)])


@pytest.mark.parametrize("args, words", [
    (["--camera", "/nonexistent/cam.mp4", "--detect", "aruco"], "camera /nonexistent/cam.mp4: no such file"),
    (["--camera", "ftp://host/x", "--detect", "aruco"], "unknown scheme ftp://"),
    (["--camera", "CLIP", "--detect", "colour:10-20"], "'colour:10-20': unknown detector; allowed: aruco[:ID]"),
    (["--camera", "CLIP", "--detect", "aruco:x"], "the marker ID must be a whole number"),
    (["--camera", "CLIP", "--detect", "aruco:50"], "'aruco:50': DICT_4X4_50 has marker IDs 0..49 only"),
    (["--detect", "aruco"], "--detect aruco looks at pictures: give --camera SOURCE too"),
    (["--camera", "CLIP"], "give what to track in the picture: --detect KIND"),
    (["sun", "--camera", "CLIP", "--detect", "aruco"], "TARGET is for a sky target"),
    (["--camera", "CLIP", "--detect", "aruco", "--record", "out.txt"], "--record out.txt: give a file name ending in"),
    (["--detector", "nonexistent-detector-program --x"], "cannot be started"),
    (["--detector", "python 'unbalanced"], "--detector"),
    (["--camera", "CLIP", "--detector", "true", "--record", "TMP/no/such/dir/r.mp4"], "does not exist"),
])
def test_a_bad_source_detector_or_flag_is_one_line_and_exit_2(tmp_path, clip, args, words):
    args = [str(clip) if a == "CLIP" else a.replace("TMP", str(tmp_path)) for a in args]
    one_error_line(run_in_process("track", *args, "--sim", "--config", head_file(tmp_path), cwd=tmp_path), words)


def test_without_a_camera_section_or_at_another_resolution_it_is_refused(tmp_path, clip):
    one_error_line(run_in_process("track", "--camera", clip, "--detect", "aruco", "--sim"),
                   "--camera needs the camera model: add a camera: section")
    one_error_line(run_in_process("track", "--camera", clip, "--detect", "aruco", "--sim", "--config",
                                  head_file(tmp_path, 640, 480)),
                   "delivers 320x240 px pictures, the camera: section says 640x480")


@pytest.mark.slow
def test_a_colour_blob_in_a_video_file_is_tracked_and_each_ticks_detection_is_in_the_trace(tmp_path):
    clip = video_file(tmp_path, [moving_disc_frame(i) for i in range(45)])
    trace = tmp_path / "run.csv"
    result = run_in_process("track", "--camera", clip, "--detect", "color:100-140", "--sim", "--config",
                            head_file(tmp_path), "--trace", trace, "--record", tmp_path / "run.mp4")
    assert result.returncode == 0, result.stderr
    assert "the video ended after 45 frames" in result.stdout
    found = re.search(r"^tracked (\d+) frames at [\d.]+ fps, target found in (\d+) \(100 %\)", result.stdout, re.M)
    assert found and int(found[1]) == int(found[2]) > 0, result.stdout
    rows = [row for row in csv.DictReader(line for line in open(trace) if not line.startswith("#"))]
    seen = [row for row in rows if row["detected"] == "1"]
    assert seen, rows[-1]
    for row in seen:       # the drawn disc's centre in that frame (camera_scenes.disc_at)
        u, v = disc_at(int(row["frame"]))
        assert abs(float(row["pixel_u"]) - u) < 0.5 and abs(float(row["pixel_v"]) - v) < 0.5, row
        assert 0.0 <= float(row["detection_age"]) < 5.0
    recording = cv2.VideoCapture(str(tmp_path / "run.mp4"))
    frames = int(recording.get(cv2.CAP_PROP_FRAME_COUNT))
    recording.release()
    assert frames == int(found[1])


@pytest.mark.slow
def test_a_drawn_face_in_a_video_file_is_found(tmp_path):
    centres = [(120 + 2 * i, 120) for i in range(30)]
    clip = video_file(tmp_path, [drawn_face(c, 130) for c in centres], name="face.avi")
    trace = tmp_path / "face.csv"
    result = run_in_process("track", "--camera", clip, "--detect", "face", "--sim", "--config", head_file(tmp_path),
                            "--trace", trace)
    assert result.returncode == 0, result.stderr
    assert re.search(r"target found in (\d+) \(100 %\)", result.stdout), result.stdout
    rows = [r for r in csv.DictReader(line for line in open(trace) if not line.startswith("#")) if r["detected"] == "1"]
    assert rows
    for row in rows:
        u, v = centres[int(row["frame"])]
        assert abs(float(row["pixel_u"]) - u) < 5 and abs(float(row["pixel_v"]) - v) < 5, row


def _marker_frame(index: int):
    image = textured(seed=5)
    paste_marker(image, 7, 130, 90, side_px=50)
    return image


@pytest.mark.slow
@pytest.mark.parametrize("hang_up, words", [(False, "no frame for 2 s (the camera stopped delivering after"),
                                            (True, "stopped delivering after")])
def test_a_camera_that_stops_delivering_stops_the_head_and_exits_1(tmp_path, hang_up, words):
    with MjpegServer(_marker_frame, period_s=0.03, stall_after=40, hang_up=hang_up) as camera:
        result = run_in_process("track", "--camera", camera.url, "--detect", "aruco:7", "--sim", "--config",
                                head_file(tmp_path), "--duration", "600")
    assert result.returncode == 1, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pantilt track: error: camera http://127.0.0.1:"), lines
    assert words in lines[0] and re.search(r"stopped the head at pan -?\d+\.\d+ deg, tilt -?\d+\.\d+ deg$", lines[0])


@pytest.mark.slow
def test_a_detector_programs_pixels_move_the_head_and_its_end_stops_it(tmp_path):
    # a still target 160 px right of and 60 px above the centre, said 40 times, then the program ends.
    # The program waits for the trace's first rows (the session is running: on a loaded machine it may
    # start after the program would have said everything, and the head would not move)
    program = tmp_path / "detector.py"
    trace = tmp_path / "trace.csv"
    program.write_text(textwrap.dedent(f"""
        import json, pathlib, time
        trace, deadline = pathlib.Path({str(trace)!r}), time.monotonic() + 60
        while time.monotonic() < deadline and not (trace.exists() and trace.read_text().count("\\n") > 3):
            time.sleep(0.02)
        for _ in range(40):
            print(json.dumps({{"pixel": [320, 60], "age_s": 0.0}}), flush=True)
            time.sleep(0.05)
        """))
    result = run_in_process("track", "--detector", f"{sys.executable} {program}", "--sim", "--config",
                            head_file(tmp_path), "--duration", "600", "--trace", str(trace))
    assert result.returncode == 1, result.stderr
    assert "the program ended (exit status 0)" in result.stderr and "stopped the head at" in result.stderr
    stopped = re.search(r"stopped the head at pan (-?[\d.]+) deg, tilt (-?[\d.]+) deg", result.stderr)
    camera = CameraConfig.from_hfov(320, 240, 60.0)
    pan, tilt = (float(a) for a in kin.principal_angles(model.pixel_to_direction(camera, 0.0, 0.0, 320.0, 60.0)))
    # it went toward the target (to the right: pan down; up) by the time the program ended
    assert pan < -20 and tilt > 10
    assert float(stopped[1]) < -5.0 and float(stopped[2]) > 2.0, (stopped[0], pan, tilt)


@pytest.mark.slow
def test_a_silent_detector_program_is_a_dead_camera(tmp_path):
    program = tmp_path / "silent.py"
    program.write_text("import time\nprint('{\"lost\": true}', flush=True)\ntime.sleep(60)\n")
    result = run_in_process("track", "--detector", f"{sys.executable} {program}", "--sim", "--config",
                            head_file(tmp_path), "--duration", "600")
    assert result.returncode == 1, result.stderr
    assert "no line for 2 s (the program stopped reporting after 1 lines): stopped the head at" in result.stderr


def _start_sim(*args):
    return subprocess.Popen([sys.executable, "-m", "pantilt.controller", "sim", *map(str, args)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _truth(url: str) -> dict:
    """The simulated camera's ground truth of the frame it serves now (503 until its first frame)."""
    deadline_s = time.monotonic() + PATIENT_S
    while True:
        try:
            with urllib.request.urlopen(url.replace("/stream.mjpg", "/truth"), timeout=PATIENT_S) as answer:
                return json.load(answer)
        except urllib.error.HTTPError as error:
            if error.code != 503 or time.monotonic() > deadline_s:
                raise
            time.sleep(0.05)


def _off_centre_px(truth: dict) -> float:
    return math.hypot(truth["target"]["pixel"][0] - 320, truth["target"]["pixel"][1] - 240)


@pytest.mark.slow
@pytest.mark.contract     # two processes: the simulated camera and head, and `pantilt track` on them
# A known open bug (issue 25, docs/camera.md "On a busy machine"): with the CPU contended (other
# tests, `under-load`), `pantilt track` on the wall clock swings round a still marker and loses it
# (0 of 4 runs under load centred it; alone it centres it in ~3 s). Not strict: it passes alone.
def test_the_simulated_cameras_stream_is_read_by_opencv_and_its_marker_centred(tmp_path):
    # pantilt sim --camera in its own process: the head on its pty, the picture over HTTP (MJPEG).
    # Both run on the wall clock, so the test waits on the condition (the served frame has the
    # marker on the principal point), then ends the tracking with Ctrl-C: a loaded machine makes
    # the camera (at nice 10) slow and its pictures late, never the tracking wrong (the stream's
    # X-Timestamp stamps each picture when it was taken: docs/camera.md).
    config = head_file(tmp_path, 640, 480, latency_s=0.1)
    scene = tmp_path / "scene.yaml"
    scene.write_text("target: {kind: aruco, dictionary: DICT_4X4_50, id: 7, size_m: 0.3}\n"
                     "path: [{t: 0, pan: 10, tilt: 4, distance_m: 3}]\n")
    sim = _start_sim("--config", config, "--camera", "127.0.0.1:0", "--scene", scene, "--camera-fps", "20")
    track = None
    try:
        pty, url = sim.stdout.readline().strip(), sim.stdout.readline().strip()
        assert _off_centre_px(_truth(url)) > 50          # the marker starts well off the centre
        track = subprocess.Popen([sys.executable, "-m", "pantilt.controller", "track", "--camera", url,
                                  "--detect", "aruco:7", "--port", pty, "--config", str(config),
                                  "--duration", "600", "--trace", str(tmp_path / "sim.csv"),
                                  "--camera-timeout", "60"],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline_s = time.monotonic() + 2 * PATIENT_S
        centred_frames = 0
        while centred_frames < 5 and time.monotonic() < deadline_s and track.poll() is None:
            centred_frames = centred_frames + 1 if _off_centre_px(_truth(url)) < 1.5 else 0
            time.sleep(0.1)
        track.send_signal(signal.SIGINT)
        out, err = track.communicate(timeout=PATIENT_S)
        truth = _truth(url)
    finally:
        if track is not None and track.poll() is None:
            track.kill()
            track.communicate()
        sim.terminate()
        sim.communicate(timeout=PATIENT_S)
    assert centred_frames >= 5, f"exit {track.returncode}: {err[-2000:]} {truth}"
    assert track.returncode == 130 and "SIGINT: decelerated to a stop" in err, err
    # the frame the camera serves after the tracking ended (the head at rest): still centred
    assert _off_centre_px(truth) < 1.5, truth
    rows = [r for r in csv.DictReader(line for line in open(tmp_path / "sim.csv") if not line.startswith("#"))]
    assert any(r["detected"] == "1" for r in rows) and rows[0].keys() >= {"frame", "pixel_u", "detection_age"}


def _centred_marker_frame(index: int):
    image = textured(seed=5)
    paste_marker(image, 7, 135, 95, side_px=50)      # its centre at (159.5, 119.5): the picture's middle
    return image


def _data_rows(path) -> int:
    try:
        return sum(1 for line in open(path) if line[:1].isdigit())
    except FileNotFoundError:
        return 0


@pytest.mark.slow
@pytest.mark.contract
def test_ctrl_c_stops_the_head_like_the_other_live_commands(tmp_path):
    trace = tmp_path / "stop.csv"
    with MjpegServer(_centred_marker_frame, period_s=0.03) as camera:
        proc = subprocess.Popen([sys.executable, "-m", "pantilt.controller", "track", "--camera", camera.url,
                                 "--detect", "aruco:7", "--sim", "--config", str(head_file(tmp_path)),
                                 "--trace", str(trace)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            deadline_s = time.monotonic() + PATIENT_S
            while _data_rows(trace) < 30 and proc.poll() is None and time.monotonic() < deadline_s:
                time.sleep(0.05)
            proc.send_signal(signal.SIGINT)
            out, err = proc.communicate(timeout=PATIENT_S)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1].startswith("pantilt track: error: SIGINT: decelerated to a stop at pan"), err
    assert "Traceback" not in err
    lines = open(trace).read().splitlines()
    assert lines[0].endswith(",frame,pixel_u,pixel_v,detected,detection_age")
    assert lines[-1].startswith("# stop: stopped by SIGINT")
    assert any(line.split(",")[-2] == "1" for line in lines[1:-1])      # detections reached the trace
