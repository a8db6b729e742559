"""`pantilt sky check`: where the Sun should be now against where the head points, to check the
`site:` and the `rotator:` convention (north_pan_deg) of a head. Pure: the caller reads the pose.

How to aim at the Sun without looking at it: fix a pin or a short tube along the boresight and
turn the head until the pin casts no shadow beside itself (the shadow falls on its own foot, the
tube's shadow is a full ring): the boresight then points at the Sun. The pan difference is then
the error of `rotator.north_pan_deg` (add it), the tilt difference the tilt zero's error.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..geometry.azimuth import RotatorFrame
from ..settings.model import HeadConfig
from . import bodies
from .aiming import boresight_angle_deg
from .direction import SkyDirection, direction_at
from .mount import SkyMount
from .observer import Observer
from .utc import iso

SHADOW_HOWTO = ("aim at the Sun by its shadow: fix a pin along the boresight and turn the head until the pin "
                "casts no shadow beside itself (never look at the Sun through the head's optics)")


@dataclass(frozen=True)
class SunCheck:
    sun: SkyDirection
    sun_pan_deg: float | None      # None: the head cannot point there (below the horizon, a limit)
    sun_tilt_deg: float | None
    head_pan_deg: float
    head_tilt_deg: float
    head_az_deg: float
    head_el_deg: float

    @property
    def error_deg(self) -> float | None:
        if self.sun_pan_deg is None or self.sun_tilt_deg is None:
            return None
        return boresight_angle_deg(self.head_pan_deg, self.head_tilt_deg, self.sun_pan_deg, self.sun_tilt_deg)


def sun_check(head: HeadConfig, utc_s: float, pan_deg: float, tilt_deg: float) -> SunCheck:
    assert head.site is not None
    sun = direction_at(bodies.sun(), Observer.of(head.site), utc_s)
    aim = SkyMount(head).best_aim(sun, pan_deg, flipped=tilt_deg > 90.0)
    az, el = RotatorFrame(head).azel(pan_deg, tilt_deg)
    return SunCheck(sun, None if aim is None else aim.pan_deg, None if aim is None else aim.tilt_deg,
                    pan_deg, tilt_deg, az, el)


def check_lines(head: HeadConfig, check: SunCheck) -> list[str]:
    site = head.site
    assert site is not None
    sun = check.sun
    lines = [f"site {site.latitude_deg:.5f} N, {site.longitude_deg:.5f} E, {site.height_m:g} m"
             + (f" ({head.where('site.latitude_deg')})" if head.source else ""),
             f"the Sun at {iso(sun.utc_s)}: az {sun.az_deg:.2f} deg, el {sun.el_deg:.2f} deg"]
    if check.sun_pan_deg is None or check.sun_tilt_deg is None:
        lines.append("  the head cannot point there now (below the horizon or beyond a joint limit)")
    else:
        lines.append(f"  as the head's joints: pan {check.sun_pan_deg:.2f} deg, tilt {check.sun_tilt_deg:.2f} deg")
    lines.append(f"the head points at pan {check.head_pan_deg:.2f} deg, tilt {check.head_tilt_deg:.2f} deg "
                 f"(read back): az {check.head_az_deg:.2f} deg, el {check.head_el_deg:.2f} deg")
    error = check.error_deg
    if error is not None and check.sun_pan_deg is not None and check.sun_tilt_deg is not None:
        d_pan = (check.sun_pan_deg - check.head_pan_deg + 180.0) % 360.0 - 180.0
        lines.append(f"  {error:.2f} deg from the Sun (pan {d_pan:+.2f} deg, tilt "
                     f"{check.sun_tilt_deg - check.head_tilt_deg:+.2f} deg to go)")
        lines.append(f"  when the head is aimed at the Sun, a pan difference is rotator.north_pan_deg's error: "
                     f"north_pan_deg {head.rotator.north_pan_deg - d_pan:.2f} would remove it")
    lines.append(SHADOW_HOWTO)
    return lines
