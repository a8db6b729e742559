"""A live session's commands: the inbox any thread writes to (only the latest command counts) and
how the loop hands the command it takes to the online generator (`live/resolve.py`: a joint
setpoint near where the head is going; from rest, a target is planned in full, as `move-to` would
move). Pure of the loop: the engine's `OnlineSource` (live_source.py) calls `take()` once a tick.
"""
from __future__ import annotations

import math
import threading
from dataclasses import replace
from typing import Any, Callable

from ..errors import PantiltError, UsageError
from ..live.commands import Command, CommandError, JogCommand, StopCommand, TargetCommand
from ..live.generator import Goal, Jog, OnlineGenerator, PlannedPath, Stop
from ..live.resolve import resolve
from ..live.wire_json import describe
from ..motion.planner import plan_move
from ..motion.targets import JointTarget
from ..settings.model import HeadConfig

TargetProvider = Callable[[float], "TargetCommand | None"]   # `track()`: now_s -> this tick's target


class Errand:
    """A function of the bus that another thread asked the loop to run."""

    def __init__(self, errand: Callable[[Any], Any]):
        self.errand = errand
        self.result: Any = None
        self.error: BaseException | None = None
        self.done = threading.Event()


class Inbox:
    """The latest command (with the time it came in and its number), counters, errands; `lock`
    guards them, and is the condition the session's state is published under."""

    def __init__(self) -> None:
        self.lock = threading.Condition()
        self.latest: tuple[Command | PlannedPath, float, int] | None = None
        self.received = 0
        self.taken = 0
        self.taken_number = 0
        self.freeze = False
        self.quit = False
        self.errands: list[Errand] = []
        self.provider: TargetProvider | None = None   # `track()`: asked for the target every tick

    def put(self, command: Command | PlannedPath, arrived_s: float) -> None:
        """The latest command (call with `lock` held); a command of its own ends a `track()`."""
        self.received += 1
        self.latest = (command, arrived_s, self.received)
        self.provider = None

    def take(self) -> tuple[Command | PlannedPath | TargetProvider | None, float, bool]:
        """(the latest command, the tracking provider, or None; the time it came in; whether the
        target is to freeze)."""
        with self.lock:
            latest, self.latest = self.latest, None
            freeze, self.freeze = self.freeze, False
            if latest is None:
                provider = self.provider
                if provider is not None:
                    self.taken_number = self.received
                return provider, 0.0, freeze
            self.taken += 1
        command, arrived_s, self.taken_number = latest
        return command, arrived_s, freeze

    def take_stop(self) -> bool:
        """Take the latest command if it is a STOP (a planned path brakes on itself for it)."""
        with self.lock:
            latest = self.latest
            if latest is None or not isinstance(latest[0], StopCommand):
                return False
            self.latest, self.taken = None, self.taken + 1
            self.taken_number = latest[2]
            return True

    def pending(self) -> bool:
        """A command (or a provider) is waiting to be taken up."""
        return self.latest is not None or self.provider is not None

    def take_errands(self) -> list[Errand]:
        with self.lock:
            jobs, self.errands = self.errands, []
        return jobs


class Intake:
    """Hands commands to the generator: resolved, clamped (said once), planned from rest."""

    def __init__(self, head: HeadConfig, rate_hz: float, warn: Callable[[str], None] | None, notes: list[str]):
        self.head, self.rate_hz, self._warn, self.notes = head, rate_hz, warn, notes
        self._clamp_reported = False

    def goal_for(self, gen: OnlineGenerator, command: Command | PlannedPath, age_s: float) -> Goal:
        """The generator's goal for `command` (a target from rest: planned in full)."""
        if isinstance(command, StopCommand):
            return Stop()
        if isinstance(command, PlannedPath):
            return command
        if isinstance(command, JogCommand):
            return Jog(command.pan_dps, command.tilt_dps, command.timeout_s)
        return self._target_goal(gen, command, age_s)

    def track(self, gen: OnlineGenerator, provider: TargetProvider, now_s: float) -> None:
        """This tick's target from the provider, taken up live (never planned from rest: the
        provider speaks again next tick)."""
        command = provider(now_s)
        if command is None:
            return
        if not isinstance(command, TargetCommand):
            raise CommandError(f"track: the provider returned {describe(command)}, not a TargetCommand or None")
        pan, tilt = (s.position_deg for s in gen.state)
        resolved = resolve(self.head, command, gen.target or (pan, tilt))
        self._report_clamp(resolved.clamped_note)
        gen.set_goal(resolved.setpoint)

    def _target_goal(self, gen: OnlineGenerator, command: TargetCommand, age_s: float):
        pan, tilt = (s.position_deg for s in gen.state)
        reference = gen.target or (pan, tilt)
        resolved = resolve(self.head, command, reference)
        self._report_clamp(resolved.clamped_note)
        setpoint = replace(resolved.setpoint, age_s=age_s)   # a moving target moved on meanwhile
        if gen.at_rest and not command.moving:   # from rest: planned in full, exactly as move-to moves
            plan = self._plan_from_rest(pan, tilt, setpoint.pan_deg, setpoint.tilt_deg)
            if plan is not None:
                return plan
        return setpoint

    def _plan_from_rest(self, pan: float, tilt: float, to_pan: float, to_tilt: float) -> PlannedPath | None:
        motion = self.head.motion
        try:
            plan = plan_move(self.head, pan, tilt, JointTarget(to_pan, to_tilt), speed_dps=motion.speed_dps,
                             accel_dps2=motion.accel_dps2, jerk_dps3=motion.jerk_dps3, rate_hz=self.rate_hz)
        except PantiltError:
            return None     # live from here instead (ruckig within the joint limits)
        return PlannedPath(plan.pan_deg, plan.tilt_deg)

    def _report_clamp(self, note: str | None) -> None:
        """A clamped target is said once, until a target within the limits comes."""
        if note is None:
            self._clamp_reported = False
            return
        if self._clamp_reported:
            return
        self._clamp_reported = True
        text = f"target {note}: clamped to the nearest reachable pose (said once)"
        if len(self.notes) < 100:
            self.notes.append(text)
        if self._warn is not None:
            self._warn(text)


def check_seconds(name: str, value) -> None:
    """UsageError naming `name` unless `value` is a finite number of seconds >= 0."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
        raise UsageError(f"{name}: expected a finite number of seconds >= 0, got {value!r}")


def sky_provider(head: HeadConfig, target, pan_deg: float) -> TargetProvider:
    """A provider for a sky target (controller/sky/targets.py) or a SkyCommand, aimed from the
    head's `site:`, starting on the pan branch nearest `pan_deg`; CommandError without the sky extra."""
    from ..live.commands import SkyCommand
    from ..sky.elements import SkyError
    from ..sky.libraries import require_sky_libraries

    try:
        require_sky_libraries()
    except SkyError as err:
        raise CommandError(str(err)) from None
    from ..live.sky_provider import SkyProvider, provider_for_command

    if isinstance(target, SkyCommand):
        return provider_for_command(head, target, pan_deg)
    return SkyProvider(head, target, start_pan_deg=pan_deg)
