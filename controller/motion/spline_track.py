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
from .limits import JointLimits
from .spline import MAX_PAN_STEP_DEG, MIN_RADIUS, POLE_STEP, ArcTable, BoresightSpline
from .targets import JointTarget, Target

POLE_MARGIN_DEG = 0.5         # a curve between waypoints swinging pan round a pole closer than this: refused
WAYPOINT_MATCH_DEG = 1e-6      # a joint-angle waypoint is passed at its joint angles within this
TURN_MIN_DEG = 1e-4            # a pan change on a pole smaller than this is no turn (the pole's
                               # pan is its limit read a hair off it: ~1e-6 deg from the other side's)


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
    place: str                 # where: "waypoint 2", "the start", or between two waypoints


def waypoint_name(k: int, n: int) -> str:
    """How messages call point k of a path with n waypoints after the start (0 is the start)."""
    if k == 0:
        return "the start"
    return f"waypoint {k}" + (" (the end)" if k == n else "")


class SplineTrack:
    """The spline through the start's and the waypoints' boresights, with its joint angles as a chain of
    `Part`s and `Turn`s (`items`); TargetError for what the head cannot follow (module docstring)."""

    def __init__(self, head: JointLimits, start: tuple[float, float], waypoints: list[Target],
                 directions: np.ndarray, speed_dps: float | None = None):
        self.head, self.start, self.waypoints = head, start, waypoints
        self.speed_dps = speed_dps     # the boresight's speed along the path, for messages only
        self.n = len(waypoints)
        self.spline = BoresightSpline(directions)
        self.table = ArcTable(self.spline)
        self.knot_index = np.searchsorted(self.table.u, self.spline.knots_rad)
        self._check_projection()
        self._check_grazing()
        self.items: list[Part | Turn] = self._chain()

    @property
    def parts(self) -> list[Part]:
        return [item for item in self.items if isinstance(item, Part)]

    @property
    def smooth(self) -> bool:
        """One part, no turn in place: the whole curve can be timed by one profile."""
        return len(self.items) == 1

    def flipped_at(self) -> list[str]:
        """Where the path changes branch (tilt goes over the top)."""
        parts = self.parts
        return [self.place(b.lo) for a, b in zip(parts, parts[1:]) if a.flipped != b.flipped]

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
        u = self.table.u
        for end, inner in ((lo, lo + 1), (hi, hi - 1)):    # leaving the pole, reaching it
            if self.table.on_pole[end]:
                # the azimuth a hair off the pole, towards the part (also right for a cusp there)
                near, _, _ = self.spline.direction(np.array([u[end] + POLE_STEP * (u[inner] - u[end])]))
                pan[end - lo] = math.degrees(math.atan2(near[0, 1], near[0, 0]))
                tilt[end - lo] = math.copysign(90.0, float(d[end - lo, 2]))
        pan = kin.unwrap_deg(pan)
        if flipped:
            pan, tilt = kin.flip(pan, tilt)
            tilt = np.degrees(np.unwrap(np.radians(tilt)))
        pan = np.asarray(pan, dtype=float)
        pan = pan + 360.0 * round((pan_near - pan[0]) / 360.0)
        return Part(lo, hi, flipped, pan, np.asarray(tilt, dtype=float))

    def _chain(self) -> list[Part | Turn]:
        """Parts between the waypoints on a pole and the turns in place between them: the first
        chain, in order of preference (no stop, then the shorter turns), within the limits and
        through the joint-angle waypoints; else the first refusal met."""
        last = self.table.u.shape[0] - 1
        cuts = [0] + [int(i) for i in np.flatnonzero(self.table.on_pole) if 0 < i < last] + [last]
        spans = list(zip(cuts, cuts[1:]))
        problems: list[TargetError] = []

        def extend(j: int, chain: list[Part | Turn], pan_now: float, flipped: bool) -> list[Part | Turn] | None:
            if j == len(spans):
                return chain + self._end_turn(pan_now)
            lo, hi = spans[j]
            for option in self._options(lo, hi, pan_now, flipped):
                part = option[-1]
                assert isinstance(part, Part)
                problem = self._problem(part)
                if problem is not None:
                    problems.append(problem)
                    continue
                found = extend(j + 1, chain + option, float(part.pan_deg[-1]), part.flipped)
                if found is not None:
                    return found
            return None

        found = extend(0, [], float(self.start[0]), abs(self.start[1]) > 90.0 + 1e-9)
        if found is None:
            raise problems[0]
        return found

    def _options(self, lo: int, hi: int, pan_now: float, flipped: bool) -> list[list[Part | Turn]]:
        """Ways into the part lo..hi, preferred first. From the start (off a pole): its own branch.
        From a pole: the other branch when the tilt range allows (no stop), else a turn in place,
        the shorter way round first."""
        if lo == 0 and not self.table.on_pole[0]:
            part = self._tracked(lo, hi, flipped, pan_now)
            part.pan_deg[0], part.tilt_deg[0] = self.start
            return [[part]]
        tilt_pole = math.copysign(90.0, float(self.table.d[lo, 2]))
        place = self.place(lo)
        options: list[list[Part | Turn]] = []
        branches = [not flipped, flipped] if kin.can_flip(self.head) else [flipped]
        for branch in branches:
            part = self._tracked(lo, hi, branch, pan_now)
            for shift in (0.0, -360.0 if part.pan_deg[0] > pan_now else 360.0):
                shifted = Part(lo, hi, branch, part.pan_deg + shift, part.tilt_deg.copy())
                if abs(float(shifted.pan_deg[0]) - pan_now) <= TURN_MIN_DEG:
                    shifted.pan_deg[0] = pan_now
                    options.append([shifted])
                    break      # no turn: the other way round would be a needless whole turn
                options.append([Turn(float(self.table.s_deg[lo]), pan_now, float(shifted.pan_deg[0]), tilt_pole,
                                     place), shifted])

        def turned_deg(chain: list[Part | Turn]) -> float:
            first = chain[0]
            return abs(first.pan_to_deg - first.pan_from_deg) if isinstance(first, Turn) else 0.0
        return sorted(options, key=lambda chain: (len(chain), turned_deg(chain)))

    def _end_turn(self, pan_now: float) -> list[Part | Turn]:
        """A joint-angle end on a pole: pan turns on to its own angle there."""
        end = self.waypoints[-1]
        if (self.table.on_pole[-1] and isinstance(end, JointTarget)
                and abs(end.pan_deg - pan_now) > TURN_MIN_DEG):
            return [Turn(float(self.table.s_deg[-1]), pan_now, end.pan_deg, end.tilt_deg,
                         waypoint_name(self.n, self.n))]
        return []

    def place(self, table_index: int) -> str:
        """The waypoint at a table point, else "between waypoint k and waypoint k + 1"."""
        hits = np.flatnonzero(self.knot_index == table_index)
        return waypoint_name(int(hits[0]), self.n) if hits.size else self.pair(table_index)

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
        """Refused: the curve passing within POLE_MARGIN_DEG of a pole between waypoints, pan swinging
        round it (more than 1 / sin(POLE_MARGIN_DEG) degrees of pan per degree of the boresight's arc).
        Through a waypoint on the pole itself the path stops and turns in place (or flips) at the
        move's speed; a graze would make that turn at whatever a joint limit allows."""
        table = self.table
        gain = np.abs(table.pan_rate) / np.maximum(table.s_rate, 1e-300)
        near_pole_knot = np.zeros(gain.shape[0], bool)
        for i in np.flatnonzero(table.on_pole):   # pan is free there: the cells next to it are no graze
            near_pole_knot[max(i - 1, 0):i + 2] = True
        gain[near_pole_knot] = 0.0
        swings = gain > 1.0 / math.sin(math.radians(POLE_MARGIN_DEG))
        # a pan step the refinement could not bring down (outside a pole waypoint's cells): a pass
        # all but through the pole, between two table points
        jumps = table.pan_step_deg > 2.0 * MAX_PAN_STEP_DEG
        swings[:-1] |= jumps
        swings[1:] |= jumps
        if not swings.any():
            return
        grazing = np.flatnonzero(swings)
        worst = int(grazing[np.argmax(np.abs(table.d[grazing, 2]))])
        raise TargetError(self._graze_words(worst))

    def _graze_words(self, index: int) -> str:
        """The refusal of a graze at table point `index`: how near, how much pan it takes, what to do."""
        table = self.table
        up = float(table.d[index, 2]) > 0
        pole = "zenith" if up else "nadir"
        tilt = math.degrees(math.atan2(abs(float(table.d[index, 2])), math.hypot(*table.d[index, :2])))
        distance = 90.0 - tilt
        shown = f"{'' if up else '-'}{tilt:.{max(4, 2 - math.floor(math.log10(max(distance, 1e-12))))}f}"
        lo, hi = self._near_stretch(index)
        pan_turn = float(np.sum(table.pan_step_deg[lo:hi]))
        arc = float(table.s_deg[hi] - table.s_deg[lo])
        rate = ""
        if self.speed_dps is not None and arc > 0:
            rate = (f" (at {self.speed_dps:g} deg/s along the path, pan {pan_turn / arc * self.speed_dps:.0f} deg/s; "
                    "the joint limits would slow the boresight to a crawl there)")
        return (f"the path {self.pair(index)} passes {distance:.3g} deg from the {pole} (tilt {shown} deg), "
                f"within {POLE_MARGIN_DEG:g} deg of it, where pan would swing "
                f"{pan_turn:.0f} deg while the boresight moves {arc:.2g} deg{rate}: put a waypoint on the "
                f"{pole} (tilt {'' if up else '-'}90) to turn there at the move's speed, or move the waypoints so "
                f"the curve keeps more than {POLE_MARGIN_DEG:g} deg from it")

    def _near_stretch(self, index: int) -> tuple[int, int]:
        """Table points lo..hi around `index` within POLE_MARGIN_DEG of the pole it is near."""
        near = np.abs(self.table.d[:, 2]) > math.cos(math.radians(POLE_MARGIN_DEG))
        lo = hi = index
        while lo > 0 and near[lo - 1]:
            lo -= 1
        while hi < near.shape[0] - 1 and near[hi + 1]:
            hi += 1
        return lo, hi

    def _problem(self, part: Part) -> TargetError | None:
        """Why a part cannot be: it leaves a joint range, or passes a joint-angle waypoint (off a
        pole) on other joint angles; None when it is fine (the waypoints' angles then set exactly).
        The first along the curve is reported, in the user's values where the curve went the other
        way round pan to a waypoint (its angles then differ from the asked ones by whole turns)."""
        outside = self._first_excursion(part)
        for k, target in enumerate(self.waypoints, start=1):
            index = int(self.knot_index[k])
            if not (part.lo <= index <= part.hi) or not isinstance(target, JointTarget) or self.table.on_pole[index]:
                continue
            if outside is not None and index > outside[1]:
                break      # the curve leaves the limits before it reaches this waypoint
            pan, tilt = float(part.pan_deg[index - part.lo]), float(part.tilt_deg[index - part.lo])
            if abs(pan - target.pan_deg) > WAYPOINT_MATCH_DEG or abs(tilt - target.tilt_deg) > WAYPOINT_MATCH_DEG:
                return self._mismatch(k, target, pan, tilt)
            part.pan_deg[index - part.lo], part.tilt_deg[index - part.lo] = target.pan_deg, target.tilt_deg
        if outside is not None:
            index, _, joint, angle = outside
            problem = kin.located_limit_violation(self.head, joint, angle)
            return TargetError(f"the path {self.pair(index)} would leave the joint limits: "
                               f"{problem}; a curve through waypoints is not bent back within them: "
                               "move those waypoints away from the limit or add one between them")
        return None

    def _first_excursion(self, part: Part):
        """(first table index outside a joint range, last index of that excursion, the joint, its
        farthest angle in it), the earliest along the part; None when the part stays within."""
        first = None
        for joint, angle in ((self.head.pan, part.pan_deg), (self.head.tilt, part.tilt_deg)):
            out = (angle < joint.min_deg - 1e-7) | (angle > joint.max_deg + 1e-7)
            if not out.any():
                continue
            start = int(np.argmax(out))
            back_in = np.flatnonzero(~out[start:])
            end = start + (int(back_in[0]) if back_in.size else out.shape[0] - start) - 1
            run = angle[start:end + 1]
            farthest = float(run[np.argmax(np.abs(run - (joint.min_deg + joint.max_deg) / 2))])
            if first is None or start < first[0] - part.lo:
                first = (part.lo + start, part.lo + end, joint, farthest)
        return first

    def _mismatch(self, k: int, target: JointTarget, pan: float, tilt: float) -> TargetError:
        """A joint-angle waypoint the curve reaches on other joint angles than asked."""
        asked = f"pan {target.pan_deg:g} deg, tilt {target.tilt_deg:g} deg"
        turns = round((pan - target.pan_deg) / 360.0)
        if turns and abs(pan - 360.0 * turns - target.pan_deg) <= WAYPOINT_MATCH_DEG \
                and abs(tilt - target.tilt_deg) <= WAYPOINT_MATCH_DEG:
            before = JointTarget(*self.start) if k == 1 else self.waypoints[k - 2]
            hint = ""
            if isinstance(before, JointTarget):
                b_pan, b_tilt = before.pan_deg, before.tilt_deg
                hint = (f" (e.g. pan {(b_pan + target.pan_deg) / 2:.4g} deg, tilt "
                        f"{(b_tilt + target.tilt_deg) / 2:.4g} deg)")
            pair = f"between {waypoint_name(k - 1, self.n)} and {waypoint_name(k, self.n)}"
            round_words = (f"the curve goes the other way round pan to {waypoint_name(k, self.n)} ({asked} as asked), "
                           f"arriving {abs(turns) * 360:g} deg of pan {'beyond' if turns > 0 else 'short of'} it")
            advice = f"add a waypoint between them on the way round you mean{hint}"
            if not self.head.pan.contains(pan):
                problem = kin.located_limit_violation(self.head, self.head.pan, pan)
                return TargetError(f"the path {pair} would leave the joint limits: {problem}; {round_words}: {advice}")
            return TargetError(f"the path {pair}: {round_words}: {advice}")
        return TargetError(f"the path reaches {waypoint_name(k, self.n)} at pan {pan:.6g} deg, tilt "
                           f"{tilt:.6g} deg (the same direction), not {asked} as asked: the curve arrives on "
                           "that branch; give those angles or add a waypoint that leads the other way")
