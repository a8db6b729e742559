"""Atmospheric refraction (`--refraction`): how much higher a target looks than it is. Pure.

Saemundsson's formula (Meeus, Astronomical Algorithms, 16.4) for 1010 hPa and 10 deg C: about
0.57 deg at the horizon, 0.016 deg at 45 deg, within ~0.01 deg of the true refraction above
5 deg (the weather changes it more than that). Below -1 deg the value at -1 deg is used.
"""
from __future__ import annotations

import math


def refraction_deg(true_el_deg: float) -> float:
    el = max(true_el_deg, -1.0)
    refraction_arcmin = 1.02 / math.tan(math.radians(el + 10.3 / (el + 5.11)))
    return max(refraction_arcmin, 0.0) / 60.0


def apparent_el_deg(true_el_deg: float) -> float:
    """The elevation the target is seen at (true elevation plus refraction); 90 stays 90."""
    return min(true_el_deg + refraction_deg(true_el_deg), 90.0) if true_el_deg <= 90.0 else true_el_deg
