"""The timeline of a sequence: repeats expanded, poses and relative moves resolved, every move
planned with the planner, all joined into one `Plan` whose `step` array says which step each
sample belongs to (0-based index into `Timeline.step_names`).

The first move starts from the head's position (the read-back one on a bus, `--from-pan/--from-tilt`
in a dry run) and never goes faster than `head.motion.approach_speed_dps`: nobody knows where the
head was left. Each later move starts from the previous step's end; a wait holds it.
Everything that can be refused is refused here, as a `SequenceError` naming the step's
`file:line:column`, before anything moves.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterator

import numpy as np

from ..errors import SequenceError, UsageError
from ..geometry.boresight import arc_deg, boresight
from ..motion.plan import Plan, WaypointPass, concatenate_plans, hold_plan
from ..motion.targets import GREAT_CIRCLE, JointTarget, LookAtTarget, QuatTarget, RelativeTarget
from ..settings.model import HeadConfig
from .model import MoveStep, Pose, RepeatStep, SequenceFile, Step, TrackStep, WaitStep, Where, move_steps
from .move_step import outside, pass_budget_s, path_kind_of, plan_move_step, too_long
from .track_step import plan_track_step

MAX_EXPANDED_STEPS = 100_000        # steps after expanding repeats and loops (planning ~1 ms each)
DROPPED_ROLL_NOTE_DEG = 0.5         # report quaternion roll a pan-tilt cannot realise above this
MAX_LOOP_CYCLE = 12                 # distinct starts `loop: forever` passes may go through (see check_forever_loop)
SAME_START_DEG = 1e-9               # pass starts this close are the same pass (rounding of `by:` sums)


@dataclass(frozen=True)
class TimelineStep:
    """One expanded step: where it came from, when it runs and where it leaves the head."""

    index: int
    kind: str                    # "move", "wait" or "track"
    name: str
    where: Where
    start_s: float
    duration_s: float
    from_pan_deg: float
    from_tilt_deg: float
    to_pan_deg: float
    to_tilt_deg: float
    dropped_roll_deg: float = 0.0
    path_kind: str = GREAT_CIRCLE  # how a move was asked to go (a wait: great-circle, unused)
    waypoints: tuple[WaypointPass, ...] = ()   # a `through:` step's waypoints, pass times from the timeline's start


@dataclass(frozen=True)
class Timeline:
    """A planned pass of a sequence."""

    steps: tuple[TimelineStep, ...]
    plan: Plan
    rate_hz: float
    loop_forever: bool = False

    @property
    def step_names(self) -> list[str]:
        return [step.name for step in self.steps]

    @property
    def duration_s(self) -> float:
        return self.plan.duration_s

    @property
    def n_moves(self) -> int:
        return sum(1 for step in self.steps if step.kind == "move")

    @property
    def n_waits(self) -> int:
        return sum(1 for step in self.steps if step.kind == "wait")


def count_steps(steps: tuple[Step, ...]) -> int:
    """Number of steps after expanding repeats (without expanding them)."""
    total = 0
    for step in steps:
        total += step.count * count_steps(step.steps) if isinstance(step, RepeatStep) else 1
    return total


def expand(seq: SequenceFile) -> Iterator[tuple[MoveStep | WaitStep | TrackStep, str]]:
    """The steps of one pass in order, repeats and `loop: N` unrolled, each with its iteration label
    (" (2/3)", nested: " (2/3, 1/2)")."""
    total = count_steps(seq.steps) * seq.loop_count
    if total > MAX_EXPANDED_STEPS:
        repeats = [step for step in seq.steps if isinstance(step, RepeatStep)]
        biggest = max(repeats, key=lambda r: r.count * count_steps(r.steps), default=None)
        where = biggest.where if biggest is not None else (seq.where or Where(seq.path, 1, 1))
        raise where.error(f"the sequence expands to {total} steps, more than {MAX_EXPANDED_STEPS}; "
                          "use fewer repeats or `loop: forever`")
    for i in range(seq.loop_count):
        yield from _expand(seq.steps, [(i + 1, seq.loop_count)] if seq.loop_count > 1 else [])


def _expand(steps, counters):
    for step in steps:
        if isinstance(step, RepeatStep):
            for i in range(step.count):
                yield from _expand(step.steps, counters + [(i + 1, step.count)])
        else:
            label = f" ({', '.join(f'{i}/{n}' for i, n in counters)})" if counters else ""
            yield step, label


def plan_sequence(seq: SequenceFile, head: HeadConfig, from_pan_deg: float = 0.0,
                  from_tilt_deg: float = 0.0, *, approach: bool = True,
                  cache: dict[tuple, Plan] | None = None, after: Plan | None = None) -> Timeline:
    """Plan one pass of `seq` on `head` starting at (`from_pan_deg`, `from_tilt_deg`).

    `approach=False` plans the first move at its own speed (a later pass of `loop: forever`, which
    starts where the previous pass ended). SequenceError for anything the head cannot do; at a step
    that runs more than once (`repeat:`, `loop: N`) it says which run ("; on run 5/6 of this step"). `cache`:
    plans to reuse, shared by passes planned one after the other. `after`: the pass this one follows
    (`loop: forever`), joined to it as a step is to the one before (a rest tick where a joint reverses).
    """
    rate_hz = seq.rate_hz or head.motion.control_rate_hz
    _check_joint_poses(seq, head)
    plans: list[Plan] = []
    plan_steps: list[int] = []          # the step index of each plan
    steps: list[TimelineStep] = []
    tail = _tail(after)                 # the last two commanded samples so far (pan, tilt)
    pan_deg, tilt_deg = float(from_pan_deg), float(from_tilt_deg)
    start_s = 0.0
    first_move = True
    # Plans are immutable and a move depends only on its start, target and settings: a repeated
    # pattern that comes back to the same pose reuses its plans instead of planning them again.
    cache = {} if cache is None else cache
    for step, label in expand(seq):
        plan, kind, name, roll_deg, path_kind = _plan_run(seq, head, step, label, pan_deg, tilt_deg, rate_hz,
                                                          approach and first_move, cache, start_s)
        first_move = first_move and kind not in ("move", "track")
        rest_s = 0.0
        if kind == "move" and _needs_rest_tick(head, tail, plan):
            # Joined back to back, two moves share their rest sample, so a joint that reverses at
            # the seam changes its step by both end steps in one tick, over its acceleration
            # limit. One tick at rest between them keeps each end within it.
            rest = hold_plan(head, pan_deg, tilt_deg, 1.0 / rate_hz, rate_hz)
            plans.append(rest)
            plan_steps.append(len(steps))   # part of this move: it starts with the rest tick
            rest_s = rest.duration_s
        tail = _tail(plan) or tail
        to_pan_deg, to_tilt_deg = float(plan.pan_deg[-1]), float(plan.tilt_deg[-1])
        waypoints = tuple(WaypointPass(start_s + rest_s + w.t_s, w.pan_deg, w.tilt_deg) for w in plan.waypoints)
        steps.append(TimelineStep(len(steps), kind, name + label, step.where, start_s, rest_s + plan.duration_s,
                                  pan_deg, tilt_deg, to_pan_deg, to_tilt_deg, roll_deg, path_kind, waypoints))
        plans.append(plan)
        plan_steps.append(len(steps) - 1)
        start_s += rest_s + plan.duration_s
        if start_s > pass_budget_s(rate_hz):
            raise too_long(step, rate_hz)
        pan_deg, tilt_deg = to_pan_deg, to_tilt_deg
    joined = concatenate_plans(plans, steps=plan_steps)
    return Timeline(tuple(steps), joined, rate_hz, seq.loop_forever)


def _plan_run(seq: SequenceFile, head: HeadConfig, step, label: str, *args):
    """`_plan_step(seq, head, step, *args)`; its SequenceError says which run of a repeated step
    failed (`label`: " (5/6)", empty for a step that runs once)."""
    try:
        return _plan_step(seq, head, step, *args)
    except SequenceError as err:
        if not label:
            raise
        raise SequenceError(f"{err.reason}; on run {label.strip()[1:-1]} of this step", err.path, err.line,
                            err.column) from err


def _tail(plan: Plan | None):
    """The last two commanded samples of `plan` (pan, tilt), None when it has fewer."""
    if plan is None or plan.n_samples < 2:
        return None
    return plan.pan_deg[-2:], plan.tilt_deg[-2:]


def _plan_step(seq: SequenceFile, head: HeadConfig, step: MoveStep | WaitStep | TrackStep, pan_deg: float,
               tilt_deg: float, rate_hz: float, is_approach: bool, cache: dict[tuple, Plan], start_s: float):
    """(plan, kind, name, dropped roll, path kind) of one expanded step starting at `start_s`."""
    if isinstance(step, WaitStep):
        if start_s + step.duration_s > pass_budget_s(rate_hz):  # refuse before allocating it
            raise too_long(step, rate_hz)
        key = ("wait", pan_deg, tilt_deg, step.duration_s)
        plan = cache.get(key) or _plan(step.where, lambda: hold_plan(head, pan_deg, tilt_deg,
                                                                     step.duration_s, rate_hz))
        cache[key] = plan
        return plan, "wait", _step_name(step), 0.0, GREAT_CIRCLE
    if isinstance(step, TrackStep):
        plan = _plan(step.where, lambda: plan_track_step(seq, head, step, pan_deg, tilt_deg, rate_hz, is_approach,
                                                         cache, start_s, pass_budget_s(rate_hz) - start_s))
        return plan, "track", _step_name(step), 0.0, GREAT_CIRCLE
    plan = plan_move_step(seq, head, step, pan_deg, tilt_deg, rate_hz, is_approach, cache,
                           pass_budget_s(rate_hz) - start_s)
    return plan, "move", _step_name(step), plan.dropped_roll_deg, path_kind_of(seq, step)


@dataclass(frozen=True)
class LoopPasses:
    """Where the passes of `loop: forever` after the first start, each planned and checked (empty for
    other sequences). Pass 2 starts at `starts[0]`; the passes then cycle through them."""

    starts: tuple[tuple[float, float], ...] = ()

    def start_near(self, pan_deg: float, tilt_deg: float) -> tuple[float, float]:
        """The checked start this pose is (within SAME_START_DEG), else the pose itself: a pass runs
        from exactly the start it was checked from, so rounding cannot make the passes creep."""
        for start in self.starts:
            if _same_start(start, (pan_deg, tilt_deg)):
                return start
        return pan_deg, tilt_deg


def check_forever_loop(seq: SequenceFile, head: HeadConfig, first: Timeline) -> LoopPasses:
    """Every pass `loop: forever` can reach, planned (so checked) before anything moves; `first` is the
    first pass. A later pass starts where the previous one ended, without the approach: end = f(start).

    - A pass of relative moves only (`by:`) whose moves add up to a displacement drifts by it every
      pass, and whatever the start leaves the limits: SequenceError at `loop:`, saying so.
    - Otherwise the passes come back to a start they had (a pass's end depends on its start only
      through the joint branch its absolute targets take, of which there are a few): they are
      planned until one does, an error naming its pass.
    - Passes that all take no time would spin flat out (a wait of 0, moves to one fixed pose):
      SequenceError at `loop:`.
    """
    if not seq.loop_forever:
        return LoopPasses()
    where = seq.loop_where or seq.where or Where(seq.path, 1, 1)
    _refuse_drift(seq, head, where)
    starts: list[tuple[float, float]] = []
    durations_s: list[float] = []
    start = _end_of(first)
    cache: dict[tuple, Plan] = {}
    before = first.plan
    while not any(_same_start(start, seen) for seen in starts):
        if len(starts) == MAX_LOOP_CYCLE:
            raise where.error(f"loop: forever: its passes do not come back to a pose they started from within "
                              f"{MAX_LOOP_CYCLE} passes, so they cannot all be checked; start each pass with "
                              "a pan/tilt pose, or use `loop: N`")
        try:
            later = plan_sequence(seq, head, *start, approach=False, cache=cache, after=before)
        except SequenceError as err:
            raise SequenceError(f"{err.reason}; on pass {len(starts) + 2} of loop: forever, which starts at "
                                f"pan {start[0]:.6g} deg, tilt {start[1]:.6g} deg", err.path, err.line,
                                err.column) from err
        starts.append(start)
        durations_s.append(later.duration_s)
        start, before = _end_of(later), later.plan
    if max(durations_s) < 0.5 / first.rate_hz:   # not even one tick
        end_pan_deg, end_tilt_deg = starts[0]
        why = (f"from where a pass ends (pan {end_pan_deg:g} deg, tilt {end_tilt_deg:g} deg) its moves go "
               "nowhere, and it has no wait > 0" if first.n_moves else "it has only waits of 0 s")
        raise where.error(f"loop: forever would repeat a pass that takes no time, flat out: {why}; "
                          "add a wait or moves between different poses")
    return LoopPasses(tuple(starts))


def _refuse_drift(seq: SequenceFile, head: HeadConfig, where: Where) -> None:
    """SequenceError when a pass of `loop: forever` is relative moves only and they do not add up to 0."""
    moves = [step for step, _ in expand(seq) if isinstance(step, MoveStep)]
    relative = [step.pose.target for step in moves if isinstance(step.pose.target, RelativeTarget)]
    if not moves or len(relative) < len(moves):
        return
    drift = {"pan": math.fsum(target.dpan_deg for target in relative),
             "tilt": math.fsum(target.dtilt_deg for target in relative)}
    drifting = [joint for joint in head.joints if abs(drift[joint.name]) > SAME_START_DEG]
    if not drifting:
        return
    adds = " and ".join(f"{joint.name} {drift[joint.name]:+g} deg" for joint in drifting)
    # from the worst start, the far end of the range: it is passed on the pass after range / drift
    passes = min(math.floor((joint.max_deg - joint.min_deg) / abs(drift[joint.name])) + 1 for joint in drifting)
    limits = ", ".join(f"{joint.name} {joint.min_deg:g}..{joint.max_deg:g} deg" for joint in drifting)
    raise where.error(f"loop: forever repeats relative moves (`by:`) that add up to {adds} a pass, with no "
                      f"pan/tilt pose to come back to: the head would drift out of its limits ({limits}) "
                      f"within {passes} passes from any start; make each pass's `by:` moves add up to 0, "
                      "add an absolute pose, or use `loop: N`")


def _end_of(timeline: Timeline) -> tuple[float, float]:
    return float(timeline.plan.pan_deg[-1]), float(timeline.plan.tilt_deg[-1])


def _same_start(a: tuple[float, float], b: tuple[float, float]) -> bool:
    return abs(a[0] - b[0]) <= SAME_START_DEG and abs(a[1] - b[1]) <= SAME_START_DEG


def step_names(seq: SequenceFile) -> list[str]:
    """The names of one pass's expanded steps, as `plan_sequence` gives them (without planning)."""
    return [_step_name(step) + label for step, label in expand(seq)]


def start_dependent_places(seq: SequenceFile) -> set[Where]:
    """Where a planning error may depend on the start pose: the steps up to and including the first
    move to an absolute target (relative moves from the start, and the approach itself)."""
    places: set[Where] = set()
    for step, _ in expand(seq):
        places.add(step.where)
        if isinstance(step, MoveStep) and not isinstance(step.pose.target, RelativeTarget):
            break
    return places


def _step_name(step: MoveStep | WaitStep | TrackStep) -> str:
    if step.name:
        return step.name
    if isinstance(step, WaitStep):
        return f"wait {step.duration_s:g} s"
    if isinstance(step, TrackStep):
        return f"track {step.target} {step.duration_s:g} s"
    if step.through:
        return "through " + " > ".join(_move_name(pose).removeprefix("move ") for pose in (*step.through, step.pose))
    return _move_name(step.pose)


def _needs_rest_tick(head: HeadConfig, tail, plan: Plan) -> bool:
    """True when joining `plan` straight after the stream ending in `tail` would exceed a joint's
    acceleration limit at the seam while a tick at rest in between would not (with accel = inf the
    ends themselves are steps at full speed: a rest tick would change nothing)."""
    if tail is None or plan.n_samples < 2:
        return False
    rate2 = plan.rate_hz ** 2
    needed = False
    for joint, last, angles in ((head.pan, tail[0], plan.pan_deg), (head.tilt, tail[1], plan.tilt_deg)):
        before_deg, after_deg = float(last[1] - last[0]), float(angles[1] - angles[0])
        limit = joint.max_accel_dps2 * (1 + 1e-9)
        if abs(after_deg - before_deg) * rate2 > limit:
            if max(abs(before_deg), abs(after_deg)) * rate2 > limit:
                return False
            needed = True
    return needed


def _plan(where: Where, make) -> Plan:
    """Run a planner call; its user-facing errors become errors at the step's position."""
    try:
        return make()
    except SequenceError:
        raise
    except UsageError as err:
        raise where.error(str(err)) from err


def _check_joint_poses(seq: SequenceFile, head: HeadConfig) -> None:
    """pan/tilt targets against the joint limits, at the value that breaks them (used or not)."""
    poses: list[Pose] = list(seq.poses.values())
    poses += [pose for step in move_steps(seq.steps) for pose in (*step.through, step.pose) if pose.name is None]
    for pose in poses:
        if not isinstance(pose.target, JointTarget):
            continue
        for joint, angle_deg in ((head.pan, pose.target.pan_deg), (head.tilt, pose.target.tilt_deg)):
            if not joint.contains(angle_deg):
                where = pose.field_where.get(joint.name, pose.where)
                what = f"pose `{pose.name}`: " if pose.name else ""
                raise where.error(f"{what}{joint.name} {angle_deg:g} deg is {outside(joint, angle_deg)}")


def _move_name(pose: Pose) -> str:
    if pose.name:
        return f"move {pose.name}"
    target = pose.target
    if isinstance(target, JointTarget):
        return f"move pan {target.pan_deg:g} tilt {target.tilt_deg:g}"
    if isinstance(target, RelativeTarget):
        parts = [f"{k} {v:+g}" for k, v in (("pan", target.dpan_deg), ("tilt", target.dtilt_deg)) if v]
        return "move by " + (" ".join(parts) or "0")
    if isinstance(target, QuatTarget):
        return "move quat [" + ", ".join(f"{c:.4g}" for c in target.wxyz) + "]"
    if isinstance(target, LookAtTarget):
        return "look at [" + ", ".join(f"{c:g}" for c in target.xyz_m) + "] m"
    return "move"


def plan_columns(plan: Plan) -> dict[str, np.ndarray]:
    """The plan as trace columns (`trace_columns(with_step=True)`), for a dry-run trace and plots."""
    columns = {"t": plan.t_s, "qw": plan.quat_wxyz[:, 0], "qx": plan.quat_wxyz[:, 1],
               "qy": plan.quat_wxyz[:, 2], "qz": plan.quat_wxyz[:, 3],
               "pan_cmd": plan.pan_deg, "tilt_cmd": plan.tilt_deg}
    step = plan.step if plan.step is not None else np.zeros(len(plan.t_s), dtype=int)
    columns["step"] = np.asarray(step, dtype=int)
    return columns


def boresight_speed_dps(t_s: np.ndarray, pan_deg: np.ndarray, tilt_deg: np.ndarray) -> np.ndarray:
    """Angular speed of the boresight between samples (deg/s), length N (first sample repeats the
    second): the angle between consecutive pointing directions over the time step."""
    d = boresight(np.asarray(pan_deg, dtype=float), np.asarray(tilt_deg, dtype=float))
    if len(d) < 2:
        return np.zeros(len(d))
    dt_s = np.diff(t_s)
    with np.errstate(divide="ignore", invalid="ignore"):
        speed = np.where(dt_s > 0, arc_deg(d[:-1], d[1:]) / dt_s, 0.0)
    return np.concatenate([speed[:1], speed])
