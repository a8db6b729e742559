"""A sky target as a live session's provider: `live.track(SkyProvider(head_config, target))`.

The loop calls it every tick with its clock (`now_s`); the first call fixes the clock's origin:
UTC there is `start_utc_s` (the present by default), and `time_scale` seconds of UTC pass per
loop second (1: real time; more compresses a pass for tests and benchmarks). It returns a
`TargetCommand`: the joint pose of the target now and its joint rates (per loop second) as the
feed-forward; near the zenith the pan rate can exceed the joint's limit, which the generator caps.
Below the horizon or the tilt limit it returns the rise pose at rest (the head waits there);
finding the rise is spread over ticks (SCAN_BUDGET directions each), None (keep the last
command) until it is found.
"""
from __future__ import annotations

import time

from ..motion.targets import JointTarget
from ..settings.model import HeadConfig
from ..sky.aiming import Aim, Aimer
from ..sky.elements import SkyError, elements_from_lines
from ..sky.mount import SkyMount
from ..sky.observer import Observer
from ..sky.satellite import SatelliteTarget
from ..sky.targets import SkyTarget, named_target
from .commands import CommandError, SkyCommand, TargetCommand

SCAN_BUDGET = 10        # directions a tick while looking for a rise (~0.25 ms; a star that never rises: ~12 s)


class SkyProvider:
    def __init__(self, head: HeadConfig, target: SkyTarget, *, start_utc_s: float | None = None,
                 time_scale: float = 1.0, refraction: bool = False, start_pan_deg: float = 0.0):
        if head.site is None:
            raise SkyError(f"no site: add `site: {{latitude_deg: ..., longitude_deg: ..., height_m: ...}}` to "
                           f"{head.source or 'the head configuration'} (see docs/sky.md)")
        if not time_scale > 0:
            raise SkyError(f"time scale {time_scale:g}: must be more than 0")
        self.target, self.time_scale = target, float(time_scale)
        self.aimer = Aimer(target, Observer.of(head.site), SkyMount(head), refraction=refraction,
                           start_pan_deg=start_pan_deg, time_scale=self.time_scale)
        self._start_utc_s = start_utc_s
        self.origin_now_s: float | None = None
        self._last_now_s: float | None = None
        self.last: Aim | None = None

    @property
    def start_utc_s(self) -> float:
        return time.time() if self._start_utc_s is None else self._start_utc_s

    def utc_at(self, now_s: float) -> float:
        """The UTC (Unix seconds) the loop clock's `now_s` stands for."""
        if self.origin_now_s is None:
            return self.start_utc_s
        return self._start_utc_s + (now_s - self.origin_now_s) * self.time_scale   # type: ignore[operator]

    def __call__(self, now_s: float) -> TargetCommand | None:
        if self.origin_now_s is None:
            self._start_utc_s, self.origin_now_s = self.start_utc_s, now_s
        dt_s = 0.0 if self._last_now_s is None else (now_s - self._last_now_s) * self.time_scale
        self._last_now_s = now_s
        aim = self.aimer.step(self.utc_at(now_s), dt_s, scan_budget=SCAN_BUDGET)
        if aim is None:          # looking for the next rise, a few directions a tick: keep the last command
            return None
        self.last = aim
        joints = aim.joints
        return TargetCommand(JointTarget(joints.pan_deg, joints.tilt_deg),
                             pan_rate_dps=joints.pan_rate_dps * self.time_scale,
                             tilt_rate_dps=joints.tilt_rate_dps * self.time_scale)


def provider_for_command(head: HeadConfig, command: SkyCommand, start_pan_deg: float) -> SkyProvider:
    """The provider a live `{"sky": ...}` or `{"tle": ..., "name": ...}` stands for, from now in real
    time; CommandError naming the field when the name, the lines or the site are not right."""
    try:
        if command.tle is not None:
            found = elements_from_lines(command.tle, command.name)
            target: SkyTarget = SatelliteTarget(command.name or found.name, found.satrec)
        else:
            assert command.sky is not None
            target = named_target(command.sky)
        return SkyProvider(head, target, start_pan_deg=start_pan_deg)
    except SkyError as err:
        raise CommandError(str(err)) from None
