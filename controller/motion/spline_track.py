"""The joint angles of a spline through waypoints (spline.py): the branch it runs on, what it does at a
waypoint on a pole, and what it refuses.

- The curve's boresight is tracked to (pan, tilt) continuously from the start: pan unwrapped (no
  needless turn across +-180 deg), on the start's branch (the flipped one, tilt past 90 deg, when
  the start is there).
- A waypoint on the zenith or nadir (or a start or end there) cuts the curve into parts: pan is
  undefined on the pole and the curve leaves it at another azimuth than it came in. When the tilt
  range passes 90 deg the next part runs on the other branch (pan + 180, 180 - tilt): tilt goes over
  the top and nothing stops. Otherwise the head stops on the pole and turns pan in place, the
  shorter way round when the limits allow, as a move over the pole does (retime.py times it); a
  joint-angle end on the pole turns on to its pan. On a pole a waypoint's own pan is not a
  direction: it is not kept.
- Refused (TargetError naming the waypoint or the pair between which it happens): a part that leaves
  a joint range (an overshoot past a tilt limit, pan past its end stop: never bent back, which would
  change the curve the waypoints ask for and its smoothness), a curve passing all but through a pole
  between waypoints (pan would have to swing 180 deg in no time), a curve the spline cannot
  project (waypoints nearly opposite), a joint-angle waypoint the curve reaches on another branch.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import TargetError
from ..geometry import kinematics as kin
from .limits import JointLimits, within_position_limits
from .spline import MAX_PAN_STEP_DEG, MIN_RADIUS, ArcTable, BoresightSpline
from .targets import JointTarget, Target

WAYPOINT_MATCH_DEG = 1e-6      # a joint-angle waypoint is passed at its joint angles within this
TURN_MIN_DEG = 1e-9            # a pan change on a pole smaller than this is no turn


@dataclass
class Part:
    """A stretch of the curve between poles: table points lo..hi, its branch and joint angles there."""

    lo: int
    hi: int
    flipped: bool
    pan_deg: np.ndarray        # (hi - lo + 1,) on the table points
    tilt_deg: np.ndarray


@dataclass
class Turn:
    """Pan turning in place on a pole from `pan_from_deg` to `pan_to_deg` (tilt and boresight still)."""

    s_deg: float
    pan_from_deg: float
    pan_to_deg: float
    tilt_deg: float
    knot: int                  # the waypoint it turns at (0: the start)


def waypoint_name(k: int, n: int) -> str:
    """How messages call point k of a path with n waypoints after the start (0 is the start)."""
    if k == 0:
        return "the start"
    return f"waypoint {k}" + (" (the end)" if k == n else "")


class SplineTrack:
    """The spline through the start's and the waypoints' boresights, with its joint angles as a chain of
    `Part`s and `Turn`s (`items`); TargetError for what the head cannot follow (module docstring)."""

    def __init__(self, head: JointLimits, start: tuple[float, float], waypoints: list[Target],
                 directions: np.ndarray):
        self.head, self.start, self.waypoints = head, start, waypoints
        self.n = len(waypoints)
        self.spline = BoresightSpline(directions)
        self.table = ArcTable(self.spline)
        self.knot_index = np.searchsorted(self.table.u, self.spline.knots_rad)
        self._check_projection()
        self._check_grazing()
        self.items: list[Part | Turn] = self._chain()
        self._check_waypoints()

    @property
    def parts(self) -> list[Part]:
        return [item for item in self.items if isinstance(item, Part)]

    @property
    def smooth(self) -> bool:
        """One part, no turn in place: the whole curve can be timed by one profile."""
        return len(self.items) == 1

    def flipped_at(self) -> list[int]:
        """The waypoints where the path changes branch (tilt goes over the top)."""
        parts = self.parts
        return [self._knot_at(b.lo) for a, b in zip(parts, parts[1:]) if a.flipped != b.flipped]

    def turns(self) -> list[Turn]:
        return [item for item in self.items if isinstance(item, Turn)]

    # ------------------------------------------------------------------ joint angles
    def joints_at(self, part: Part, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact joint angles of the curve at parameters u (within the part), on its branch."""
        d, _, _ = self.spline.direction(u)
        pan = np.degrees(np.arctan2(d[:, 1], d[:, 0]))
        tilt = np.degrees(np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1])))
        if part.flipped:
            pan, tilt = kin.flip(pan, tilt)
        u_part = self.table.u[part.lo:part.hi + 1]
        pan_ref = np.interp(u, u_part, part.pan_deg)
        tilt_ref = np.interp(u, u_part, part.tilt_deg)
        pan = pan + 360.0 * np.round((pan_ref - pan) / 360.0)
        tilt = tilt + 360.0 * np.round((tilt_ref - tilt) / 360.0)
        pole = np.hypot(d[:, 0], d[:, 1]) < 1e-9
        if pole.any():   # pan is undefined there: the part's own (its arrival or departure)
            pan = np.where(pole, pan_ref, pan)
            tilt = np.where(pole, np.copysign(90.0, d[:, 2]), tilt)
        return pan, tilt

    def _tracked(self, lo: int, hi: int, flipped: bool, pan_near: float) -> Part:
        """The table points lo..hi on one branch, pan continuous and its first value the one nearest
        `pan_near`. A pole end takes the azimuth the curve leaves (or reaches) the pole at: the
        limit of pan there, so pan stays smooth up to the pole."""
        d = self.table.d[lo:hi + 1]
        pan = np.degrees(np.arctan2(d[:, 1], d[:, 0]))
        tilt = np.degrees(np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1])))
        pole = self.table.on_pole[lo:hi + 1]
        for end, sign in ((0, 1.0), (-1, -1.0)):   # leaving the pole forwards, reaching it from behind
            if pole[end]:
                _, dd, _ = self.spline.direction(self.table.u[lo:hi + 1][end:][:1])
                pan[end] = math.degrees(math.atan2(sign * dd[0, 1], sign * dd[0, 0]))
                tilt[end] = math.copysign(90.0, float(d[end, 2]))
        pan = kin.unwrap_deg(pan)
        if flipped:
            pan, tilt = kin.flip(pan, tilt)
            tilt = np.degrees(np.unwrap(np.radians(tilt)))
        pan = np.asarray(pan, dtype=float)
        pan = pan + 360.0 * round((pan_near - pan[0]) / 360.0)
        return Part(lo, hi, flipped, pan, np.asarray(tilt, dtype=float))

    def _chain(self) -> list[Part | Turn]:
        """Parts between the waypoints on a pole, and the turns in place between them."""
        on_pole = self.table.on_pole[self.knot_index]
        cuts = [0] + [int(self.knot_index[k]) for k in range(1, self.n) if on_pole[k]] + [self.table.u.shape[0] - 1]
        items: list[Part | Turn] = []
        pan_now, tilt_now = self.start
        flipped = abs(tilt_now) > 90.0 + 1e-9
        for lo, hi in zip(cuts, cuts[1:]):
            if lo == 0 and not on_pole[0]:
                part = self._tracked(lo, hi, flipped, pan_now)
                part.pan_deg[0], part.tilt_deg[0] = self.start
                self._check_limits([part])
                items.append(part)
            else:
                items += self._leaving_pole(lo, hi, pan_now, flipped)
            last = items[-1]
            assert isinstance(last, Part)
            pan_now, flipped = float(last.pan_deg[-1]), last.flipped
        end = self.waypoints[-1]
        if on_pole[-1] and isinstance(end, JointTarget) and abs(end.pan_deg - pan_now) > TURN_MIN_DEG:
            items.append(Turn(float(self.table.s_deg[-1]), pan_now, end.pan_deg, end.tilt_deg, self.n))
        return items

    def _leaving_pole(self, lo: int, hi: int, pan_now: float, flipped: bool) -> list[Part | Turn]:
        """From a pole (table point lo): the other branch when the tilt range allows (no stop), else a
        turn in place, the shorter way round first; the first option within the limits."""
        tilt_pole = math.copysign(90.0, float(self.table.d[lo, 2]))
        knot = self._knot_at(lo)
        options: list[list[Part | Turn]] = []
        branches = [not flipped, flipped] if kin.can_flip(self.head) else [flipped]
        for branch in branches:
            part = self._tracked(lo, hi, branch, pan_now)
            for shift in (0.0, -360.0 if part.pan_deg[0] > pan_now else 360.0):
                shifted = Part(lo, hi, branch, part.pan_deg + shift, part.tilt_deg)
                turn_deg = float(shifted.pan_deg[0]) - pan_now
                if abs(turn_deg) <= TURN_MIN_DEG:
                    shifted.pan_deg[0] = pan_now
                    options.append([shifted])
                    break      # no turn: the other way round would be a needless whole turn
                options.append([Turn(float(self.table.s_deg[lo]), pan_now, float(shifted.pan_deg[0]), tilt_pole,
                                     knot), shifted])
        options.sort(key=lambda chain: (len(chain), abs(chain[0].pan_to_deg - chain[0].pan_from_deg)
                                        if isinstance(chain[0], Turn) else 0.0))
        for chain in options:
            if all(within_position_limits(self.head, p.pan_deg, p.tilt_deg) for p in chain if isinstance(p, Part)):
                return chain
        self._check_limits([p for p in options[0] if isinstance(p, Part)])
        raise AssertionError("unreachable: a chain outside the limits was refused above")  # pragma: no cover

    def _knot_at(self, table_index: int) -> int:
        return int(np.searchsorted(self.knot_index, table_index))

    # ------------------------------------------------------------------ refusals
    def pair(self, table_index: int) -> str:
        """"between waypoint k and waypoint k + 1" for the segment holding a table point."""
        u = self.table.u[min(table_index, self.table.u.shape[0] - 2):][:1]
        k = int(self.spline.segment(u)[0])
        return f"between {waypoint_name(k, self.n)} and {waypoint_name(k + 1, self.n)}"

    def _check_projection(self) -> None:
        low = int(np.argmin(self.table.radius))
        if self.table.radius[low] < MIN_RADIUS:
            raise TargetError(f"the path {self.pair(low)} turns too sharply to be smoothed (the waypoints "
                              "are nearly opposite directions): add a waypoint between them")

    def _check_grazing(self) -> None:
        # the table is refined until pan changes by at most MAX_PAN_STEP_DEG between its points (but
        # next to a waypoint on a pole); where it cannot be, the curve all but passes through a pole
        worst = int(np.argmax(self.table.pan_step_deg))
        if self.table.pan_step_deg[worst] > 2.0 * MAX_PAN_STEP_DEG:
            pole = "zenith" if self.table.d[worst, 2] > 0 else "nadir"
            raise TargetError(f"the path {self.pair(worst)} passes within a hair of the {pole}, where pan would "
                              "swing round in no time: move a waypoint, or put one on the pole itself")

    def _check_limits(self, parts: list[Part]) -> None:
        for part in parts:
            for joint, angle in ((self.head.pan, part.pan_deg), (self.head.tilt, part.tilt_deg)):
                outside = np.flatnonzero((angle < joint.min_deg - 1e-7) | (angle > joint.max_deg + 1e-7))
                if outside.size:
                    index = int(outside[np.argmax(np.abs(angle[outside] - (joint.min_deg + joint.max_deg) / 2))])
                    problem = kin.located_limit_violation(self.head, joint, float(angle[index]))
                    raise TargetError(f"the path {self.pair(part.lo + index)} would leave the joint limits: "
                                      f"{problem}; a curve through waypoints is not bent back within them: "
                                      "move those waypoints away from the limit or add one between them")

    def _check_waypoints(self) -> None:
        """Joint-angle waypoints (off the poles) are passed at their joint angles, exactly."""
        for k, target in enumerate(self.waypoints, start=1):
            index = int(self.knot_index[k])
            if not isinstance(target, JointTarget) or self.table.on_pole[index]:
                continue
            part = next(p for p in self.parts if p.lo <= index <= p.hi)
            pan, tilt = float(part.pan_deg[index - part.lo]), float(part.tilt_deg[index - part.lo])
            if abs(pan - target.pan_deg) > WAYPOINT_MATCH_DEG or abs(tilt - target.tilt_deg) > WAYPOINT_MATCH_DEG:
                raise TargetError(f"the path reaches {waypoint_name(k, self.n)} at pan {pan:.6g} deg, tilt "
                                  f"{tilt:.6g} deg (the same direction), not pan {target.pan_deg:g}, tilt "
                                  f"{target.tilt_deg:g} as asked: the curve arrives on that branch; give those "
                                  "angles or add a waypoint that leads the other way")
            part.pan_deg[index - part.lo], part.tilt_deg[index - part.lo] = target.pan_deg, target.tilt_deg
