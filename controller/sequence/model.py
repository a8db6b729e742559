"""A motion sequence as read from its file, before planning: steps, poses, and where each came from.

`reader.py` builds these from a file (docs/sequences.md), `timeline.py` plans them against a head.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterator, Union

from ..errors import SequenceError
from ..motion.targets import Target
from ..settings.model import HeadConfig, speed_limit_problem


@dataclass(frozen=True)
class Where:
    """A position in a sequence file: 1-based line and column."""

    path: str
    line: int
    column: int

    def __str__(self) -> str:
        return f"{self.path}:{self.line}:{self.column}"

    def error(self, message: str) -> SequenceError:
        return SequenceError(message, self.path, self.line, self.column)


@dataclass(frozen=True)
class Pose:
    """A target with the positions of its values (for limit errors pointing at `pan: 200`)."""

    target: Target
    where: Where                                    # the target mapping
    field_where: dict[str, Where] = field(default_factory=dict, compare=False)  # "pan" -> its value
    name: str | None = None                         # the pose name when it came from `poses:`


@dataclass(frozen=True)
class MoveStep:
    """`move: pose`, or `through: [pose, ..., pose]`: a path through those poses ending at the last
    (`pose`), the ones before it in `through`."""

    pose: Pose
    where: Where                                    # the `move:` / `through:` value
    name: str | None = None
    speed_dps: float | None = None                  # None: the sequence's / head's default
    accel_dps2: float | None = None
    jerk_dps3: float | None = None
    duration_s: float | None = None
    path_kind: str | None = None                    # "great-circle" / "joint"; None: the sequence's
    speed_where: Where | None = field(default=None, compare=False)   # the `speed:` value
    through: tuple[Pose, ...] = ()                  # a `through:` step's waypoints before its last pose


@dataclass(frozen=True)
class WaitStep:
    duration_s: float
    where: Where
    name: str | None = None


@dataclass(frozen=True)
class RepeatStep:
    count: int
    steps: tuple["Step", ...]
    where: Where
    name: str | None = None


@dataclass(frozen=True)
class TrackStep:
    """`track: moon, for: 60`: follow a sky target (controller/sky/: sun, moon, a planet, a bright
    star) for `duration_s`, from the moment the run is planned plus the steps before it."""

    target: str
    duration_s: float
    where: Where
    name: str | None = None


Step = Union[MoveStep, WaitStep, RepeatStep, TrackStep]


@dataclass(frozen=True)
class SequenceFile:
    """A validated sequence file, before planning."""

    path: str
    steps: tuple[Step, ...]
    poses: dict[str, Pose]
    name: str | None = None
    description: str | None = None
    config_path: str | None = None                  # resolved relative to the sequence file
    speed_dps: float | None = None                  # top-level defaults; None: the head's
    accel_dps2: float | None = None
    jerk_dps3: float | None = None
    path_kind: str | None = None                    # None: "great-circle"
    rate_hz: float | None = None
    loop_forever: bool = False
    loop_count: int = 1                             # `loop: N` runs the steps N times
    where: Where | None = None
    loop_where: Where | None = None                 # the `loop:` value
    speed_where: Where | None = field(default=None, compare=False)   # the top-level `speed:` value


def check_speed_limits(seq: SequenceFile, head: HeadConfig) -> None:
    """SequenceError at the first `speed:` (top level, then the steps in file order) above the slowest
    joint's max_velocity_dps: the rule of the configuration and the --speed flag, in the same words."""
    speeds = [("speed", seq.speed_dps, seq.speed_where)]
    speeds += [("step speed", step.speed_dps, step.speed_where) for step in move_steps(seq.steps)]
    for what, speed_dps, where in speeds:
        problem = speed_limit_problem(head, what, speed_dps) if speed_dps is not None else None
        if problem:
            raise (where or Where(seq.path, 1, 1)).error(problem)


def move_steps(steps: tuple[Step, ...]) -> Iterator[MoveStep]:
    """Every move step, in file order, repeats' steps included once."""
    for step in steps:
        if isinstance(step, RepeatStep):
            yield from move_steps(step.steps)
        elif isinstance(step, MoveStep):
            yield step
