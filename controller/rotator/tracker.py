"""Smooth tracking from sparse position steps (gpredict's `P` once a second or so). Pure: the
caller passes the time.

A tracking client sends where the satellite is now, every 0.5-2 s or only when the rotator is
more than its tolerance (5 deg) away. Going to each step and stopping there makes the head lag
and start-stop. Instead the rate of the target is estimated from successive steps and fed
forward: the head moves on with it between steps (the live session moves the setpoint along).

Feed-forward starts only after two successive intervals agree on the rate (three steps), so a
person sending a few `P`s by hand is never carried past the last one; and it snaps back to plain
retargeting (go there, stop there) when the steps become irregular: a burst (closer than
MIN_INTERVAL_S), a long silence (more than MAX_INTERVAL_S), a jump (a joint step over
MAX_STEP_DEG, a new target), a rate beyond the joint's limit or one that disagrees with the last.
The setpoint is never carried on for ever: it stops HORIZON_INTERVALS intervals after the last
step (between MIN_HORIZON_S and MAX_HORIZON_S), the way a satellite pass ends without a last `P`.
"""
from __future__ import annotations

from dataclasses import dataclass

MIN_INTERVAL_S = 0.2
MAX_INTERVAL_S = 60.0
MAX_STEP_DEG = 30.0
RATE_SHARE_OF_LIMIT = 0.9          # a target rate beyond this share of a joint's speed limit is no satellite
RATE_AGREEMENT = 0.5               # successive rates agree within this share of the larger ...
RATE_SLACK_DPS = 0.1               # ... plus this (slow axes: rounding of `P %.2f`) ...
MAX_RATE_CHANGE = 8.0              # ... or keep their sense and change by at most this factor (pan near the zenith)
HORIZON_INTERVALS = 10.0          # a client that tracks well sends fewer steps (gpredict: only when off)
MIN_HORIZON_S = 30.0
MAX_HORIZON_S = 120.0


@dataclass(frozen=True)
class Step:
    """What to send for one accepted position step: the joint target, its rates, until when."""

    pan_deg: float
    tilt_deg: float
    pan_rate_dps: float = 0.0
    tilt_rate_dps: float = 0.0
    until_s: float | None = None      # the feed-forward ends then (None: no feed-forward)

    @property
    def moving(self) -> bool:
        return self.pan_rate_dps != 0.0 or self.tilt_rate_dps != 0.0


class RateTracker:
    """Turns position steps of one client into targets with feed-forward rates."""

    def __init__(self, max_rate_dps: tuple[float, float], *, feed_forward: bool = True):
        self.max_rate_dps = max_rate_dps
        self.feed_forward = feed_forward
        self.reset()

    def reset(self) -> None:
        """Forget the history (a stop, a park, a jog, another client's command)."""
        self._last: tuple[float, float, float] | None = None      # (t_s, pan_deg, tilt_deg)
        self._rate: tuple[float, float] | None = None             # the last interval's rate

    def step(self, t_s: float, pan_deg: float, tilt_deg: float) -> Step:
        last, previous_rate = self._last, self._rate
        self._last = (t_s, pan_deg, tilt_deg)
        self._rate = None
        if last is None or not self.feed_forward:
            return Step(pan_deg, tilt_deg)
        interval_s = t_s - last[0]
        steps = (pan_deg - last[1], tilt_deg - last[2])
        if not MIN_INTERVAL_S <= interval_s <= MAX_INTERVAL_S or max(abs(s) for s in steps) > MAX_STEP_DEG:
            return Step(pan_deg, tilt_deg)
        rate = (steps[0] / interval_s, steps[1] / interval_s)
        if any(abs(r) > RATE_SHARE_OF_LIMIT * limit for r, limit in zip(rate, self.max_rate_dps)):
            return Step(pan_deg, tilt_deg)
        self._rate = rate
        if previous_rate is None or not _agree(rate, previous_rate):
            return Step(pan_deg, tilt_deg)
        horizon_s = min(max(HORIZON_INTERVALS * interval_s, MIN_HORIZON_S), MAX_HORIZON_S)
        return Step(pan_deg, tilt_deg, rate[0], rate[1], t_s + horizon_s)


def _agree(rate: tuple[float, float], previous: tuple[float, float]) -> bool:
    return all(_agree_axis(r, p) for r, p in zip(rate, previous))


def _agree_axis(rate: float, previous: float) -> bool:
    if abs(rate - previous) <= RATE_AGREEMENT * max(abs(rate), abs(previous)) + RATE_SLACK_DPS:
        return True
    # a target speeding up or slowing down in one sense (pan under a pass near the zenith)
    return rate * previous > 0 and max(abs(rate), abs(previous)) <= MAX_RATE_CHANGE * min(abs(rate), abs(previous))
