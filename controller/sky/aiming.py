"""Aiming at a moving sky target step by step, as the head can follow it. Pure.

`Aimer.step(utc_s, dt_s)` gives the joint aim for the target at `utc_s`: the branch (normal or
over the top) chosen against a model of the head's pan that moves at most at the pan joint's
limit, so on a pass near the zenith (the keyhole) the flip is taken where the lagging pan is
nearer the flipped solution. Below the horizon or the tilt limit it aims at the next rise (found
by a scan of SCAN_STEP_S, refined to RISE_TOLERANCE_S) with zero rate: the head waits there.
The scan can be spread over many calls (`scan_budget`: directions per call, for the live loop,
whose tick must stay short): until it ends, `step` returns None (keep the last command).
Used by the live provider (live/sky_provider.py), the pass plan (sky/pass_plan.py) and the
sequence step (sequence/track_step.py).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .direction import SkyDirection, direction_at
from .mount import JointAim, SkyMount
from .observer import Observer
from .refraction import apparent_el_deg
from .satellite import SatelliteTarget
from .targets import SkyTarget

RISE_TOLERANCE_S = 0.5
SATELLITE_SCAN = (10.0, 2 * 86400.0)     # (step, how far ahead), s: a LEO pass lasts minutes
BODY_SCAN = (300.0, 40 * 86400.0)        # the Moon rises every ~25 h; a star at least daily (or never)


@dataclass(frozen=True)
class Aim:
    sky: SkyDirection
    joints: JointAim
    waiting: bool            # below the horizon or the tilt limit: at the rise point (or the last one)
    rise_utc_s: float | None = None


class Aimer:
    def __init__(self, target: SkyTarget, observer: Observer, mount: SkyMount, *, refraction: bool = False,
                 start_pan_deg: float = 0.0, time_scale: float = 1.0):
        self.time_scale = time_scale        # UTC seconds per second of the head's motion
        self.target, self.observer, self.mount, self.refraction = target, observer, mount, refraction
        self.model_pan_deg = start_pan_deg
        self.flipped = False
        self._rise: tuple[float, JointAim] | None = None
        self._never_until_s = -math.inf
        self._scanning: tuple[float, int] | None = None     # (from utc_s, steps done) of a scan under way
        self._scan = SATELLITE_SCAN if isinstance(target, SatelliteTarget) else BODY_SCAN

    def direction(self, utc_s: float) -> SkyDirection:
        return direction_at(self.target, self.observer, utc_s, self.refraction)

    def step(self, utc_s: float, dt_s: float, scan_budget: int | None = None) -> Aim | None:
        """The aim at `utc_s`, `dt_s` (UTC) after the last step; None while a rise scan limited to
        `scan_budget` directions a call is under way (None: no limit, never None)."""
        sky = self.direction(utc_s)
        joints = self.mount.best_aim(sky, self.model_pan_deg, self.flipped)
        if joints is not None:
            self._rise, self._scanning = None, None
            self.flipped = joints.flipped
            self._follow(joints.pan_deg, dt_s)
            return Aim(sky, joints, False)
        if (self._rise is None or self._rise[0] < utc_s) and utc_s >= self._never_until_s:
            if not self._scan_for_rise(utc_s, scan_budget):
                return None
        if self._rise is None:     # never up within the scan: hold the last aim (the present pan)
            still = JointAim(self.model_pan_deg, max(self.mount.lowest_el_deg(), 0.0), 0.0, 0.0, False)
            return Aim(sky, still, True)
        rise_utc_s, rise_joints = self._rise
        self._follow(rise_joints.pan_deg, dt_s)
        return Aim(sky, rise_joints, True, rise_utc_s)

    def aim_at(self, utc_s: float) -> JointAim | None:
        """The joints for the target at `utc_s` (the branch as now), None when the head cannot point there."""
        return self.mount.best_aim(self.direction(utc_s), self.model_pan_deg, self.flipped)

    def _follow(self, pan_deg: float, dt_s: float) -> None:
        reach = self.mount.pan.max_velocity_dps * max(dt_s, 0.0) / self.time_scale
        self.model_pan_deg += max(-reach, min(reach, pan_deg - self.model_pan_deg))

    def _scan_for_rise(self, utc_s: float, budget: int | None) -> bool:
        """Scan on for the next rise (at most `budget` directions); False while it is not done.
        Done: `_rise` is the rise, or None with `_never_until_s` set (not up within the scan)."""
        step_s, ahead_s = self._scan
        start_s, done = self._scanning if self._scanning is not None else (utc_s, 0)
        total = int(ahead_s / step_s)
        limit = total if budget is None else min(total, done + max(budget, 1))
        for k in range(done + 1, limit + 1):
            if self._reachable(start_s + k * step_s):
                self._rise, self._scanning = self._refined_rise(start_s + (k - 1) * step_s, start_s + k * step_s), None
                return True
        if limit < total:
            self._scanning = (start_s, limit)
            return False
        self._rise, self._scanning, self._never_until_s = None, None, start_s + ahead_s
        return True

    def _refined_rise(self, low_s: float, high_s: float) -> tuple[float, JointAim]:
        while high_s - low_s > RISE_TOLERANCE_S:
            middle = (low_s + high_s) / 2.0
            low_s, high_s = (low_s, middle) if self._reachable(middle) else (middle, high_s)
        aim = self.aim_at(high_s)
        assert aim is not None, "the scan saw the target up here"
        return high_s, JointAim(aim.pan_deg, aim.tilt_deg, 0.0, 0.0, aim.flipped)

    def _reachable(self, utc_s: float) -> bool:
        """Whether the head can point at the target at `utc_s` (one direction, no rate: the scan's test)."""
        az, el = self.target.azel_deg(utc_s, self.observer)
        sky = SkyDirection(utc_s, az % 360.0, apparent_el_deg(el) if self.refraction else el, 0.0, 0.0)
        return self.mount.best_aim(sky, self.model_pan_deg, self.flipped) is not None


def boresight_angle_deg(pan_a: float, tilt_a: float, pan_b: float, tilt_b: float) -> float:
    """The angle between the boresights of two joint poses."""
    ta, tb, dp = math.radians(tilt_a), math.radians(tilt_b), math.radians(pan_a - pan_b)
    cos = math.sin(ta) * math.sin(tb) + math.cos(ta) * math.cos(tb) * math.cos(dp)
    return math.degrees(math.acos(max(-1.0, min(1.0, cos))))
