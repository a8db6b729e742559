"""A servo's positions in the setup's terms, from the model registry (`dynamixel.models.units_of`):
ticks per degree, the position range, and whether a reading wraps round at the encoder's seam.

X-series and MX: 4096 ticks a turn (0..4095, a reading wraps); AX-12A/18A: 0..1023 over 300 deg
(no wrap: the last 60 deg of a turn read nothing useful)."""
from __future__ import annotations

import functools
from dataclasses import dataclass

from pantilt.dynamixel.models import units_of

GENERIC_MODEL = "XM430-W350"       # a servo not named yet (colliding replies): X-series ticks


@dataclass(frozen=True)
class Scale:
    ticks_per_deg: float
    min_ticks: int
    max_ticks: int
    wraps: bool                    # the range is a full turn: 0 follows max_ticks

    @property
    def ticks_per_turn(self) -> int:
        return self.max_ticks - self.min_ticks + 1


@functools.lru_cache(maxsize=None)
def scale_of(model: str | None) -> Scale:
    units = units_of(model or GENERIC_MODEL)
    count = units.max_ticks - units.min_ticks + 1
    return Scale(units.ticks_per_deg, units.min_ticks, units.max_ticks,
                 abs(count / units.ticks_per_deg - 360.0) < 1.0)


def turned_deg(before_ticks: int, after_ticks: int, model: str | None = None) -> float:
    """How far a horn turned, deg; on a full-turn encoder the short way round (a reading wraps)."""
    scale = scale_of(model)
    delta = after_ticks - before_ticks
    if scale.wraps:
        half = scale.ticks_per_turn // 2
        delta = (delta + half) % scale.ticks_per_turn - half
    return delta / scale.ticks_per_deg
