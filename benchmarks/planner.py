"""Planner speed: samples per second planned and mapped to joint angles, pantilt vs the obvious
alternative (scipy Slerp + a per-sample pan/tilt loop in Python), and the time to plan one typical
move and one move re-timed near the zenith at 200 Hz (issue 5: 1,000 all-different moves must
plan in < 1 s, see benchmarks/sequence.py). Prints figures; asserts nothing. Run: .venv/bin/python benchmarks/planner.py
"""
from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from pantilt.controller.motion.planner import plan_move
from pantilt.controller.motion.targets import JointTarget
from pantilt.controller.settings.model import DEFAULT_HEAD

N_SAMPLES = 1_000_000
N_ALTERNATIVE = 100_000      # the Python loop is measured on fewer samples and extrapolated
RATE_HZ = 1000.0
START = (-60.0, 10.0)
TARGET = JointTarget(75.0, 40.0)


def pantilt_bulk() -> tuple[float, int]:
    duration_s = (N_SAMPLES - 1) / RATE_HZ
    begin = time.perf_counter()
    plan = plan_move(DEFAULT_HEAD, *START, TARGET, speed_dps=1.0, accel_dps2=180.0, rate_hz=RATE_HZ,
                     duration_s=duration_s)
    return time.perf_counter() - begin, plan.n_samples


def alternative(n_samples: int, per_sample_rotation: bool = False) -> float:
    """What a user would write: slerp the two level orientations with scipy (vectorised), then per
    sample compute pan/tilt from the boresight in Python, unwrapping pan against the previous sample.
    `per_sample_rotation`: also rotate the boresight one scipy Rotation at a time (the naive loop)."""
    begin = time.perf_counter()
    rotations = Rotation.from_euler("ZY", [[START[0], -START[1]], [TARGET.pan_deg, -TARGET.tilt_deg]], degrees=True)
    slerp = Slerp([0.0, 1.0], rotations)
    t = np.arange(n_samples) / (n_samples - 1)
    u = t * t * (3.0 - 2.0 * t)                  # a smooth ease in / out: cheap stand-in for ramps
    samples = slerp(u)
    if per_sample_rotation:
        boresights = [rotation.apply([1.0, 0.0, 0.0]) for rotation in samples]
    else:
        boresights = samples.apply([1.0, 0.0, 0.0]).tolist()
    pan_deg, tilt_deg = [], []
    previous = START[0]
    for x, y, z in boresights:
        pan = math.degrees(math.atan2(y, x))
        pan += 360.0 * round((previous - pan) / 360.0)
        tilt = math.degrees(math.atan2(z, math.hypot(x, y)))
        pan_deg.append(pan)
        tilt_deg.append(tilt)
        previous = pan
    return time.perf_counter() - begin


def typical_move_times(repeats: int = 300) -> list[float]:
    times = []
    for _ in range(repeats):
        begin = time.perf_counter()
        plan_move(DEFAULT_HEAD, 0.0, 0.0, JointTarget(90.0, 30.0), speed_dps=45.0, accel_dps2=180.0, rate_hz=200.0)
        times.append(time.perf_counter() - begin)
    return times


def main() -> None:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()   # --help, nothing to set
    pantilt_bulk()  # warm-up (imports, caches)
    bulk = [pantilt_bulk() for _ in range(3)]
    bulk_s = statistics.median(s for s, _ in bulk)
    n = bulk[0][1]
    ours = n / bulk_s
    alt_s = statistics.median(alternative(N_ALTERNATIVE) for _ in range(3))
    theirs = N_ALTERNATIVE / alt_s
    naive_n = N_ALTERNATIVE // 10
    naive = naive_n / alternative(naive_n, per_sample_rotation=True)
    print(f"pantilt: planned + mapped {n} samples in {bulk_s:.3f} s: {ours:,.0f} samples/s (median of 3)")
    print(f"alternative, scipy Slerp + boresights vectorised, per-sample Python pan/tilt loop: "
          f"{theirs:,.0f} samples/s (measured on {N_ALTERNATIVE} samples, median of 3; extrapolated to "
          f"{N_SAMPLES}: {N_SAMPLES / theirs:.1f} s)")
    print(f"naive alternative, one scipy Rotation.apply per sample too: {naive:,.0f} samples/s "
          f"(measured on {naive_n} samples; extrapolated to {N_SAMPLES}: {N_SAMPLES / naive:.0f} s)")
    print(f"ratio pantilt / alternative: {ours / theirs:.1f}x (target >= 3x); vs the naive one {ours / naive:.0f}x")
    times = typical_move_times()
    plan = plan_move(DEFAULT_HEAD, 0.0, 0.0, JointTarget(90.0, 30.0), speed_dps=45.0, accel_dps2=180.0, rate_hz=200.0)
    print(f"one typical move (pan 0 -> 90, tilt 0 -> 30 deg, 45 deg/s, 180 deg/s^2, 200 Hz, {plan.n_samples} samples): "
          f"median {statistics.median(times) * 1e3:.2f} ms, p90 {sorted(times)[int(0.9 * len(times))] * 1e3:.2f} ms "
          f"over {len(times)} runs (target < 0.4 ms)")
    zenith = []
    for _ in range(20):
        begin = time.perf_counter()
        plan_move(DEFAULT_HEAD, 0.0, 45.0, JointTarget(180.0, 45.0), speed_dps=45.0, accel_dps2=180.0, rate_hz=200.0)
        zenith.append(time.perf_counter() - begin)
    print(f"one move over the zenith (slowed, retimed): median {statistics.median(zenith) * 1e3:.1f} ms over 20 runs "
          f"(target < 10 ms)")


if __name__ == "__main__":
    main()
