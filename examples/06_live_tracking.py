"""Track a target that moves: a live session, fed a new target every 20 ms.

The target circles the head at 20 deg/s on a great circle tilted 30 deg to the horizon. Without its
rate the head follows a little behind; with the rate fed forward (`omega_dps`, the target
direction's angular velocity) it stays on the target. Prints the median pointing error of each run.
"""
import math
import statistics
import sys
import time

from pantilt.controller import Head

config = sys.argv[1] if len(sys.argv) > 1 else None    # a head config YAML; None: the packaged one
RATE_DPS = 20.0
AXIS = (-math.sin(math.radians(30)), 0.0, math.cos(math.radians(30)))   # the circle's axis


def target_direction(t_s: float) -> tuple[float, float, float]:
    """The target's direction at t_s: (1, 0, 0) turned about AXIS by RATE_DPS * t_s."""
    a = math.radians(RATE_DPS * t_s)
    kx, ky, kz = AXIS
    # Rodrigues' formula for v = (1, 0, 0)
    k_dot_v = kx
    cross = (0.0, kz, -ky)
    return tuple(math.cos(a) * v + math.sin(a) * c + (1 - math.cos(a)) * k_dot_v * k
                 for v, c, k in zip((1.0, 0.0, 0.0), cross, AXIS))


def pointing_error_deg(pan_deg: float, tilt_deg: float, direction) -> float:
    p, t = math.radians(pan_deg), math.radians(tilt_deg)
    boresight = (math.cos(t) * math.cos(p), math.cos(t) * math.sin(p), math.sin(t))
    cosine = sum(a * b for a, b in zip(boresight, direction))
    return math.degrees(math.acos(max(-1.0, min(1.0, cosine))))


with Head.open(config) as head:
    for feed_forward in (False, True):
        with head.follow() as live:
            live.look_at(*target_direction(0.0))
            live.wait_settled(timeout_s=10)
            omega = tuple(RATE_DPS * k for k in AXIS) if feed_forward else None
            errors = []
            start_s = time.monotonic()
            while (t_s := time.monotonic() - start_s) < 4.0:
                live.look_at(*target_direction(t_s), omega_dps=omega)
                state = live.state()
                if t_s > 2.0:   # steady state: the commanded pointing against the target at that tick
                    target_then = target_direction(state.monotonic_s - start_s)
                    errors.append(pointing_error_deg(state.pan_cmd_deg, state.tilt_cmd_deg, target_then))
                time.sleep(0.02)
        label = "with the target rate" if feed_forward else "without the rate  "
        print(f"{label}: median pointing error {statistics.median(errors):.3f} deg")
