"""The plan of a pass (`pantilt track --dry-run`): the target sampled over a window, its rise,
culmination and set, the joint rates it needs, and where the zenith keyhole makes pan too slow
(the needed pan rate above the joint's limit) with how far the head lags there. Pure.

The lag is what a head moving at its pan limit would trail by (the same branch choice as the live
run: sky/aiming.py), sampled every `step_s`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .aiming import Aim, Aimer, boresight_angle_deg
from .satellite import SatelliteTarget

SATELLITE_STEP_S = 1.0
BODY_STEP_S = 60.0
MAX_SAMPLES = 200_000
EVENT_TOLERANCE_S = 0.5     # rise and set, bisected between samples


@dataclass(frozen=True)
class PassEvent:
    kind: str                # rise, culmination, set
    utc_s: float
    az_deg: float
    el_deg: float
    pan_deg: float
    tilt_deg: float


@dataclass(frozen=True)
class Keyhole:
    start_utc_s: float
    end_utc_s: float
    needed_pan_dps: float    # the largest pan rate the target asks for there
    max_lag_deg: float       # the boresight error of a head at its pan limit
    lag_utc_s: float
    lag_az_deg: float
    lag_el_deg: float
    flipped: bool            # the over-the-top branch is used in it


@dataclass
class PassPlan:
    target: str
    start_utc_s: float
    end_utc_s: float
    pan_limit_dps: float
    can_flip: bool                      # the tilt range passes 90 deg: the over-the-top branch exists
    columns: dict[str, np.ndarray] = field(default_factory=dict)   # utc_s, az, el, pan, tilt, rates, lag, up
    events: list[PassEvent] = field(default_factory=list)
    keyholes: list[Keyhole] = field(default_factory=list)
    unwinds: list[PassEvent] = field(default_factory=list)   # where pan must turn back across its range


def default_step_s(target) -> float:
    return SATELLITE_STEP_S if isinstance(target, SatelliteTarget) else BODY_STEP_S


def plan_pass(aimer: Aimer, start_utc_s: float, end_utc_s: float, step_s: float) -> PassPlan:
    count = int((end_utc_s - start_utc_s) / step_s) + 1
    if count > MAX_SAMPLES:
        step_s = (end_utc_s - start_utc_s) / (MAX_SAMPLES - 1)
        count = MAX_SAMPLES
    names = ("utc_s", "az", "el", "pan", "tilt", "pan_rate", "tilt_rate", "lag", "up", "flipped")
    rows = {name: np.zeros(count) for name in names}
    pan_limit = aimer.mount.pan.max_velocity_dps
    aim = _step(aimer, start_utc_s, 0.0)
    head_pan, head_tilt = aim.joints.pan_deg, aim.joints.tilt_deg      # a head at its limits, chasing the aim
    for i in range(count):
        utc_s = start_utc_s + i * step_s
        if i:
            aim = _step(aimer, utc_s, step_s)
        j = aim.joints
        head_pan += float(np.clip(j.pan_deg - head_pan, -pan_limit * step_s, pan_limit * step_s))
        tilt_reach = aimer.mount.tilt.max_velocity_dps * step_s
        head_tilt += float(np.clip(j.tilt_deg - head_tilt, -tilt_reach, tilt_reach))
        values = (utc_s, aim.sky.az_deg, aim.sky.el_deg, j.pan_deg, j.tilt_deg, j.pan_rate_dps, j.tilt_rate_dps,
                  np.nan if aim.waiting else boresight_angle_deg(head_pan, head_tilt, j.pan_deg, j.tilt_deg),
                  0.0 if aim.waiting else 1.0, 1.0 if j.flipped else 0.0)
        for name, value in zip(names, values):
            rows[name][i] = value
    plan = PassPlan(aimer.target.name, start_utc_s, end_utc_s, pan_limit, aimer.mount.can_flip, rows)
    plan.events = [_refined(aimer, event, step_s) for event in _events(rows)]
    plan.keyholes = _keyholes(rows, pan_limit)
    plan.unwinds = _unwinds(rows)
    return plan


def _step(aimer: Aimer, utc_s: float, dt_s: float) -> Aim:
    aim = aimer.step(utc_s, dt_s)
    assert aim is not None, "an unlimited scan always ends"
    return aim


def _unwinds(rows: dict[str, np.ndarray]) -> list[PassEvent]:
    """Samples where the pan jumps by most of a turn while the target stays up: the pass
    crosses the seam of the pan range (its limits) and the head turns the long way round."""
    up = rows["up"] > 0.5
    jumps = np.abs(np.diff(rows["pan"])) > 270.0
    return [_event("unwind", rows, int(i) + 1) for i in np.flatnonzero(jumps & up[:-1] & up[1:])]


def _events(rows: dict[str, np.ndarray]) -> list[PassEvent]:
    up = rows["up"] > 0.5
    events, begin = [], None
    for i in range(len(up)):
        if up[i] and (i == 0 or not up[i - 1]):
            begin = i
            if i > 0:
                events.append(_event("rise", rows, i))
        if up[i] and (i == len(up) - 1 or not up[i + 1]):
            assert begin is not None
            top = begin + int(np.argmax(rows["el"][begin:i + 1]))
            if 0 < top < len(up) - 1:
                events.append(_event("culmination", rows, top))
            if i < len(up) - 1:
                events.append(_event("set", rows, i))
    return events


def _refined(aimer: Aimer, event: PassEvent, step_s: float) -> PassEvent:
    """A rise or set found at a sample, bisected to EVENT_TOLERANCE_S between it and its neighbour."""
    if event.kind not in ("rise", "set"):
        return event
    up_s, down_s = event.utc_s, event.utc_s + (-step_s if event.kind == "rise" else step_s)
    while abs(up_s - down_s) > EVENT_TOLERANCE_S:
        middle = (up_s + down_s) / 2.0
        if aimer.aim_at(middle) is not None:
            up_s = middle
        else:
            down_s = middle
    aim = aimer.aim_at(up_s)
    if aim is None:
        return event
    sky = aimer.direction(up_s)
    return PassEvent(event.kind, up_s, sky.az_deg, sky.el_deg, aim.pan_deg, aim.tilt_deg)


def _event(kind: str, rows, i: int) -> PassEvent:
    return PassEvent(kind, float(rows["utc_s"][i]), float(rows["az"][i]), float(rows["el"][i]),
                     float(rows["pan"][i]), float(rows["tilt"][i]))


def needed_pan_dps(rows: dict[str, np.ndarray]) -> np.ndarray:
    """The pan rate each sample asks for: the target's, or the turn since the last sample when that is
    faster (a pass right through the zenith turns pan half a turn between two samples). Whole turns
    (the seam) are left to `_unwinds`."""
    step_s = np.diff(rows["utc_s"], prepend=np.nan)
    turned = (np.diff(rows["pan"], prepend=np.nan) + 180.0) % 360.0 - 180.0
    with np.errstate(invalid="ignore"):
        jumped = np.nan_to_num(np.abs(turned) / step_s, nan=0.0)
    both_up = (rows["up"] > 0.5) & (np.roll(rows["up"], 1) > 0.5)
    return np.maximum(np.abs(rows["pan_rate"]), np.where(both_up, jumped, 0.0))


def _keyholes(rows: dict[str, np.ndarray], pan_limit_dps: float) -> list[Keyhole]:
    needed = needed_pan_dps(rows)
    fast = (needed > pan_limit_dps) & (rows["up"] > 0.5)
    found, i = [], 0
    while i < len(fast):
        if not fast[i]:
            i += 1
            continue
        end = i
        while end + 1 < len(fast) and fast[end + 1]:
            end += 1
        low, high = max(i - 30, 0), min(end + 30, len(fast) - 1)     # the lag outlasts the fast stretch
        lag = np.nan_to_num(rows["lag"][low:high + 1], nan=0.0)
        worst = low + int(np.argmax(lag))
        found.append(Keyhole(float(rows["utc_s"][i]), float(rows["utc_s"][end]),
                             float(np.max(needed[i:end + 1])), float(lag.max()),
                             float(rows["utc_s"][worst]), float(rows["az"][worst]), float(rows["el"][worst]),
                             bool(rows["flipped"][i:end + 1].any() or rows["flipped"][end:high + 1].any())))
        i = end + 1
    return found
