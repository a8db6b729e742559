"""A sequence step that follows a sky target: `- track: moon` with `for: 60` (seconds). Read here,
and planned as a joint path: an approach move to where the target will be when it arrives, then
the target's own motion sampled every tick (controller/sky/: its direction and branch), from the
moment the run is planned plus the steps before it. The path is checked against the joints'
velocity and acceleration limits (a pass through the keyhole that needs more is refused, with the
moment). Needs the head's `site:`; not in a `loop: forever` sequence (each pass would end elsewhere).
"""
from __future__ import annotations

import time

import numpy as np

from ..geometry import kinematics as kin
from ..motion.plan import Plan, concatenate_plans
from ..motion.targets import JointTarget
from ..settings.model import MAX_DURATION_S, HeadConfig
from ..sky.aiming import Aimer
from ..sky.elements import SkyError
from ..sky.mount import SkyMount
from ..sky.observer import Observer
from ..sky.utc import iso
from .model import MoveStep, Pose, SequenceFile, TrackStep


def read_track_step(reader, keys: dict, value_node, name: str | None) -> TrackStep:
    """The step from its keys (`track`, `for`, `name`); the target's name is checked now."""
    from ..sky.libraries import require_sky_libraries
    from ..sky.targets import named_target

    target = reader.text(value_node, "track")
    try:
        require_sky_libraries()
        named_target(target)
    except SkyError as err:
        raise reader.fail(value_node, f"track: {err}") from None
    if "for" not in keys:
        raise reader.fail(value_node, "a track step needs `for:` (the seconds to follow the target)")
    duration_s = reader.positive(keys["for"][1], "for", "s", maximum=MAX_DURATION_S)
    return TrackStep(target.strip().lower(), duration_s, reader.where(value_node), name)


def plan_track_step(seq: SequenceFile, head: HeadConfig, step: TrackStep, pan_deg: float, tilt_deg: float,
                    rate_hz: float, is_approach: bool, cache: dict, start_s: float, budget_s: float) -> Plan:
    from ..sky.targets import named_target
    from .move_step import plan_move_step

    if head.site is None:
        raise step.where.error("a track step needs the head's `site:` (latitude_deg, longitude_deg; docs/sky.md)")
    if seq.loop_forever:
        raise step.where.error("a track step cannot be in a `loop: forever` sequence: the sky moves on, so "
                               "each pass would end somewhere else")
    aimer = Aimer(named_target(step.target), Observer.of(head.site), SkyMount(head), start_pan_deg=pan_deg)
    begin_utc_s = time.time() + start_s
    arrive_s = 0.0
    for _ in range(2):          # the approach to where the target is when it arrives, planned twice
        aim = aimer.aim_at(begin_utc_s + arrive_s)
        if aim is None:
            raise step.where.error(f"track {step.target}: below the horizon or the tilt limit at "
                                   f"{iso(begin_utc_s + arrive_s)}, when this step starts")
        move = MoveStep(Pose(JointTarget(aim.pan_deg, aim.tilt_deg), step.where), step.where, step.name)
        approach = plan_move_step(seq, head, move, pan_deg, tilt_deg, rate_hz, is_approach, cache, budget_s)
        arrive_s = approach.duration_s
    track = _tracked(head, aimer, step, begin_utc_s + arrive_s, rate_hz, approach)
    return concatenate_plans([approach, track], steps=[0, 0])


def _tracked(head: HeadConfig, aimer: Aimer, step: TrackStep, utc_s: float, rate_hz: float, approach: Plan) -> Plan:
    """The target's joint path for the step, one sample a tick, joined to the approach's end."""
    n = int(round(step.duration_s * rate_hz)) + 1
    pan, tilt = np.empty(n), np.empty(n)
    aimer.model_pan_deg = float(approach.pan_deg[-1])
    for i in range(n):
        aim = aimer.step(utc_s + i / rate_hz, 0.0 if i == 0 else 1.0 / rate_hz)
        if aim is None or aim.waiting:
            raise step.where.error(f"track {step.target}: sets (or leaves the tilt range) at "
                                   f"{iso(utc_s + i / rate_hz)}, before this step's {step.duration_s:g} s end")
        pan[i], tilt[i] = aim.joints.pan_deg, aim.joints.tilt_deg
    pan[0], tilt[0] = approach.pan_deg[-1], approach.tilt_deg[-1]     # one pose: the seam of the two
    _check_limits(head, step, utc_s, rate_hz, pan, tilt)
    return Plan(rate_hz=rate_hz, t_s=np.arange(n) / rate_hz, quat_wxyz=kin.forward(pan, tilt), pan_deg=pan,
                tilt_deg=tilt, path_angle_deg=0.0, dropped_roll_deg=0.0, slowed=np.zeros(n, dtype=bool))


def _check_limits(head: HeadConfig, step: TrackStep, utc_s: float, rate_hz: float, pan, tilt) -> None:
    for joint, angles in ((head.pan, pan), (head.tilt, tilt)):
        speed = np.abs(np.diff(angles)) * rate_hz
        accel = np.abs(np.diff(angles, 2)) * rate_hz ** 2 if len(angles) > 2 else np.zeros(1)
        for what, values, limit, unit in (("speed", speed, joint.max_velocity_dps, "deg/s"),
                                          ("acceleration", accel, joint.max_accel_dps2, "deg/s^2")):
            worst = int(np.argmax(values)) if len(values) else 0
            if len(values) and values[worst] > limit * (1 + 1e-9):
                raise step.where.error(f"track {step.target}: needs a {joint.name} {what} of {values[worst]:.4g} "
                                       f"{unit} at {iso(utc_s + worst / rate_hz)}, above the {joint.name} limit "
                                       f"{limit:g} {unit} (near the zenith: the keyhole)")
