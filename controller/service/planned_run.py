"""Planned moves and sequences run inside a served head's live session, as planned paths.

A move is planned from the commanded pose once the head rests (a moving head is stopped first),
exactly as the local command plans it, then its samples are fed to the session
(`LiveSession.follow_path`) and its arrival waited for. A sequence of `loop: forever` (or any
`passes`) plans each later pass from where the last one's commands ended, until STOP. A later
command (or STOP, or the dead-man) supersedes the move: it then ends with a MotionError saying by
what, and when (before it started, before it arrived).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable, Protocol, Sequence

import numpy as np

from ..errors import MotionError, UsageError
from ..live.generator import PlannedPath
from ..motion.plan import Plan
from ..runtime.live_session import LiveSession, LiveState
from .arbiter import Arbiter
from .state import MoveProgress

REST_TIMEOUT_S = 10.0        # a stop before a planned move must come to rest within this
PATH_END_POLL_S = 0.002
MAX_PATH_WAIT_S = 3600.0


@dataclass(frozen=True)
class MoveRequest:
    """What to plan and run. `build_plan(pan_deg, tilt_deg)`: the plan of one pass from there."""

    build_plan: Callable[[float, float], Plan]
    kind: str = "move"                      # how the move is named while it runs ("move", "home", ...)
    name: str = ""
    passes: int | None = 1                  # None: until stopped (a sequence's `loop: forever`)
    start_at_s: float | None = None         # time.monotonic() before which it does not start
    exclusive: str | None = None            # while it runs, other motion commands get Busy(this)
    step_names: Sequence[str] | None = None   # the sequence's steps (plan.step indexes them)
    on_planned: Callable[[Plan, LiveState], None] | None = None   # the first pass planned, before it runs


@dataclass(frozen=True)
class MoveResult:
    """How the (last pass of the) move went: states before and after, wall-clock times."""

    plan: Plan
    before: LiveState
    final: LiveState
    started_unix_s: float
    path_end_unix_s: float | None
    arrived_unix_s: float
    passes: int = 1

    @property
    def took_s(self) -> float:
        return self.arrived_unix_s - self.started_unix_s

    @property
    def ticks(self) -> int:
        return self.final.ticks - self.before.ticks

    @property
    def ticks_late(self) -> int:
        return self.final.ticks_late - self.before.ticks_late


class Service(Protocol):
    """What a planned run needs of its `HeadService` (head_service.py)."""

    config: Any
    arbiter: Arbiter
    running_move: "Running | None"
    last_fault: Any
    _command_lock: Any

    def live(self) -> LiveSession: ...
    def clock(self) -> float: ...
    def _claim(self, client: object, *, runs: bool, exclusive: str | None = None) -> int: ...
    def _emit(self, event: str, **fields) -> None: ...


class Running:
    """The planned move under way (the service's `running_move`)."""

    def __init__(self, request: MoveRequest, started_s: float, rate_hz: float):
        self.kind, self.name, self.started_s, self.rate_hz = request.kind, request.name, started_s, rate_hz
        self.step_names = list(request.step_names) if request.step_names else None
        self.plan: Plan | None = None
        self.start_ticks: int | None = None
        self.stopping = False

    def progress(self, tick: LiveState | None) -> MoveProgress:
        plan, t_s, step = self.plan, None, None
        if plan is not None and tick is not None and self.start_ticks is not None:
            index = min(max(tick.ticks - self.start_ticks, 0), plan.n_samples - 1)
            t_s = index / self.rate_hz
            if plan.step is not None and self.step_names and 0 <= int(plan.step[index]) < len(self.step_names):
                step = self.step_names[int(plan.step[index])]
        return MoveProgress(self.kind, self.name, self.started_s, None if plan is None else plan.duration_s,
                            t_s, step, self.stopping)


def run(service: Service, client: object, request: MoveRequest) -> MoveResult:
    """See the module docstring (`HeadService.run_plan`)."""
    service.arbiter.check()
    live = service.live()
    running = Running(request, service.clock(), live.rate_hz)
    with service._command_lock:
        number = service._claim(client, runs=True, exclusive=request.exclusive)
        service.running_move = running
    try:
        start = at_rest(live)
        plan = request.build_plan(start.pan_cmd_deg, start.tilt_cmd_deg)
        running.plan = plan
        if request.on_planned is not None:
            request.on_planned(plan, start)
        if request.start_at_s is not None and request.start_at_s > time.monotonic():
            time.sleep(request.start_at_s - time.monotonic())
        passes = 0
        while True:
            result = _run_pass(service, live, number, running, plan)
            passes += 1
            if request.passes is not None and passes >= request.passes:
                break
            plan = request.build_plan(result.final.pan_cmd_deg, result.final.tilt_cmd_deg)
            running.plan = plan
    except BaseException as err:
        service._emit("ended", kind=request.kind, name=request.name, outcome=str(err) or type(err).__name__)
        raise
    finally:
        service.arbiter.release(number)
        if service.running_move is running:
            service.running_move = None
    service._emit("ended", kind=request.kind, name=request.name, outcome="arrived")
    service._emit("arrived", pan=result.final.pan_deg, tilt=result.final.tilt_deg)
    return MoveResult(result.plan, result.before, result.final, result.started_unix_s, result.path_end_unix_s,
                      result.arrived_unix_s, passes)


def _run_pass(service: Service, live: LiveSession, number: int, running: Running, plan: Plan) -> MoveResult:
    pan_deg, tilt_deg = at_rate(plan, live.rate_hz)
    with service._command_lock:     # not superseded, and then the path is the session's latest command
        if not service.arbiter.current(number):
            raise MotionError(f"superseded by {service.arbiter.superseded_by} before it started")
        before = live.state()
        running.start_ticks = before.ticks + 1
        started_unix_s = time.time()
        live.follow_path(PlannedPath(pan_deg, tilt_deg))
    settle_s = service.config.motion.settle_timeout_s
    try:
        path_end_unix_s = wait_path_end(live, before.ticks)
        settled = live.wait_settled(plan.duration_s + settle_s + 1.0)
    except UsageError:   # "this live session has ended": say what ended it, if a fault did
        fault = service.last_fault
        if fault is not None and fault[0] is live:
            raise fault[1] from None
        raise
    arrived_unix_s = time.time()
    if not service.arbiter.current(number):
        raise MotionError(f"superseded by {service.arbiter.superseded_by} before it arrived")
    if not settled:
        raise MotionError(f"the head did not reach pan {pan_deg[-1]:.2f} deg, tilt {tilt_deg[-1]:.2f} deg within "
                          f"{settle_s:g} s of the end of the path")
    return MoveResult(plan, before, live.state(), started_unix_s, path_end_unix_s, arrived_unix_s)


def at_rest(live: LiveSession) -> LiveState:
    """The live state once the head rests (stopped first if it moves), to plan from."""
    state = live.state()
    if state.mode == "hold":
        return state
    live.stop()
    deadline_s = time.monotonic() + REST_TIMEOUT_S
    while time.monotonic() < deadline_s:
        if live.wait_settled(0.1) or live.state().mode == "hold":
            return live.state()
    raise MotionError(f"the head did not come to rest within {REST_TIMEOUT_S:g} s to plan the move")


def wait_path_end(live: LiveSession, ticks_before: int) -> float | None:
    """The wall-clock time the last planned sample went out (polled at a few ms)."""
    saw_planned = False
    deadline_s = time.monotonic() + MAX_PATH_WAIT_S
    while time.monotonic() < deadline_s and live.running:
        state = live.state()
        if state.mode == "planned" and state.ticks > ticks_before:
            saw_planned = True
        elif saw_planned or state.ticks > ticks_before + 2:
            return time.time()
        time.sleep(PATH_END_POLL_S)
    return None


def at_rate(plan: Plan, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """The plan's joint samples one live tick apart (a plan at another rate is resampled)."""
    if abs(plan.rate_hz - rate_hz) < 1e-9:
        return np.asarray(plan.pan_deg, dtype=float), np.asarray(plan.tilt_deg, dtype=float)
    t_s = np.arange(0.0, plan.duration_s + 0.5 / rate_hz, 1.0 / rate_hz)
    return np.interp(t_s, plan.t_s, plan.pan_deg), np.interp(t_s, plan.t_s, plan.tilt_deg)
