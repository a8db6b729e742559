"""pantilt track: the boresight error over an ISS pass with the target computed every tick (its rate
fed forward), side by side with the same pass through `pantilt rotctld` fed gpredict-style steps.

The pass, the window (`--minutes` around the peak), the time compression (`--speedup`) and the
head (the packaged one, its seam opposite the pass) are benchmarks/rotctld.py's, and so is the
way the error is sampled: every 10 ms, the read-back pose (`live.state()`) against the true
direction (SGP4) at that moment. The track run starts with the head resting on the window's first
direction (as it waits at a rise point), so it needs no acquisition; rotctld's figures count
from its acquisition (2 deg). The track run is also measured against the direction at the moment
of each reading (the tick's own time), which removes the up-to-a-tick age of the state.
"Outside the keyhole" leaves out elevations above KEYHOLE_EL_DEG. Goal: median < 0.05 deg, max
< 0.2 deg outside the keyhole.

Run: .venv/bin/python benchmarks/sky.py [--speedup 4] [--minutes 4] [--no-rotctld]
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from datetime import datetime, timezone

import numpy as np
import rotctld as rotctld_bench  # benchmarks/rotctld.py: the pass and the gpredict-style client

from pantilt.controller import Head
from pantilt.controller.geometry import kinematics as kin
from pantilt.controller.live.sky_provider import SkyProvider
from pantilt.controller.settings.head_file import load_default_config
from pantilt.controller.settings.model import RotatorConfig, SiteConfig
from pantilt.controller.sky.satellite import SatelliteTarget

KEYHOLE_EL_DEG = 85.0
SAMPLE_S = 0.01


def _error_deg(pan_deg: float, tilt_deg: float, north_pan_deg: float, when: datetime) -> tuple[float, float]:
    sat_az, sat_el = rotctld_bench.satellite_azel(when)
    pointing = kin.boresight(pan_deg, tilt_deg)
    truth = kin.boresight(north_pan_deg - sat_az, sat_el)
    return math.degrees(math.acos(min(1.0, float(np.dot(pointing, truth))))), sat_el


def track_pass(rise: datetime, set_: datetime, speedup: float, minutes: float) -> dict:
    from sgp4.api import Satrec

    start, end, peak = rotctld_bench_window(rise, set_, minutes)
    north = rotctld_bench._wrap180(rotctld_bench.satellite_azel(peak)[0])
    lat, lon, height_km = rotctld_bench.OBSERVER_LAT_DEG, rotctld_bench.OBSERVER_LON_DEG, rotctld_bench.OBSERVER_ALT_KM
    config = dataclasses.replace(load_default_config(), rotator=RotatorConfig(north_pan_deg=north),
                                 site=SiteConfig(lat, lon, height_km * 1000.0))
    target = SatelliteTarget("ISS", Satrec.twoline2rv(*rotctld_bench.TLE))
    sampled, at_tick = [], []
    with Head.open(config) as head, head.follow() as live:
        provider = SkyProvider(config, target, start_utc_s=start.timestamp(), time_scale=speedup,
                               start_pan_deg=live.state().pan_deg)
        first = provider.aimer.step(start.timestamp(), 0.0).joints    # waiting there, as before a pass
        live.target(first.pan_deg, first.tilt_deg)
        live.wait_settled(30.0)
        live.track(provider)
        while True:
            now_s = live.now_s()
            if provider.origin_now_s is None:
                time.sleep(SAMPLE_S)
                continue
            utc_s = provider.utc_at(now_s)
            if utc_s > end.timestamp():
                break
            state = live.state()
            sampled.append(_error_deg(state.pan_deg, state.tilt_deg, north, _when(utc_s)))
            at_tick.append(_error_deg(state.pan_deg, state.tilt_deg, north, _when(provider.utc_at(state.monotonic_s))))
            time.sleep(SAMPLE_S)
        live.stop()
    return {"sampled": _figures(sampled), "at_tick": _figures(at_tick), "max_el": rotctld_bench.satellite_azel(peak)[1],
            "pass_s": (end - start).total_seconds()}


def rotctld_bench_window(rise: datetime, set_: datetime, minutes: float) -> tuple[datetime, datetime, datetime]:
    """benchmarks/rotctld.py's window: `minutes` around the peak, within the pass."""
    from datetime import timedelta

    peak = max((rise + timedelta(seconds=s) for s in range(0, int((set_ - rise).total_seconds()), 5)),
               key=lambda t: rotctld_bench.satellite_azel(t)[1])
    return max(rise, peak - timedelta(minutes=minutes / 2)), min(set_, peak + timedelta(minutes=minutes / 2)), peak


def _when(utc_s: float) -> datetime:
    return datetime.fromtimestamp(utc_s, timezone.utc)


def _figures(samples: list[tuple[float, float]]) -> dict:
    errors = np.array([e for e, _ in samples])
    outside = np.array([e for e, el in samples if el < KEYHOLE_EL_DEG])
    return {"median": float(np.median(errors)), "max": float(errors.max()), "n": len(errors),
            "median_out": float(np.median(outside)), "max_out": float(outside.max())}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speedup", type=float, default=4.0, help="pass time / wall time (default 4)")
    parser.add_argument("--minutes", type=float, default=4.0, help="pass minutes around the peak (default 4)")
    parser.add_argument("--no-rotctld", action="store_true", help="only the track run")
    args = parser.parse_args()
    try:
        import ephem  # noqa: F401
        import sgp4  # noqa: F401
    except ImportError:
        print("benchmarks/sky.py needs pantilt[sky]: .venv/bin/pip install -e '.[sky]'", file=sys.stderr)
        return 2
    rise, set_ = rotctld_bench.highest_pass(datetime(2024, 1, 15, 13, 0, tzinfo=timezone.utc))
    print(f"ISS pass over Paris {rise:%Y-%m-%d %H:%M:%S}..{set_:%H:%M:%S} UTC; {args.minutes:g} min around the "
          f"peak at {args.speedup:g}x; error = read-back boresight to the true direction, sampled every "
          f"{SAMPLE_S * 1e3:g} ms; 'outside the keyhole': elevation below {KEYHOLE_EL_DEG:g} deg")
    r = track_pass(rise, set_, args.speedup, args.minutes)
    for label, f in (("as sampled", r["sampled"]), ("at the tick", r["at_tick"])):
        print(f"  pantilt track ({label}): median {f['median']:.3f} deg, max {f['max']:.3f}; outside the keyhole "
              f"median {f['median_out']:.3f}, max {f['max_out']:.3f} ({f['n']} samples; peak el {r['max_el']:.1f} deg)")
    if not args.no_rotctld:
        for mode in ("smooth", "plain"):
            s = rotctld_bench.track(mode, rise, set_, args.speedup, args.minutes)
            print(f"  pantilt rotctld --track {mode:<6} (gpredict steps): median {s['median']:.3f} deg, p95 "
                  f"{s['p95']:.3f}, max {s['max']:.3f}; {s['steps']} P sent")
    print("goal: median < 0.05 deg, max < 0.2 deg outside the keyhole (track, as sampled)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
