"""The web console's core, without HTTP: one head, seen as one state, a thin adapter over its
`HeadService` (controller/service/).

    console = Console(head_config, sequences_dir=None)     # None: the packaged example sequences
    console.start()
    console.command({"jog": {"pan": 20}, "timeout": 0.3})   # the JSON commands of `pantilt follow`
    console.move_to({"pan": 30, "tilt": 10, "speed": 20})   # planned as `pantilt move-to`
    console.stop()                                          # always: a live motion or a job
    console.snapshot()                                      # the JSON-ready state the page shows
    console.close()

One mode: the service's live session (`Head.follow()`) takes jogs, targets and clicks on the sky
chart, and runs moves, home and sequences (*jobs*) as planned paths, planned exactly as the CLI
plans them (from where the head rests). The service decides who may command: the latest command
wins, a job is exclusive (only STOP is taken meanwhile: Busy, 409), STOP always wins, and a
WebSocket client that goes away while its jog (or a target moving at a rate) runs on stops the head
(the dead-man). The session is opened by the first command and closed once the head has rested
LIVE_IDLE_CLOSE_S (its exit policy applied), so the servos' status can be read once a second while
nothing moves. The control loop never waits for a browser: it hands each tick's state over
(`_on_live_state`) and goes on.

A fault (a servo that stops answering, a hardware error, ...) ends the live session in the CLI's
defined state (decelerated, exit policy applied); the console keeps the error's text, as the CLI
words it, until the next motion command (`readings.py` words the status and the faults).
"""
from __future__ import annotations

import math
import threading
import time
from collections import deque
from dataclasses import dataclass
from importlib import resources
from typing import Any, Callable

from ..errors import MotionError, PantiltError, UsageError
from ..live.commands import StopCommand, TargetCommand, parse_command
from ..motion.targets import RelativeTarget
from ..runtime.head import HOME, check_reachable, home_motion, make_target, move_motion, move_planner
from ..service import Busy, HeadService, MoveRequest, MoveResult
from ..settings.model import HeadConfig
from . import readings
from .folder import SequenceFolder, load

__all__ = ["Busy", "Console"]

PACKAGED_SEQUENCES = "pantilt.config.sequences"
LIVE_IDLE_CLOSE_S = 3.0      # a live session resting this long without a command is closed
STATUS_PERIOD_S = 1.0        # servo status (temperature, voltage, errors) read this often when idle
MONITOR_PERIOD_S = 0.05
HTTP_CLIENT = "http"         # the HTTP API's commands: one client of the service (a WebSocket is one each)


@dataclass
class _Job:
    kind: str                     # "move", "home" or "sequence"
    name: str
    started_s: float
    thread: threading.Thread | None = None
    stop_asked: bool = False


class Console(SequenceFolder):
    """See the module docstring. Thread-safe; `start()` then `close()`."""

    def __init__(self, config: HeadConfig, *, sequences_dir: str | None = None,
                 clock: Callable[[], float] = time.monotonic):
        super().__init__(config, sequences_dir or str(resources.files(PACKAGED_SEQUENCES)), self._where_now)
        self._clock = clock
        self.service = HeadService(config, idle_close_s=LIVE_IDLE_CLOSE_S, clock=clock)
        self.service.subscribe(self._on_live_state)
        self.service.subscribe_events(self._on_event)
        self._lock = threading.RLock()          # every head call but STOP
        self._state_lock = threading.Lock()     # the snapshot's parts
        self._job: _Job | None = None
        self._fault: dict | None = None
        self._faults = 0
        self._notes: deque[str] = deque(maxlen=6)
        self._servos: list[dict] = []
        self._status_at_s = -math.inf
        self._angles: dict[str, Any] = {}
        self._read_wall_s: float | None = None   # time.time() of the reading shown
        self._version = 0
        self._listeners: list[Callable[[], None]] = []
        self._closing = threading.Event()
        self._monitor: threading.Thread | None = None
        self.last_result: MoveResult | None = None   # the last job's result

    # ------------------------------------------------------------------ lifetime
    def start(self) -> "Console":
        self._monitor = threading.Thread(target=self._watch, name="pantilt-web-monitor", daemon=True)
        self._monitor.start()
        return self

    def close(self) -> None:
        """Stop whatever moves (within the limits), then close the head (its exit policy)."""
        self._closing.set()
        self.stop()
        job = self._job
        if job is not None and job.thread is not None:
            job.thread.join(30.0)
        if self._monitor is not None:
            self._monitor.join(5.0)
        try:
            self.service.close()
        except PantiltError as err:
            self._set_fault(err)

    # ------------------------------------------------------------------ listeners (the WebSocket push)
    def add_listener(self, poke: Callable[[], None]) -> None:
        """`poke()` is called (from any thread, the control loop's too: keep it quick) on each new state."""
        with self._state_lock:
            self._listeners.append(poke)

    def remove_listener(self, poke: Callable[[], None]) -> None:
        with self._state_lock:
            if poke in self._listeners:
                self._listeners.remove(poke)

    def _changed(self) -> None:
        with self._state_lock:
            self._version += 1
            listeners = list(self._listeners)
        for poke in listeners:
            poke()

    # ------------------------------------------------------------------ commands
    def command(self, obj: Any, client: object = HTTP_CLIENT) -> None:
        """A live command (the JSON of `pantilt follow`) of `client`; CommandError (a UsageError)
        names the key at fault, Busy while a job runs; an absolute target no pose within the limits
        reaches is refused (TargetError) before anything moves."""
        command = parse_command(obj)
        if isinstance(command, StopCommand):
            self.stop()
            return
        offset = command.target if isinstance(command, TargetCommand) else None
        if isinstance(command, TargetCommand) and not isinstance(offset, RelativeTarget):
            check_reachable(self.config, command.target)   # joint angles beyond a limit: refused, not clamped
        self._refuse_if_busy()
        with self._lock:
            self._refuse_if_busy()
            started = self.service.running
            if isinstance(offset, RelativeTarget) and not started:
                readings.check_offset_from_rest(self.config, self.service.status, offset)
            live = self._live()
            if isinstance(offset, RelativeTarget):
                readings.check_offset(self.config, live.state(), offset)   # beyond a limit: refused, not clamped
            self.service.command(client, command)

    def client_left(self, client: object) -> None:
        """A WebSocket went away: its jog (or moving target) stops now, not at its timeout."""
        self.service.client_left(client, "the WebSocket client left while its motion ran on")

    def _live(self):
        started = self.service.running
        try:
            live = self.service.live()
        except PantiltError as err:
            self._set_fault(err)
            raise
        if not started:
            self._clear_fault()
            self._changed()
        return live

    def stop(self) -> str:
        """Decelerate whatever moves to rest within the limits; never refused. What was stopped."""
        job = self._job
        if job is not None:
            job.stop_asked = True
        stopped = self.service.stop()
        return job.kind if job is not None else stopped

    def move_to(self, body: Any) -> None:
        """{"pan": deg, "tilt": deg, "speed": deg/s (optional)}: planned and run as `pantilt move-to`."""
        if not isinstance(body, dict):
            raise UsageError("expected a JSON object such as {\"pan\": 10, \"tilt\": 5, \"speed\": 30}")
        unknown = sorted(set(body) - {"pan", "tilt", "speed"})
        if unknown:
            raise UsageError(f"unknown key {unknown[0]!r} (known: pan, speed, tilt)")
        if "pan" not in body or "tilt" not in body:
            raise UsageError("pan and tilt go together: give both (deg)")
        target = make_target(body.get("pan"), body.get("tilt"))
        motion = move_motion(self.config, speed_dps=body.get("speed"), names=_FORM_NAMES)
        check_reachable(self.config, target)
        speed = motion["speed_dps"]
        self._start_job("move", f"to pan {target.pan_deg:g}, tilt {target.tilt_deg:g} at {speed:g} deg/s",
                        MoveRequest(move_planner(self.config, target, motion)))

    def home(self, body: Any = None) -> None:
        speed = (body or {}).get("speed") if isinstance(body, dict) else None
        motion = home_motion(self.config, speed, name="speed")
        self._start_job("home", "to pan 0, tilt 0", MoveRequest(move_planner(self.config, HOME, motion)))

    def run_sequence(self, name: str, *, passes: int | None = None) -> None:
        from ..runtime.sequence_run import SequencePlanner, check_before_the_bus
        from ..sequence.reader import check_speed_limits
        from ..sequence.timeline import plan_sequence

        seq = load(self.sequence_path(name))
        check_speed_limits(seq, self.config)       # what `Head.run` checks first, here: a 400, not a fault
        check_before_the_bus(seq, self.config)
        try:
            step_names = plan_sequence(seq, self.config).step_names
        except PantiltError:      # plans only from the real start: the steps go unnamed
            step_names = None
        if passes is None:
            passes = None if seq.loop_forever else 1
        self._start_job("sequence", name, MoveRequest(SequencePlanner(seq, self.config), passes=passes,
                                                      step_names=step_names))

    def torque(self, on: Any) -> None:
        if not isinstance(on, bool):
            raise UsageError(f"on: expected true or false, got {on!r}")
        self._refuse_if_busy()
        with self._lock:
            self._refuse_if_busy()
            self._clear_fault()
            try:
                self.service.torque(on)
            except Busy:
                raise
            except PantiltError as err:
                self._set_fault(err)
                raise
        self._status_at_s = -math.inf      # show it at once
        self._changed()

    # ------------------------------------------------------------------ jobs: planned paths in the session
    def _refuse_if_busy(self) -> None:
        job = self._job
        if job is not None:
            raise Busy(_busy_text(job))
        self.service.arbiter.check()

    def _start_job(self, kind: str, name: str, request: MoveRequest) -> None:
        self._refuse_if_busy()
        with self._lock:
            self._refuse_if_busy()
            self._clear_fault()
            job = _Job(kind, name, self._clock())
            job.thread = threading.Thread(target=self._run_job, args=(job, request), name=f"pantilt-web-{kind}",
                                          daemon=True)
            with self._state_lock:
                self._job = job
            job.thread.start()
        self._changed()

    def _run_job(self, job: _Job, request: MoveRequest) -> None:
        def before_it_runs(plan, start) -> None:
            if job.stop_asked:    # STOP came before the path began: nothing moves
                raise MotionError("stopped before moving")
        request = MoveRequest(request.build_plan, kind=job.kind, name=job.name, passes=request.passes,
                              exclusive=_busy_text(job), step_names=request.step_names, on_planned=before_it_runs)
        try:
            self.last_result = self.service.run_plan(HTTP_CLIENT, request)
            self._note(f"{job.kind} {job.name}: done")
        except PantiltError as err:
            if job.stop_asked and type(err) is MotionError:   # superseded by the STOP asked for
                self._note(f"STOP: {job.kind} {job.name}: {self._rest_words()}")
            else:
                self._set_fault(err)
        except Exception as err:   # a bug: shown rather than lost in a thread
            self._set_fault(err)
        finally:
            with self._state_lock:
                self._job = None
            self._status_at_s = -math.inf
            self._changed()

    def _rest_words(self) -> str:
        state = self.service.state().live
        if state is None:
            return "stopped"
        return f"decelerated to a stop at pan {state.pan_cmd_deg:.1f} deg, tilt {state.tilt_cmd_deg:.1f} deg"

    # ------------------------------------------------------------------ the state
    def snapshot(self) -> dict:
        """The JSON-ready state the page shows (one WebSocket message, `GET /api/state`)."""
        service = self.service.state()
        with self._state_lock:
            job = self._job
            angles = self._angles
            if "live_state" in angles:
                d = angles["live_state"].as_dict()
                angles = {"pan": d["pan"], "tilt": d["tilt"], "pan_cmd": d["pan_cmd"], "tilt_cmd": d["tilt_cmd"],
                          "pan_dps": d["pan_dps"], "tilt_dps": d["tilt_dps"], "live": d}
            mode = "job" if job is not None else ("live" if service.live is not None else "idle")
            return {"version": self._version, "server_time": time.time(), "read_time": self._read_wall_s,
                    "mode": mode, **angles, "job": None if job is None else self._job_dict(job, service),
                    "servos": self._servos, "fault": self._fault, "faults": self._faults,
                    "notes": list(self._notes),
                    "limits": {"pan": [self.config.pan.min_deg, self.config.pan.max_deg],
                               "tilt": [self.config.tilt.min_deg, self.config.tilt.max_deg]},
                    "speed_dps": self.config.motion.speed_dps}

    def _job_dict(self, job: _Job, service) -> dict:
        now_s = self._clock()
        if service.move is not None and service.move.kind == job.kind:
            return service.move.as_dict(now_s) | {"elapsed_s": round(now_s - job.started_s, 2),
                                                   "stopping": job.stop_asked}
        return {"kind": job.kind, "name": job.name, "elapsed_s": round(now_s - job.started_s, 2),
                "duration_s": None, "t_s": None, "step": None, "stopping": job.stop_asked}

    def _where_now(self) -> tuple:
        state = self.snapshot()
        return state.get("pan"), state.get("tilt")

    def _on_live_state(self, state) -> None:
        """The live session's tick (its loop thread): keep the newest, poke the listeners."""
        with self._state_lock:      # the dict is made when a snapshot is asked for, not every tick
            self._angles = {"live_state": state}
            self._read_wall_s = time.time()
        self._changed()

    def _on_event(self, name: str, fields: dict) -> None:
        if name == "warning":
            self._note(fields["text"])
        elif name == "fault":
            fault = self.service.state().fault
            if fault is not None:
                self._set_fault(fault)

    # ------------------------------------------------------------------ the monitor
    def _watch(self) -> None:
        """Collect ended live sessions, close idle ones, read the servos' status when nothing runs."""
        while not self._closing.wait(MONITOR_PERIOD_S):
            try:
                self._watch_once()
            except Exception as err:   # keep watching; show what went wrong
                self._set_fault(err)

    def _watch_once(self) -> None:
        had_live = self.service.state().live is not None
        self.service.collect()
        if had_live:
            if self.service.state().live is None:
                self._changed()
            return
        now_s = self._clock()
        if self._job is None and now_s - self._status_at_s >= STATUS_PERIOD_S:
            if not self._lock.acquire(timeout=0.05):
                return
            try:
                if self._job is None and self.service.state().live is None:
                    self._read_status()
            finally:
                self._lock.release()
            self._status_at_s = self._clock()

    def _read_status(self) -> None:
        try:
            status = self.service.status()
        except PantiltError as err:
            self._set_fault(err, keep=True)
            return
        with self._state_lock:
            self._servos = readings.servo_rows(status)
            self._angles = readings.status_angles(status)
            self._read_wall_s = time.time()
            if status.problems and self._fault is None:
                self._fault = {"text": "; ".join(status.problems), "kind": "status", "servo_id": None}
        self._changed()

    def _set_fault(self, err: BaseException, keep: bool = False) -> None:
        fault = readings.fault_of(err)
        with self._state_lock:
            if keep and self._fault is not None and self._fault["text"] == fault["text"]:
                return
            self._fault = fault
            self._faults += 1
        self._changed()

    def _clear_fault(self) -> None:
        with self._state_lock:
            self._fault = None
        self.service.clear_fault()

    def _note(self, text: str) -> None:
        with self._state_lock:
            self._notes.append(text)
        self._changed()


# the move-to form's fields, as messages name them
_FORM_NAMES = {"speed": "speed", "accel": "accel", "jerk": "jerk", "duration": "duration", "rate": "rate",
               "path": "path"}


def _busy_text(job: _Job) -> str:
    return f"{job.kind} {job.name} is running: press STOP (POST /api/stop) first"
