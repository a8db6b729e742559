"""pantilt rotctld: tracking a satellite from gpredict-style sparse steps, and `p` round trips.

1. A real ISS pass (SGP4 from a TLE, `pip install sgp4`), sent the way gpredict sends it: every
   cycle (1 s of pass time) the client reads `p` and sends `P %.2f %.2f` only when the head is
   more than the tolerance (5 deg) from the satellite. Run twice over the same server code:
   `--track smooth` (rate estimated from the steps, fed forward) and `--track plain` (go to each
   step, stop there). Printed: the boresight error to the true satellite direction over the pass
   after acquisition (median, p95, max), the `P`s sent, and the stops between steps (the head at
   rest, both joints' commanded speed zero, between the first step after acquisition and the last).
   The pass is time-compressed (--speedup, default 4: a 4-minute stretch of the pass in 60 s);
   the head runs at its configured limits (45 deg/s moves, 180 deg/s joints).
2. `p` round trips on loopback while the head moves (p50/p99; goal p99 <= 2 ms).

Run: .venv/bin/python benchmarks/rotctld.py [--speedup 4] [--minutes 4]
"""
from __future__ import annotations

import argparse
import contextlib
import dataclasses
import math
import socket
import statistics
import sys
import threading
import time
from datetime import datetime, timedelta, timezone

import numpy as np

from pantilt.controller import Head
from pantilt.controller.geometry import kinematics as kin
from pantilt.controller.rotator.server import RotctldServer
from pantilt.controller.rotator.service import RotatorService
from pantilt.controller.service import HeadService
from pantilt.controller.settings.head_file import load_default_config
from pantilt.controller.settings.model import RotatorConfig

# ISS (ZARYA), a real element set (epoch 2024-01-15); any well-formed TLE works.
TLE = ("1 25544U 98067A   24015.54791667  .00016717  00000-0  30126-3 0  9990",
       "2 25544  51.6416 339.2570 0003657  81.2345  40.9560 15.49580156434562")
OBSERVER_LAT_DEG, OBSERVER_LON_DEG, OBSERVER_ALT_KM = 48.85, 2.35, 0.05    # Paris
TOLERANCE_DEG = 5.0        # gpredict's default
CYCLE_S = 1.0              # gpredict's rotator cycle (pass time)
ACQUIRED_DEG = 2.0


def satellite_azel(when: datetime) -> tuple[float, float]:
    """Topocentric (azimuth from north clockwise, elevation), deg, of the TLE's satellite."""
    from sgp4.api import Satrec, jday

    sat = _satellite(Satrec)
    jd, fr = jday(when.year, when.month, when.day, when.hour, when.minute, when.second + when.microsecond / 1e6)
    error, r_teme, _ = sat.sgp4(jd, fr)
    if error:
        raise RuntimeError(f"sgp4 error {error}")
    gmst = _gmst_rad(jd + fr)
    c, s = math.cos(gmst), math.sin(gmst)
    x, y, z = r_teme
    ecef = np.array([c * x + s * y, -s * x + c * y, z])           # TEME -> ECEF (polar motion ignored)
    lat, lon = math.radians(OBSERVER_LAT_DEG), math.radians(OBSERVER_LON_DEG)
    a, f = 6378.137, 1 / 298.257223563
    e2 = f * (2 - f)
    n = a / math.sqrt(1 - e2 * math.sin(lat) ** 2)
    site = np.array([(n + OBSERVER_ALT_KM) * math.cos(lat) * math.cos(lon),
                     (n + OBSERVER_ALT_KM) * math.cos(lat) * math.sin(lon),
                     (n * (1 - e2) + OBSERVER_ALT_KM) * math.sin(lat)])
    d = ecef - site
    east = np.array([-math.sin(lon), math.cos(lon), 0.0])
    north = np.array([-math.sin(lat) * math.cos(lon), -math.sin(lat) * math.sin(lon), math.cos(lat)])
    up = np.array([math.cos(lat) * math.cos(lon), math.cos(lat) * math.sin(lon), math.sin(lat)])
    e, nn, u = d @ east, d @ north, d @ up
    return math.degrees(math.atan2(e, nn)) % 360.0, math.degrees(math.atan2(u, math.hypot(e, nn)))


_SAT = None


def _satellite(satrec):
    global _SAT
    if _SAT is None:
        _SAT = satrec.twoline2rv(*TLE)
    return _SAT


def _gmst_rad(jd_ut1: float) -> float:
    t = (jd_ut1 - 2451545.0) / 36525.0
    seconds = 67310.54841 + (876600.0 * 3600 + 8640184.812866) * t + 0.093104 * t * t - 6.2e-6 * t ** 3
    return math.radians((seconds % 86400.0) / 240.0)


def highest_pass(start: datetime) -> tuple[datetime, datetime]:
    """(rise, set) of the highest pass above 10 deg in the day after `start`."""
    best, rise, peak = None, None, -90.0
    t = start
    while t < start + timedelta(days=1):
        el = satellite_azel(t)[1]
        if el > 10.0 and rise is None:
            rise, peak = t, el
        elif el > 10.0:
            peak = max(peak, el)
        elif rise is not None:
            if best is None or peak > best[2]:
                best = (rise, t, peak)
            rise = None
        t += timedelta(seconds=20)
    assert best is not None, "no pass in a day"
    return best[0], best[1]


@contextlib.contextmanager
def served(config, **options):
    """(a rotctld server on 127.0.0.1, a free port, serving in a thread; the head's live session), as
    `pantilt rotctld` serves it: a `HeadService` over the opened head, the session kept while served."""
    with Head.open(config) as head:
        service = HeadService(config, head=head, restart=False)
        live = service.start()
        try:
            server = RotctldServer(RotatorService(config, service, **options), "127.0.0.1", 0)
            thread = threading.Thread(target=server.serve, kwargs={"keep_going": lambda: service.running}, daemon=True)
            thread.start()
            try:
                yield server, live
            finally:
                server.shutdown()
                thread.join(10)
                server.close()
        finally:
            service.close()


def direction(az_deg: float, el_deg: float) -> np.ndarray:
    return kin.boresight(-az_deg, el_deg)         # north at pan 0 here: pan = -az


def track(mode: str, rise: datetime, set_: datetime, speedup: float, minutes: float) -> dict:
    peak_time = max((rise + timedelta(seconds=s) for s in range(0, int((set_ - rise).total_seconds()), 5)),
                    key=lambda t: satellite_azel(t)[1])
    start = max(rise, peak_time - timedelta(minutes=minutes / 2))
    end = min(set_, peak_time + timedelta(minutes=minutes / 2))
    az_peak = satellite_azel(peak_time)[0]
    # the head's seam (pan +-180) opposite the pass: the middle of the pass is pan 0
    config = dataclasses.replace(load_default_config(), rotator=RotatorConfig(north_pan_deg=_wrap180(az_peak)))
    north = config.rotator.north_pan_deg
    with served(config, feed_forward=mode == "smooth") as (server, live):
        client = socket.create_connection(server.address)
        reader = client.makefile("rb")

        def ask(line: str, n: int) -> list[str]:
            client.sendall(line.encode() + b"\n")
            return [reader.readline().decode().strip() for _ in range(n)]

        wall0 = time.monotonic()
        pass_s = (end - start).total_seconds()
        next_cycle = 0.0
        errors, steps, stops = [], 0, 0
        acquired_at = None
        was_moving = True
        first_step_after_acquisition = None
        while True:
            t_pass = (time.monotonic() - wall0) * speedup
            if t_pass > pass_s:
                break
            now = start + timedelta(seconds=t_pass)
            sat_az, sat_el = satellite_azel(now)
            if t_pass >= next_cycle:                      # gpredict's cycle
                next_cycle += CYCLE_S
                rot_az, rot_el = (float(v) for v in ask("p", 2))
                if _angle_gap(rot_az, sat_az) > TOLERANCE_DEG or abs(rot_el - sat_el) > TOLERANCE_DEG:
                    assert ask(f"P {sat_az:.2f} {sat_el:.2f}", 1) == ["RPRT 0"]
                    steps += 1
                    if acquired_at is not None and first_step_after_acquisition is None:
                        first_step_after_acquisition = t_pass
            state = live.state()
            pointing = kin.boresight(state.pan_deg, state.tilt_deg)
            truth = kin.boresight(north - sat_az, sat_el)
            error_deg = math.degrees(math.acos(min(1.0, float(np.dot(pointing, truth)))))
            if acquired_at is None and error_deg < ACQUIRED_DEG:
                acquired_at = t_pass
            if acquired_at is not None:
                errors.append(error_deg)
                moving = abs(state.pan_dps) > 1e-3 or abs(state.tilt_dps) > 1e-3
                if was_moving and not moving and first_step_after_acquisition is not None:
                    stops += 1
                was_moving = moving
            time.sleep(0.01)
        client.close()
    return {"mode": mode, "steps": steps, "stops": stops, "acquired_s": acquired_at,
            "median": statistics.median(errors), "p95": float(np.percentile(errors, 95)), "max": max(errors),
            "pass_s": pass_s, "max_el": satellite_azel(peak_time)[1]}


def _wrap180(angle: float) -> float:
    return (angle + 180.0) % 360.0 - 180.0


def _angle_gap(a: float, b: float) -> float:
    return abs(_wrap180(a - b))


def round_trips(n: int = 3000) -> tuple[float, float]:
    config = load_default_config()
    with served(config) as (server, live):
        client = socket.create_connection(server.address)
        client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        reader = client.makefile("rb")
        client.sendall(b"M 16 20\n")            # moving at 36 deg/s for the whole measurement
        reader.readline()
        rtts = []
        for _ in range(n):
            t0 = time.perf_counter()
            client.sendall(b"p\n")
            reader.readline()
            reader.readline()
            rtts.append(time.perf_counter() - t0)
        assert live.state().mode == "jog"
        client.sendall(b"S\n")
        reader.readline()
        client.close()
    rtts_ms = np.array(rtts) * 1e3
    return float(np.percentile(rtts_ms, 50)), float(np.percentile(rtts_ms, 99))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speedup", type=float, default=4.0, help="pass time / wall time (default 4)")
    parser.add_argument("--minutes", type=float, default=4.0, help="pass minutes around the peak (default 4)")
    args = parser.parse_args()
    try:
        import sgp4  # noqa: F401
    except ImportError:
        print("benchmarks/rotctld.py needs sgp4: .venv/bin/pip install sgp4", file=sys.stderr)
        return 2
    epoch = datetime(2024, 1, 15, 13, 0, tzinfo=timezone.utc)
    rise, set_ = highest_pass(epoch)
    print(f"ISS pass over Paris {rise:%Y-%m-%d %H:%M:%S}..{set_:%H:%M:%S} UTC; {args.minutes:g} min around the "
          f"peak at {args.speedup:g}x; gpredict-style: every {CYCLE_S:g} s, P when more than {TOLERANCE_DEG:g} deg off")
    for mode in ("smooth", "plain"):
        r = track(mode, rise, set_, args.speedup, args.minutes)
        print(f"  --track {mode:<6}: boresight error median {r['median']:.2f} deg, p95 {r['p95']:.2f}, max "
              f"{r['max']:.2f} (after acquisition at {r['acquired_s']:.1f} s; peak elevation {r['max_el']:.1f} deg); "
              f"{r['steps']} P sent; {r['stops']} stops between steps")
    runs = [round_trips() for _ in range(3)]       # 3 x 3000: the tail depends on what else the machine runs
    print("p round trip on loopback while moving (3 runs of 3000): p50 "
          + ", ".join(f"{p50:.3f}" for p50, _ in runs) + " ms; p99 " + ", ".join(f"{p99:.3f}" for _, p99 in runs)
          + " ms (goal p99 <= 2 ms)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
