"""`pantilt sim --camera HOST:PORT`: the flags of the simulated camera and its setting up (the camera
itself is controller/simcam/). Loopback by default; another address is served when given, with a
warning (the stream shows the picture to whoever reaches it; it moves nothing).
"""
from __future__ import annotations

import argparse
import ipaddress
from typing import Any, Callable

from ..errors import UsageError
from ..settings.model import HeadConfig

MAX_FPS = 120.0
MAX_CAMERA_LATENCY_MS = 10_000.0
MAX_NOISE = 64.0
# The camera's threads run below everything else: the emulator stands in for hardware and its
# clients' control loops must not wait for a picture; a busy machine skips frames instead.
CAMERA_NICE = 10
_LISTEN = "expected HOST:PORT with an IP address or localhost, e.g. 127.0.0.1:8081 (port 0: any free one)"


def _bounded(low: float, high: float, what: str, low_open: bool = False):
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = float("nan")
        if not (low < value <= high if low_open else low <= value <= high):
            raise argparse.ArgumentTypeError(f"expected {what} {'above' if low_open else 'from'} {low:g} "
                                             f"{'and at most' if low_open else 'to'} {high:g}, got {text!r}")
        return value
    return parse


def add_camera_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--camera", metavar="HOST:PORT", default=None,
                        help="also serve a simulated camera on the head as an MJPEG stream over HTTP (its URL "
                             "is printed after the pty path; e.g. 127.0.0.1:8081; docs/camera.md)")
    parser.add_argument("--scene", metavar="FILE.yaml", default=None,
                        help="what the camera sees: the target and its path (default: an ArUco marker 3 m ahead)")
    parser.add_argument("--camera-fps", type=_bounded(0.0, MAX_FPS, "a frame rate", low_open=True), default=30.0,
                        metavar="N", help="frames per second (default 30)")
    parser.add_argument("--camera-latency-ms", type=_bounded(0.0, MAX_CAMERA_LATENCY_MS, "milliseconds"),
                        default=None, metavar="MS",
                        help="a frame is served this long after its capture (default: the camera model's latency, 0)")
    parser.add_argument("--camera-noise", type=_bounded(0.0, MAX_NOISE, "a grey-level deviation"), default=0.0,
                        metavar="SIGMA", help="Gaussian pixel noise, standard deviation in grey levels 0..255 "
                                              "(default 0)")


def parse_camera_address(text: str) -> tuple[str, int, bool]:
    """(host, port, loopback) of --camera HOST:PORT; UsageError naming the grammar otherwise."""
    host, sep, port_text = text.rpartition(":")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    if not sep or not host:
        raise UsageError(f"--camera {text!r}: {_LISTEN}")
    if host == "localhost":
        host = "127.0.0.1"
    try:
        address = ipaddress.ip_address(host)
    except ValueError:
        raise UsageError(f"--camera {text!r}: {host!r} is not an IP address; {_LISTEN}") from None
    if not port_text.isdigit() or int(port_text) > 65535:
        raise UsageError(f"--camera {text!r}: the port must be 0..65535; {_LISTEN}")
    return str(address), int(port_text), address.is_loopback


CAMERA_FIELDS = ("width_px", "height_px", "fx_px", "fy_px", "cx_px", "cy_px", "distortion", "mount_rpy_deg",
                 "offset_m", "latency_s")


def camera_model_for(head: HeadConfig):
    """The camera the head carries: its configuration's `camera:` section (`head.camera`, whose
    fields have the simulator's names) when it has one, else the defaults (640x480, 60 deg)."""
    from ..simcam.camera_model import CameraModel

    configured = getattr(head, "camera", None)
    if configured is None:
        return CameraModel()
    return CameraModel.from_mapping({name: getattr(configured, name) for name in CAMERA_FIELDS
                                     if getattr(configured, name, None) is not None})


def prepare_camera(args: argparse.Namespace, head: HeadConfig, bus: Any, warn: Callable[[str], None]):
    """A CameraServer (bound, not started) for --camera, or None without it. UsageError for a bad
    flag or scene file, the missing extra, or an address it cannot listen on."""
    if args.camera is None:
        for flag, value in (("--scene", args.scene), ("--camera-latency-ms", args.camera_latency_ms)):
            if value is not None:
                raise UsageError(f"{flag} needs --camera HOST:PORT (the simulated camera it sets up)")
        return None
    host, port, loopback = parse_camera_address(args.camera)
    try:
        import cv2
    except ImportError:
        raise UsageError("--camera needs OpenCV: pip install 'pantilt[camera]'") from None
    cv2.setNumThreads(1)     # this process's: OpenCV's own worker threads would not run at CAMERA_NICE
    from ..simcam.on_bus import camera_on_bus
    from ..simcam.scene import Scene, load_scene

    scene = load_scene(args.scene) if args.scene else Scene()
    latency_s = None if args.camera_latency_ms is None else args.camera_latency_ms / 1000.0
    try:
        server = camera_on_bus(bus, head, model=camera_model_for(head), scene=scene, fps=args.camera_fps,
                               latency_s=latency_s, noise_sigma=args.camera_noise, seed=args.seed or 0,
                               host=host, port=port, nice=CAMERA_NICE)
    except OSError as err:
        raise UsageError(f"--camera {args.camera}: cannot listen there: {err.strerror or err}") from None
    if not loopback:
        warn(f"warning: the camera is served on {host}, not the loopback: anyone who reaches it sees the picture")
    return server
