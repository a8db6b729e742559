"""Camera tracking: pantilt's pixel tracker against a PID tracker of the Rosebrock kind, on the same
simulated camera and the same emulated head, on virtual time.

The camera is the simulated camera's own renderer and ground truth (controller/simcam/: 640x480,
60 deg horizontal field of view, an ArUco marker 0.3 m wide) and OpenCV's ArUco detector
(controller/camera/detect.py), stepped with the virtual bus: a picture every 1/30 s of head time,
rendered from the emulated servos' Present Position at that moment, its detection delivered 100 ms
later (the latency) with its age. The marker crosses at 20 deg/s in pan, 3 m away (pan -60 to +60
in 6 s, at a constant tilt: 10 deg, or `--tilt`); the head starts resting 5 deg right of and below it
(about 48 px each way). Above the horizon that path is a small circle about the pan axis, not a
great circle. `--noise-px` adds Gaussian noise (px, each axis) to every detection.
What is measured is the marker's true pixel (its centre projected, the simulator's truth) against
the principal point, at every picture. Nothing here depends on the machine's load.

- pantilt: `live.look_at_pixel(u, v, age_s=...)` (camera/tracker.py: the pose at the capture time,
  the target's angular velocity fitted and fed forward), with the rate fit's model (camera/rate_fit.py)
  `auto` (pantilt's) or `great_circle` (pantilt's before the fit knew small circles: "before").
- PID (pyimagesearch's pan/tilt face tracker, rpi-deep-pantilt): each detection's pixel error in
  two PID loops, each loop's output the joint's angle (deg) from where tracking began, sent as a
  pose target (`live.target`); gains in deg per px (P), deg per px s (I), deg s per px (D).
  `--tune` searches the gains on this same run (a grid, then a finer one around the best), taking the
  lowest RMS error that has no oscillation (`swings` 0) and overshoots by at most MAX_OVERSHOOT of
  its starting error (a damping ratio of about 0.4; more gain rings, then diverges as the marker
  leaves the picture); the defaults below are its result.

Figures: acquisition (the time until the error is under ACQUIRED_PX and stays so for HELD_S),
RMS and max error from MEASURE_FROM_S to the end, overshoot (how far the picture's centre passes the
marker, along the direction it started from), and swings (the pan error crossing from beyond
+-SWING_PX to beyond the other sign after MEASURE_FROM_S: an oscillation). Prints; asserts nothing.

`--table` runs pantilt before and after and the PID over tilts 0, 30, 45, 60 deg and noise 0, 0.5 px
(true pixels; with noise the median over `--seeds` runs) and, unless `--fast`, the rendered ArUco
detection at each tilt.

Run: .venv/bin/python benchmarks/camera.py [--tune] [--fast] [--tilt DEG] [--noise-px PX] [--fit MODEL]
     .venv/bin/python benchmarks/camera.py --table [--fast] [--seeds N]
(--fast: the true pixel as the detection)
"""
from __future__ import annotations

import argparse
import dataclasses
import heapq
import itertools
import math
import statistics
import time

import numpy as np

from pantilt.controller import Head
from pantilt.controller.camera.detect import make_detector
from pantilt.controller.camera.rate_fit import MODELS, RateFit
from pantilt.controller.runtime.sim_factory import SIM_PORT, virtual_sim
from pantilt.controller.settings.camera_config import CameraConfig
from pantilt.controller.settings.model import DEFAULT_HEAD
from pantilt.controller.simcam.camera_model import CameraModel
from pantilt.controller.simcam.frames import truth_of
from pantilt.controller.simcam.head_pose import servo_pose_source
from pantilt.controller.simcam.render import Renderer
from pantilt.controller.simcam.scene import Scene, Target, Waypoint

FPS = 30.0
LATENCY_S = 0.1
RATE_DPS = 20.0
DISTANCE_M = 3.0
TILT_DEG = 10.0
TABLE_TILTS_DEG = (0.0, 30.0, 45.0, 60.0)
TABLE_NOISES_PX = (0.0, 0.5)
RUN_S = 6.0
MEASURE_FROM_S = 2.0
ACQUIRED_PX, HELD_S = 5.0, 0.5
SWING_PX = 2.0
MAX_OVERSHOOT = 0.25                 # tuning: a PID may pass the marker by a quarter of its starting error
PID_GAINS = {"kp": 0.01, "ki": 0.8, "kd": 0.005}     # deg/px, deg/(px s), deg s/px: `--tune`'s result
CAMERA = CameraConfig.from_hfov(640, 480, 60.0, latency_s=LATENCY_S)


class SimulatedCamera:
    """Pictures of the crossing marker from a head pose: (the true pixel, the detected pixel or None)."""

    def __init__(self, fast: bool = False, tilt_deg: float = TILT_DEG, noise_px: float = 0.0, seed: int = 0):
        self.model = CameraModel(640, 480, 60.0)
        crossing = (Waypoint(0.0, -60.0, tilt_deg, DISTANCE_M), Waypoint(6.0, 60.0, tilt_deg, DISTANCE_M))
        self.scene = Scene(Target(marker_id=7, size_m=0.3), crossing)
        self.renderer = Renderer(self.model, self.scene)
        self.detector = make_detector("aruco:7")
        self.fast = fast
        self.head_start_deg = (-65.0, tilt_deg - 5.0)     # 5 deg right of and below the marker's start
        self.noise_px, self.seed = noise_px, seed
        self.rng = np.random.default_rng(seed)

    def restart(self) -> None:
        """The same noise again: each tracker sees the same detections' noise."""
        self.rng = np.random.default_rng(self.seed)

    def shoot(self, pan_deg: float, tilt_deg: float, scene_t_s: float):
        truth, position = truth_of(self.model, self.renderer, self.scene, pan_deg, tilt_deg, scene_t_s)
        pixel = truth["target"]["pixel"]
        if pixel is None:
            return None, None
        if self.fast:
            found = pixel if truth["target"]["in_view"] else None
        else:
            detected = self.detector.detect(self.renderer.render(pan_deg, tilt_deg, position))
            found = None if detected is None else (detected.u_px, detected.v_px)
        if found is not None and self.noise_px > 0:
            found = tuple(float(c) for c in np.asarray(found) + self.rng.normal(0.0, self.noise_px, 2))
        return pixel, found


class PantiltTracker:
    name = "pantilt"

    def __init__(self, live, fit_model: str = "auto"):
        self.live = live
        # the session's own tracker with the rate fit's model chosen (PixelTracker makes RateFit())
        live.pixel_tracker()._fit = RateFit(model=fit_model)

    def detected(self, u_px: float, v_px: float, age_s: float) -> None:
        self.live.look_at_pixel(u_px, v_px, age_s=age_s)


class Pid:
    """One loop: output = kp e + ki integral(e dt) + kd de/dt, updated at each detection's arrival."""

    def __init__(self, kp: float, ki: float, kd: float):
        self.kp, self.ki, self.kd = kp, ki, kd
        self.integral = 0.0
        self.last: tuple[float, float] | None = None     # (t_s, error)

    def update(self, error: float, t_s: float) -> float:
        derivative = 0.0
        if self.last is not None and t_s > self.last[0]:
            dt = t_s - self.last[0]
            self.integral += error * dt
            derivative = (error - self.last[1]) / dt
        self.last = (t_s, error)
        return self.kp * error + self.ki * self.integral + self.kd * derivative


class PidTracker:
    """Rosebrock's: the pixel error (target less centre) into a PID per axis, its output an angle."""

    name = "PID"

    def __init__(self, live, kp: float, ki: float, kd: float):
        self.live = live
        self.pan = Pid(kp, ki, kd)
        self.tilt = Pid(kp, ki, kd)
        state = live.state()
        self.origin = (state.pan_deg, state.tilt_deg)

    def detected(self, u_px: float, v_px: float, age_s: float) -> None:
        now_s = self.live.now_s()
        # right of the centre (u up) is a smaller pan; below it (v up) a smaller tilt
        pan = self.origin[0] - self.pan.update(u_px - CAMERA.cx_px, now_s)
        tilt = self.origin[1] - self.tilt.update(v_px - CAMERA.cy_px, now_s)
        self.live.target(pan, tilt)


def head_config():
    bus = dataclasses.replace(DEFAULT_HEAD.bus, port=SIM_PORT)
    return dataclasses.replace(DEFAULT_HEAD, bus=bus, camera=CAMERA)


def run(make_tracker, camera: SimulatedCamera) -> list[tuple[float, float, float]]:
    """(t_s, du, dv) of the marker's true pixel from the principal point at every picture of the run."""
    config = head_config()
    errors: list[tuple[float, float, float]] = []
    camera.restart()
    with virtual_sim() as sim, Head.open(config) as head, head.follow() as live:
        live.target(*camera.head_start_deg)
        live.wait_settled(30.0)
        pose = servo_pose_source(sim.bus, config)
        tracker = make_tracker(live)
        start_s = live.now_s()
        events = [(start_s, 0, "shoot", None)]         # (due, order, what, detection)
        order = itertools.count(1)
        frame = 0
        while events:
            due_s, _, what, payload = heapq.heappop(events)
            if due_s - live.now_s() > 0:
                live.run_for(due_s - live.now_s())
            now_s = live.now_s()
            if what == "deliver":
                captured_s, (u, v) = payload
                tracker.detected(u, v, now_s - captured_s)
                continue
            truth, found = camera.shoot(*pose(), now_s - start_s)
            if truth is not None:
                errors.append((now_s - start_s, truth[0] - CAMERA.cx_px, truth[1] - CAMERA.cy_px))
            if found is not None and 0 <= found[0] <= CAMERA.width_px and 0 <= found[1] <= CAMERA.height_px:
                heapq.heappush(events, (now_s + LATENCY_S, next(order), "deliver", (now_s, found)))
            frame += 1
            if frame / FPS < RUN_S:
                heapq.heappush(events, (start_s + frame / FPS, next(order), "shoot", None))
        live.stop()
    return errors


def figures(errors: list[tuple[float, float, float]]) -> dict:
    t = np.array([e[0] for e in errors])
    du = np.array([e[1] for e in errors])
    dv = np.array([e[2] for e in errors])
    size = np.hypot(du, dv)
    window = t >= MEASURE_FROM_S
    start = np.array([du[0], dv[0]]) / max(size[0], 1e-9)
    overshoot = float(max(0.0, np.max(-(du * start[0] + dv * start[1]))))
    return {"acquired_s": acquisition_s(t, size), "rms_px": float(np.sqrt(np.mean(size[window] ** 2))),
            "max_px": float(np.max(size[window])), "overshoot_px": overshoot,
            "swings": swings(du[window]), "start_px": float(size[0]), "pictures": int(len(t))}


def acquisition_s(t: np.ndarray, size: np.ndarray) -> float | None:
    """The first time the error is under ACQUIRED_PX and stays so for HELD_S (None: never)."""
    inside = size < ACQUIRED_PX
    for i in range(len(t)):
        held = (t >= t[i]) & (t <= t[i] + HELD_S)
        if t[i] + HELD_S <= t[-1] and inside[held].all():
            return float(t[i])
    return None


def swings(errors_px: np.ndarray) -> int:
    """How often the error goes from beyond +SWING_PX to beyond -SWING_PX or back (hysteresis)."""
    count, side = 0, 0
    for e in errors_px:
        now = 1 if e > SWING_PX else -1 if e < -SWING_PX else 0
        if now and side and now != side:
            count += 1
        side = now or side
    return count


def tune(camera: SimulatedCamera) -> dict:
    """The PID gains of the lowest RMS error without oscillation or overshoot (module docstring)."""
    def score(gains: dict) -> float:
        f = figures(run(lambda live: PidTracker(live, **gains), camera))
        ok = f["swings"] == 0 and f["overshoot_px"] <= MAX_OVERSHOOT * f["start_px"]
        print(f"  kp {gains['kp']:.3f} ki {gains['ki']:.3f} kd {gains['kd']:.4f}: RMS {f['rms_px']:6.1f} px, "
              f"max {f['max_px']:6.1f}, overshoot {f['overshoot_px']:5.1f}, swings {f['swings']}"
              f"{'' if ok else '  (rejected)'}", flush=True)
        return f["rms_px"] if ok else math.inf

    coarse = [{"kp": kp, "ki": ki, "kd": kd} for kp in (0.0, 0.02, 0.05, 0.1) for ki in (0.2, 0.4, 0.8, 1.2, 1.6)
              for kd in (0.0, 0.002, 0.005)]
    best = min(coarse, key=score)
    fine = [{"kp": (best["kp"] or 0.01) * a, "ki": best["ki"] * b, "kd": (best["kd"] or 0.001) * c}
            for a in (0.5, 1.0, 1.5) for b in (0.85, 1.0, 1.15, 1.3) for c in (0.5, 1.0, 2.0)]
    return min(fine + [best], key=score)


def one_run(args, gains: dict) -> None:
    """The trackers at one tilt and noise (`--tilt`, `--noise-px`, `--fit`), each figure printed."""
    camera = SimulatedCamera(fast=args.fast, tilt_deg=args.tilt, noise_px=args.noise_px)
    started = time.process_time()
    rows = [(f"pantilt ({args.fit})", figures(run(lambda live: PantiltTracker(live, args.fit), camera))),
            (f"PID kp {gains['kp']:g} ki {gains['ki']:g} kd {gains['kd']:g}",
             figures(run(lambda live: PidTracker(live, **gains), camera)))]
    print(f"marker crossing at {RATE_DPS:g} deg/s, {DISTANCE_M:g} m, tilt {args.tilt:g} deg; {FPS:g} fps, "
          f"{LATENCY_S * 1000:g} ms latency, 640x480 over 60 deg; "
          f"{'true pixels' if args.fast else 'rendered, ArUco-detected'}, noise {args.noise_px:g} px; virtual time")
    print(f"{'tracker':28} {'acquired':>9} {'RMS px':>8} {'max px':>8} {'overshoot':>10} {'swings':>7}")
    for name, f in rows:
        acquired = "never" if f["acquired_s"] is None else f"{f['acquired_s']:.2f} s"
        print(f"{name:28} {acquired:>9} {f['rms_px']:8.2f} {f['max_px']:8.2f} {f['overshoot_px']:8.1f} px "
              f"{f['swings']:7d}")
    ratio = rows[1][1]["rms_px"] / max(rows[0][1]["rms_px"], 1e-9)
    print(f"PID RMS / pantilt RMS: {ratio:.1f}; RMS and max from {MEASURE_FROM_S:g} s to {RUN_S:g} s; "
          f"CPU {time.process_time() - started:.1f} s")


def table(args, gains: dict) -> None:
    """pantilt before (great_circle) and after (auto) and the PID over tilts and noise: median figures."""
    trackers = [("before", lambda live: PantiltTracker(live, "great_circle")),
                ("after", lambda live: PantiltTracker(live, "auto")),
                ("PID", lambda live: PidTracker(live, **gains))]
    cases = [(tilt, noise, True) for tilt in TABLE_TILTS_DEG for noise in TABLE_NOISES_PX]
    if not args.fast:
        cases += [(tilt, 0.0, False) for tilt in TABLE_TILTS_DEG]
    started = time.process_time()
    print(f"marker crossing at {RATE_DPS:g} deg/s in pan, {DISTANCE_M:g} m; {FPS:g} fps, {LATENCY_S * 1000:g} ms "
          f"latency, 640x480 over 60 deg; virtual time; RMS and max px from {MEASURE_FROM_S:g} s to {RUN_S:g} s, "
          f"with noise the median over {args.seeds} seeds")
    print(f"{'tilt':>5} {'detection':>17} " + " ".join(f"{name + ' RMS':>11} {'max':>6} {'sw':>3}"
                                                     for name, _ in trackers))
    for tilt, noise, fast in cases:
        seeds = range(args.seeds) if noise > 0 else range(1)
        cells = []
        for _, make in trackers:
            runs = [figures(run(make, SimulatedCamera(fast, tilt, noise, seed))) for seed in seeds]
            cells.append(f"{statistics.median(f['rms_px'] for f in runs):11.2f} "
                         f"{statistics.median(f['max_px'] for f in runs):6.2f} "
                         f"{max(f['swings'] for f in runs):3d}")
        source = f"true + {noise:g} px" if fast else "ArUco, rendered"
        print(f"{tilt:5g} {source:>17} " + " ".join(cells), flush=True)
    print(f"CPU {time.process_time() - started:.1f} s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tune", action="store_true", help="search the PID gains first (module docstring)")
    parser.add_argument("--fast", action="store_true", help="the true pixel as the detection (no rendering)")
    parser.add_argument("--tilt", type=float, default=TILT_DEG, help="the marker's tilt, deg (default %(default)g)")
    parser.add_argument("--noise-px", type=float, default=0.0, help="detection noise, px (each axis)")
    parser.add_argument("--fit", choices=MODELS, default="auto", help="pantilt's rate fit model (camera/rate_fit.py)")
    parser.add_argument("--table", action="store_true", help="before/after/PID over tilts and noise")
    parser.add_argument("--seeds", type=int, default=5, help="--table: runs per noisy case (median)")
    args = parser.parse_args()
    if not -80.0 <= args.tilt <= 80.0 or args.noise_px < 0 or args.seeds < 1:
        parser.error("--tilt is -80..80 deg, --noise-px at least 0, --seeds at least 1")
    gains = dict(PID_GAINS)
    if args.tune:
        gains = tune(SimulatedCamera(fast=True, tilt_deg=args.tilt))
        print(f"tuned: {gains}")
    table(args, gains) if args.table else one_run(args, gains)


if __name__ == "__main__":
    main()
