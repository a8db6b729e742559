"""The Plan type: samples of a move at a fixed control rate, and plans built without a path
(a hold, plans joined back to back)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..errors import InputValueError
from ..geometry import kinematics as kin
from ..geometry.boresight import boresight
from ..settings.model import MAX_DURATION_S
from ..settings.numbers import Rule, check_positive
from .limits import JointLimits
from .time_scaling import check_fits, n_ticks

_HOLD_DURATION = Rule(unit="s", low=0.0, high=MAX_DURATION_S)


@dataclass(frozen=True)
class WaypointPass:
    """Where and when a path through waypoints passes one of them (`Plan.waypoints`)."""

    t_s: float
    pan_deg: float
    tilt_deg: float


@dataclass(frozen=True)
class Plan:
    """Samples of one move (or a joined sequence) at a fixed control rate. Degrees and seconds."""

    rate_hz: float
    t_s: np.ndarray            # (N,), t_s[0] = 0, spacing 1 / rate_hz, t_s[-1] = duration
    quat_wxyz: np.ndarray      # (N, 4) planned head orientation samples
    pan_deg: np.ndarray        # (N,) commanded joint angles, always within the joint limits
    tilt_deg: np.ndarray       # (N,)
    path_angle_deg: float      # boresight great-circle angle of the move
    dropped_roll_deg: float    # roll of a quat target the head cannot realise (0 otherwise)
    slowed: np.ndarray         # (N,) bool: slowed here to respect joint vel/acc limits (zenith)
    step: np.ndarray | None = None   # (N,) int step index, set by the sequence planner
    route: str = ""            # how the path leaves the great circle, when it does (for the summary)
    waypoints: tuple[WaypointPass, ...] = ()   # a path through waypoints: each one's pass, the last the end

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    @property
    def n_samples(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def peak_pan_speed_dps(self) -> float:
        return _peak_speed(self.pan_deg, self.rate_hz)

    @property
    def peak_tilt_speed_dps(self) -> float:
        return _peak_speed(self.tilt_deg, self.rate_hz)

    @property
    def boresight(self) -> np.ndarray:
        """(N, 3) boresight unit vectors of the commanded joint angles."""
        return boresight(self.pan_deg, self.tilt_deg)


def _peak_speed(angle_deg: np.ndarray, rate_hz: float) -> float:
    if angle_deg.shape[0] < 2:
        return 0.0
    return float(np.max(np.abs(np.diff(angle_deg))) * rate_hz)


def hold_plan(head: JointLimits, pan_deg: float, tilt_deg: float, duration_s: float,
              rate_hz: float) -> Plan:
    """A wait: the pose held for `duration_s` (rounded up to a tick; 0 gives one sample)."""
    rate_hz = check_positive("rate", rate_hz, "Hz")
    duration_s = float(duration_s)
    if _HOLD_DURATION.problem(duration_s):
        raise InputValueError(f"hold duration must be a number >= 0 s and at most {MAX_DURATION_S:g} s (4 h), "
                              f"got {duration_s:g}")
    kin.check_joint_pose(head, pan_deg, tilt_deg, "hold pose")
    check_fits(duration_s, rate_hz, "the hold")
    n = n_ticks(duration_s, rate_hz) + 1 if duration_s > 0 else 1
    pan = np.full(n, float(pan_deg))
    tilt = np.full(n, float(tilt_deg))
    return Plan(rate_hz=rate_hz, t_s=np.arange(n) / rate_hz,
                quat_wxyz=np.broadcast_to(kin.forward(pan_deg, tilt_deg), (n, 4)).copy(),
                pan_deg=pan, tilt_deg=tilt, path_angle_deg=0.0, dropped_roll_deg=0.0,
                slowed=np.zeros(n, dtype=bool))


def concatenate_plans(plans: Sequence[Plan], steps: Sequence[int] | None = None) -> Plan:
    """Plans joined back to back, time continuous; each following plan's first sample (a duplicate
    of the previous plan's last) is dropped. `steps` gives each plan's step index (else the plans'
    own `step`, else 0, 1, 2, ...). Path angle and dropped roll: sum and maximum."""
    plans = list(plans)
    _check_joinable(plans, steps)
    parts: dict[str, list[np.ndarray]] = {name: [] for name in ("quat", "pan", "tilt", "slowed", "step")}
    waypoints: list[WaypointPass] = []
    first_sample = 0
    for index, plan in enumerate(plans):
        begin = 0 if index == 0 else 1
        offset_s = first_sample / plans[0].rate_hz
        waypoints += [WaypointPass(w.t_s + offset_s, w.pan_deg, w.tilt_deg) for w in plan.waypoints]
        first_sample += plan.n_samples - 1
        parts["quat"].append(plan.quat_wxyz[begin:])
        parts["pan"].append(plan.pan_deg[begin:])
        parts["tilt"].append(plan.tilt_deg[begin:])
        parts["slowed"].append(plan.slowed[begin:])
        parts["step"].append(_step_indices(plan, index, steps)[begin:])
    pan = np.concatenate(parts["pan"])
    rate_hz = plans[0].rate_hz
    return Plan(rate_hz=rate_hz, t_s=np.arange(pan.shape[0]) / rate_hz,
                quat_wxyz=np.concatenate(parts["quat"]), pan_deg=pan,
                tilt_deg=np.concatenate(parts["tilt"]),
                path_angle_deg=float(sum(p.path_angle_deg for p in plans)),
                dropped_roll_deg=float(max(p.dropped_roll_deg for p in plans)),
                slowed=np.concatenate(parts["slowed"]), step=np.concatenate(parts["step"]),
                waypoints=tuple(waypoints))


def _check_joinable(plans: list[Plan], steps: Sequence[int] | None) -> None:
    if not plans:
        raise InputValueError("nothing to concatenate: no plans")
    rate_hz = plans[0].rate_hz
    for plan in plans[1:]:
        if plan.rate_hz != rate_hz:
            raise InputValueError(f"cannot join plans at {rate_hz:g} Hz and {plan.rate_hz:g} Hz")
    if steps is not None and len(steps) != len(plans):
        raise InputValueError(f"{len(steps)} step indices for {len(plans)} plans")


def _step_indices(plan: Plan, index: int, steps: Sequence[int] | None) -> np.ndarray:
    if steps is not None:
        return np.full(plan.n_samples, int(steps[index]))
    if plan.step is not None:
        return np.asarray(plan.step, dtype=int)
    return np.full(plan.n_samples, index)
