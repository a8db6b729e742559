"""`pantilt track TARGET` on a bus: a live session (`head.follow()`) given the target as a provider
(`live.track(SkyProvider)`: the pose and rates every tick), until `--until`/`--duration` of sky
time has passed or a stop signal; then the head comes to rest, and the trace gets its `utc_s`."""
from __future__ import annotations

import math
import time

from .common import simulated_note, warner

REFRESH_S = 0.1


def track_live(head_config, target, args, start_s: float, end_s: float | None) -> int:
    from ...live.sky_provider import SkyProvider
    from ...runtime.head import Head
    from ...sky.trace_utc import add_utc_column
    from ...sky.utc import iso

    if simulated_note(head_config):
        print(simulated_note(head_config), flush=True)
    warn = warner("track")
    head = Head(head_config, warn=warn, handle_signals=True)
    tie = None
    try:
        with head.follow(rate_hz=args.rate, trace=args.trace) as live:
            provider = SkyProvider(head_config, target, start_utc_s=start_s, time_scale=args.time_scale,
                                   refraction=args.refraction, start_pan_deg=live.state().pan_deg)
            live.track(provider)
            tie = _watch(live, provider, end_s, iso)
            live.stop()
            live.wait_settled(head_config.motion.settle_timeout_s)
            state = live.state()
    finally:
        head.close()
    if args.trace and tie is not None:
        add_utc_column(args.trace, provider.utc_at, *tie)
    until = provider.utc_at(state.monotonic_s) if math.isfinite(state.monotonic_s) else end_s
    print(f"tracked {target.name} until {iso(until or start_s)}; at rest at pan {state.pan_deg:.2f} deg, "
          f"tilt {state.tilt_deg:.2f} deg")
    return 0


def _watch(live, provider, end_s: float | None, iso) -> tuple[float, float] | None:
    """Until the end of the window (sky time) or the session ends; says when the head starts to
    wait at a rise point and when it starts to track. Returns one tick's (t_s, monotonic_s)."""
    tie, waiting = None, None
    while live.running:
        state = live.state()
        if tie is None and provider.origin_now_s is not None and state.ticks > 0:
            tie = (state.t_s, state.monotonic_s)
        aim = provider.last
        if aim is not None and aim.waiting != waiting:
            waiting = aim.waiting
            if waiting:
                rise = f"rises {iso(aim.rise_utc_s)}" if aim.rise_utc_s else "does not rise in the next days"
                print(f"{provider.target.name} is below the horizon or the tilt limit: {rise}; waiting at "
                      f"pan {aim.joints.pan_deg:.2f} deg, tilt {aim.joints.tilt_deg:.2f} deg", flush=True)
            else:
                print(f"tracking {provider.target.name}: az {aim.sky.az_deg:.2f}, el {aim.sky.el_deg:.2f} deg",
                      flush=True)
        if end_s is not None and provider.origin_now_s is not None and provider.utc_at(live.now_s()) >= end_s:
            break
        time.sleep(REFRESH_S)
    return tie
