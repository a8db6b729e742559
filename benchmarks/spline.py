"""Paths through waypoints: the time to plan one (`plan_through`: spline, arc-length table, timing,
joint angles, limit checks) for 10 and 100 waypoints (issue 16's goal: < 5 ms and < 50 ms), against
scipy's RotationSpline fitted to the same waypoints (the head's frames carried from one waypoint to
the next by the shortest arc, knots at the same cumulative angles) and sampled at as many points as
the plan has (scipy does no arc-length timing, joint angles or limits: the least work of the same
job). Also one path the joint limits slow (near the zenith). Prints figures; asserts nothing.
Run: .venv/bin/python benchmarks/spline.py
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from scipy.spatial.transform import Rotation, RotationSpline

from pantilt.controller.geometry import kinematics as kin
from pantilt.controller.geometry import quaternion as quat
from pantilt.controller.geometry.boresight import arc_deg, boresight
from pantilt.controller.motion.targets import JointTarget
from pantilt.controller.motion.through import plan_through
from pantilt.controller.settings.model import DEFAULT_HEAD

RATE_HZ = 100.0
MOTION = dict(speed_dps=45.0, accel_dps2=180.0, rate_hz=RATE_HZ)
START = (-120.0, 20.0)


def survey_waypoints(n: int) -> list[JointTarget]:
    """n waypoints along one gentle sweep (pan -120 -> 120 deg, tilt waving 5..35 deg): the same curve
    for any n, so 10 and 100 waypoints are the same work but for the spline's size."""
    x = np.linspace(0.0, 1.0, n + 1)[1:]
    return [JointTarget(float(-120.0 + 240.0 * v), float(20.0 + 15.0 * np.sin(3.0 * np.pi * v))) for v in x]


def near_zenith_waypoints() -> list[JointTarget]:
    return [JointTarget(-60.0, 70.0), JointTarget(60.0, 86.0), JointTarget(120.0, 60.0), JointTarget(150.0, 20.0)]


def median_ms(run, repeats: int) -> float:
    """Median CPU time of `run` (process time: on a shared machine the wall clock also counts the
    other processes' turns)."""
    run()   # warm
    times = []
    for _ in range(repeats):
        begin = time.process_time()
        run()
        times.append(time.process_time() - begin)
    return 1e3 * statistics.median(times)


def scipy_fit_and_sample(waypoints: list[JointTarget], n_samples: int) -> None:
    pan = np.array([START[0]] + [w.pan_deg for w in waypoints])
    tilt = np.array([START[1]] + [w.tilt_deg for w in waypoints])
    d = boresight(pan, tilt)
    frames = [kin.forward(*START)]
    for k in range(1, len(pan)):
        frames.append(quat.multiply(quat.shortest_arc(d[k - 1], d[k]), frames[-1]))
    knots = np.concatenate([[0.0], np.cumsum(np.radians(arc_deg(d[:-1], d[1:])))])
    spline = RotationSpline(knots, Rotation.from_quat(np.array(frames)[:, [1, 2, 3, 0]]))
    spline(np.linspace(0.0, knots[-1], n_samples)).apply([1.0, 0.0, 0.0])


def main() -> None:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()   # --help, nothing to set
    print(f"plan_through at {RATE_HZ:g} Hz, {MOTION['speed_dps']:g} deg/s, accel {MOTION['accel_dps2']:g} "
          "deg/s^2 (median CPU time of repeats)")
    for n, repeats in ((10, 100), (100, 40)):
        waypoints = survey_waypoints(n)
        plan = plan_through(DEFAULT_HEAD, *START, waypoints, **MOTION)
        ours = median_ms(lambda: plan_through(DEFAULT_HEAD, *START, waypoints, **MOTION), repeats)
        theirs = median_ms(lambda: scipy_fit_and_sample(waypoints, plan.n_samples), repeats)
        print(f"  {n:>3} waypoints: {ours:7.2f} ms  ({plan.n_samples} samples, {plan.duration_s:.2f} s, "
              f"slowed: {bool(plan.slowed.any())}); scipy RotationSpline fit + {plan.n_samples} samples: "
              f"{theirs:6.2f} ms")
    waypoints = near_zenith_waypoints()
    plan = plan_through(DEFAULT_HEAD, *START, waypoints, **MOTION)
    ours = median_ms(lambda: plan_through(DEFAULT_HEAD, *START, waypoints, **MOTION), 10)
    print(f"  near the zenith ({len(waypoints)} waypoints, retimed): {ours:7.2f} ms ({plan.n_samples} samples, "
          f"slowed for {plan.slowed.sum() / RATE_HZ:.2f} s, peak pan {plan.peak_pan_speed_dps:.0f} deg/s)")


if __name__ == "__main__":
    main()
