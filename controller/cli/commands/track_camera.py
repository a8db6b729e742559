"""`pantilt track --camera SOURCE --detect KIND`: keep what the camera sees in the middle of the picture.

    pantilt track --camera 0 --detect aruco:7 --config head.yaml --duration 60 --trace camera.csv
    pantilt track --camera http://127.0.0.1:8081/stream.mjpg --detect color:100-140 --port /dev/pts/3
    pantilt track --detector "python my_yolo.py" --config head.yaml

Frames are read on a thread (camera/frames.py), each one's detection goes to the live session's
pixel tracker with the picture's capture time (camera/follower.py), the head follows with the
target's motion fed forward. The source, the detector, the camera model (the configuration's
`camera:`, which must match the picture's size) and the output files are checked before the head
moves: a mistake is one line and exit 2. A camera or detector program that stops delivering stops
the head within its limits (the dead-man), says so, and exits 1; the end of `--duration` (or of a
video file) stops it and exits 0; Ctrl-C as in the other live commands.
"""
from __future__ import annotations

import argparse
import contextlib
import math
import time

from ...errors import CameraError, UsageError
from ...safe_text import printable
from ..progress import ProgressLine
from .common import at_least, simulated_note, warner

SKY_FLAGS = (("TARGET", "target", None), ("--radec", "radec", None), ("--tle", "tle", None), ("--name", "name", None),
             ("--start", "start", None), ("--until", "until", None), ("--refraction", "refraction", False),
             ("--time-scale", "time_scale", 1.0), ("--dry-run", "dry_run", False), ("--plot", "plot", None))
FIRST_LINE_S = 30.0      # a detector program's first line may take this long (a neural detector loads its weights)
DEAD_AFTER_S = 2.0       # no frame (or no line from a detector program) for this long: the camera is dead


def add_camera_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("tracking what a camera sees (needs pantilt[camera] and a camera: section)")
    group.add_argument("--camera", metavar="SOURCE",
                       help="a device (0, /dev/video0), a video file, or an http:// (MJPEG) or rtsp:// URL")
    kinds = group.add_mutually_exclusive_group()
    kinds.add_argument("--detect", metavar="KIND",
                       help="what to find in it: aruco[:ID], color:H1-H2 (hue, degrees) or face")
    kinds.add_argument("--detector", metavar="CMD",
                       help="a program printing NDJSON pixel targets ({\"pixel\": [u, v], \"age_s\": S}) instead")
    group.add_argument("--record", metavar="FILE.mp4", help="write the frames with the overlay (.mp4 or .avi)")
    group.add_argument("--camera-timeout", type=at_least(0.1, "s", maximum=3600.0), default=DEAD_AFTER_S,
                       metavar="S", help=f"no frame (or detector line) for S seconds stops the head: the dead-man "
                                         f"(default {DEAD_AFTER_S:g})")


def wants_camera(args: argparse.Namespace) -> bool:
    return bool(args.camera or args.detect or args.detector or args.record)


def run_camera(args: argparse.Namespace) -> int:
    from ...runtime.output_paths import check_output_paths
    from .common import load_head_config

    _check_flags(args)
    head_config = load_head_config(args)
    if head_config.camera is None:
        raise UsageError(f"--camera needs the camera model: add a camera: section (width_px, height_px, hfov_deg) to "
                         f"{head_config.source or 'the head configuration (--config FILE)'}; see docs/camera.md")
    check_output_paths([("--trace", args.trace), ("--record", args.record)],
                       [("configuration file", head_config.source)], port=head_config.bus.port)
    with contextlib.ExitStack() as stack:
        detector, feed, recorder = _open_inputs(args, head_config.camera, stack)
        return _track(head_config, args, detector, feed, recorder)


def _check_flags(args: argparse.Namespace) -> None:
    given = [flag for flag, name, default in SKY_FLAGS if getattr(args, name) not in (default, None, False)]
    if given:
        raise UsageError(f"{given[0]} is for a sky target; a camera's target is what --detect finds in the picture")
    if not (args.detect or args.detector):
        raise UsageError("give what to track in the picture: --detect KIND (aruco[:ID], color:H1-H2, face) "
                         "or --detector CMD")
    if args.detect and not args.camera:
        raise UsageError(f"--detect {printable(args.detect)} looks at pictures: give --camera SOURCE too")
    if args.record and not args.camera:
        raise UsageError("--record writes the camera's pictures: give --camera SOURCE too")


def _open_inputs(args, camera, stack: contextlib.ExitStack):
    """The detector, the frame feed and the recorder, each checked (UsageError: one line, exit 2)."""
    from ...camera.detect import make_detector, parse_kind
    from ...camera.external import ExternalDetector
    from ...camera.follower import ReportFeed
    from ...camera.frames import FrameSource, quiet_opencv_logs
    from ...camera.overlay import VideoRecorder

    quiet_opencv_logs()
    detector = make_detector(parse_kind(args.detect, or_else="--detector CMD")) if args.detect else None
    source = stack.enter_context(FrameSource(args.camera, dead_after_s=args.camera_timeout)) if args.camera else None
    if source is not None and (source.width_px, source.height_px) != (camera.width_px, camera.height_px):
        raise UsageError(f"{source.name} delivers {source.width_px}x{source.height_px} px pictures, the camera: "
                         f"section says {camera.width_px}x{camera.height_px}: give the camera's resolution there")
    recorder = None
    if args.record:
        recorder = stack.enter_context(VideoRecorder(args.record, (camera.width_px, camera.height_px), 30.0))
    if detector is not None:
        assert source is not None           # --detect needs --camera (_check_flags)
        return detector, source, recorder
    program = stack.enter_context(ExternalDetector(args.detector))
    feed = source if source is not None else ReportFeed(program, dead_after_s=args.camera_timeout,
                                                        first_line_s=FIRST_LINE_S, clock=time.monotonic)
    return program, feed, recorder


def _track(head_config, args, detector, feed, recorder) -> int:
    from ...camera.detection_trace import DetectionLog
    from ...camera.follower import CameraFollower, follow_camera
    from ...camera.frames import VideoEnded
    from ...runtime.head import Head

    if simulated_note(head_config):
        print(simulated_note(head_config), flush=True)
    warn = warner("track")
    log = DetectionLog() if args.trace else None
    head = Head(head_config, warn=warn, handle_signals=True)
    ties: list = []         # one tick's (t_s, monotonic_s): the trace's clock (detection_trace.py)
    try:
        with head.follow(rate_hz=args.rate, trace=args.trace) as live:
            follower = CameraFollower(live, detector, recorder=recorder, log=log, warn=warn)
            progress = CameraProgressLine(follower)

            def poll() -> None:
                progress.draw(live.state())
                if not ties and live.state().ticks > 0:
                    ties.append((live.state().t_s, live.state().monotonic_s))
            dead = follow_camera(live, follower, feed, duration_s=args.duration, on_poll=poll,
                                 settle_timeout_s=head_config.motion.settle_timeout_s)
            progress.finish()
            state = live.state()
    finally:
        head.close()
        if log is not None:        # after a fault or a signal too: the trace has every tick sent
            with contextlib.suppress(OSError, ValueError):
                log.merge_into(args.trace, ties[0] if ties else None)
            log.close()
    at_rest = f"pan {state.pan_deg:.2f} deg, tilt {state.tilt_deg:.2f} deg"
    if isinstance(dead, VideoEnded):            # a file's end is the end of the input, as for follow
        print(f"{printable(str(dead))}")
    elif dead is not None:
        raise CameraError(f"{dead}: stopped the head at {at_rest}")
    print(summary_line(follower) + f"; at rest at {at_rest}")
    return 0


def summary_line(follower) -> str:
    total = follower.stats.total()
    found = f"target found in {follower.stats.detected} ({100 * total.detection_rate:.0f} %)"
    error = "" if math.isnan(total.rms_px) else \
        f", pixel error RMS {total.rms_px:.2f} px, max {total.max_px:.2f} px"
    refused = f", {follower.refused} detections not used" if follower.refused else ""
    return f"tracked {total.frames} frames at {total.fps:.1f} fps, {found}{error}{refused}"


class CameraProgressLine(ProgressLine):
    """The progress line of `pantilt track --camera` (stderr, a terminal only): the frame rate, the
    share of frames with a detection and the pixel error over the last second, and the head."""

    def __init__(self, follower, stream=None, force: bool = False):
        super().__init__(0.0, stream=stream, force=force)
        self.follower = follower

    def draw(self, state) -> None:
        now_s = time.monotonic()
        if not self.enabled or now_s - self._last_draw_s < self._min_interval_s:
            return
        self._last_draw_s = now_s
        self._draw(self.text(state))

    def text(self, state) -> str:
        figures = self.follower.stats.recent()
        error = "-" if math.isnan(figures.rms_px) else f"{figures.rms_px:5.1f} px"
        return (f"{figures.fps:5.1f} fps | found {100 * figures.detection_rate:3.0f} % | error {error} | "
                f"pan {state.pan_deg:7.2f}°  tilt {state.tilt_deg:6.2f}° | {state.mode}")
