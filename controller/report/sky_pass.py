"""A planned sky pass (`pantilt track --dry-run`) as text and as a plot: rise, culmination and set
with their directions and joint poses, the joint rates each stretch above the horizon needs, and
the keyholes (pan too slow near the zenith) with the flip or the lag there."""
from __future__ import annotations

import numpy as np

from ..sky.pass_plan import PassPlan, needed_pan_dps
from ..sky.utc import iso


def pass_lines(plan: PassPlan) -> list[str]:
    lines = [f"{plan.target}: {iso(plan.start_utc_s)} .. {iso(plan.end_utc_s)}"]
    up = plan.columns["up"] > 0.5
    if not up.any():
        rise = plan.events[0] if plan.events else None
        lines.append("  not above the horizon (or the tilt limit) in this window"
                     + ("; the head would wait at its rise point" if rise else ""))
        return lines
    lines.append(f"  {'event':<12} {'UTC':<20} {'az':>8} {'el':>7} {'pan':>8} {'tilt':>7}")
    if up[0]:
        lines.append(_row("(up at start)", plan, 0))
    for event in plan.events:
        lines.append(f"  {event.kind:<12} {iso(event.utc_s):<20} {event.az_deg:8.2f} {event.el_deg:7.2f} "
                     f"{event.pan_deg:8.2f} {event.tilt_deg:7.2f}")
    pan_rates = needed_pan_dps(plan.columns)[up]
    tilt_rates = np.abs(plan.columns["tilt_rate"][up])
    lines.append(f"  joint rates needed while up: pan up to {pan_rates.max():.4g} deg/s, tilt up to "
                 f"{tilt_rates.max():.4g} deg/s (pan limit {plan.pan_limit_dps:g} deg/s)")
    flipped = (plan.columns["flipped"] > 0.5) & up
    if flipped.any():
        first = int(np.flatnonzero(flipped)[0])
        lines.append(f"  over the top (the flip: tilt past 90 deg, pan half a turn round) from "
                     f"{iso(float(plan.columns['utc_s'][first]))}: pan needs no fast turn at the zenith")
    for hole in plan.keyholes:
        how = ("the flip over the top is used" if hole.flipped else "the flip is not needed" if plan.can_flip
               else "the tilt range does not reach past 90 deg: no flip")
        lines.append(f"  keyhole {iso(hole.start_utc_s)} .. {iso(hole.end_utc_s)}: pan needs "
                     f"{hole.needed_pan_dps:.4g} deg/s; {how}; the head lags up to {hole.max_lag_deg:.2f} deg "
                     f"at {iso(hole.lag_utc_s)} (az {hole.lag_az_deg:.1f}, el {hole.lag_el_deg:.1f})")
    if not plan.keyholes:
        lines.append("  no keyhole: the pan limit is enough all the way")
    for unwind in plan.unwinds:
        lines.append(f"  the pass crosses the pan range's seam at {iso(unwind.utc_s)} (az {unwind.az_deg:.1f}): "
                     "the head turns back a whole turn there; rotator.north_pan_deg 180 more or less moves the "
                     "seam elsewhere")
    return lines


def _row(label: str, plan: PassPlan, i: int) -> str:
    c = plan.columns
    return (f"  {label:<12} {iso(float(c['utc_s'][i])):<20} {c['az'][i]:8.2f} {c['el'][i]:7.2f} "
            f"{c['pan'][i]:8.2f} {c['tilt'][i]:7.2f}")


def plot_pass(plan: PassPlan, path: str) -> None:
    """The pass drawn as `move-to --dry-run --plot` draws a plan (angles, speeds, the sky chart),
    t in seconds from the window's start; only the stretches the head tracks (up)."""
    from .plot import plot_trace

    c = plan.columns
    columns = {"t": c["utc_s"] - plan.start_utc_s, "pan_cmd": c["pan"], "tilt_cmd": c["tilt"]}
    plot_trace(columns, path, title=f"pantilt track {plan.target} (planned, t from {iso(plan.start_utc_s)})")
