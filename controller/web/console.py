"""The web console's core, without HTTP: one head, steered live or running a job, seen as one state.

    console = Console(head_config, sequences_dir=None)     # None: the packaged example sequences
    console.start()
    console.command({"jog": {"pan": 20}, "timeout": 0.3})   # the JSON commands of `pantilt follow`
    console.move_to({"pan": 30, "tilt": 10, "speed": 20})   # planned and run as `pantilt move-to`
    console.stop()                                          # always: a live motion or a job
    console.snapshot()                                      # the JSON-ready state the page shows
    console.close()

The head is in one of three modes. *live*: a live session (`Head.follow()`) takes jogs, targets and
clicks on the sky chart; it is opened by the first such command and closed again once the head has
rested a while (so the servos' temperatures and voltages can be read). *job*: a move, home or a
sequence runs in a worker thread exactly as the CLI runs it; STOP reaches it through
`Head.request_stop()` (decelerate within the limits, as a Ctrl-C would). *idle*: nothing runs; the
servos' status is read once a second. Every head call is serialised by one lock; the control loop
itself never waits for a browser: it hands each tick's state over (`_on_live_state`) and goes on.

A fault (a servo that stops answering, a hardware error, ...) ends the live session or the job in
the CLI's defined state (decelerated, exit policy applied); the console keeps the error's text, as
the CLI words it, until the next motion command.
"""
from __future__ import annotations

import math
import os
import signal
import threading
import time
from collections import deque
from dataclasses import dataclass
from importlib import resources
from typing import Any, Callable

from ..errors import MotionInterrupted, PantiltError, ServoError, UsageError
from ..live.commands import StopCommand, TargetCommand, parse_command
from ..motion.targets import JointTarget, RelativeTarget
from ..runtime.control_loop import TickInfo
from ..runtime.head import Head, check_reachable, home_motion, make_target, move_motion
from ..settings.model import HeadConfig

PACKAGED_SEQUENCES = "pantilt.config.sequences"
LIVE_IDLE_CLOSE_S = 3.0      # a live session resting this long without a command is closed
STATUS_PERIOD_S = 1.0        # servo status (temperature, voltage, errors) read this often when idle
MONITOR_PERIOD_S = 0.05
STOP_SIGNAL = signal.SIGINT  # what STOP asks of a running job (it decelerates as on a Ctrl-C)


class Busy(UsageError):
    """The head is running a job; only STOP is taken meanwhile."""


@dataclass
class _Job:
    kind: str                     # "move", "home" or "sequence"
    name: str
    thread: threading.Thread
    started_s: float
    duration_s: float | None = None
    step_names: list[str] | None = None
    tick: TickInfo | None = None
    stop_asked: bool = False
    head: Head | None = None      # the job's own head (its bus session), while it runs


class Console:
    """See the module docstring. Thread-safe; `start()` then `close()`."""

    def __init__(self, config: HeadConfig, *, sequences_dir: str | None = None,
                 clock: Callable[[], float] = time.monotonic):
        self.config = config
        self.sequences_dir = sequences_dir or str(resources.files(PACKAGED_SEQUENCES))
        self._clock = clock
        # One Head (one bus session) per activity, closed when it ends, so its exit policy is applied
        # then (the Bus Watchdog switched off, torque as `on_exit` says) and not left armed while idle.
        self._planner = Head(config)            # dry runs only: never opens the bus
        self._idle_head: Head | None = None     # status and torque while nothing moves
        self._live_head: Head | None = None
        self._lock = threading.RLock()          # every head call
        self._state_lock = threading.Lock()     # the snapshot's parts
        self._live = None
        self._live_quiet_since_s = 0.0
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
        self.last_result = None                  # the last job's RunResult (benchmarks read it)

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
        deadline_s = time.monotonic() + 30.0
        while job is not None and job.thread.is_alive() and time.monotonic() < deadline_s:
            self.stop()      # again, until the run has taken it (see `_watch_once`)
            job.thread.join(0.1)
        if self._monitor is not None:
            self._monitor.join(5.0)
        with self._lock:
            self._close_live()
            self._release_idle_head()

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
    def command(self, obj: Any) -> None:
        """A live command (the JSON of `pantilt follow`); CommandError (a UsageError) names the key at
        fault, Busy while a job runs; an absolute target no pose within the limits reaches is refused
        (TargetError) before anything moves."""
        command = parse_command(obj)
        if isinstance(command, StopCommand):
            self.stop()
            return
        if isinstance(command, TargetCommand) and not isinstance(command.target, RelativeTarget):
            check_reachable(self.config, command.target)   # joint angles beyond a limit: refused, not clamped
        self._refuse_if_busy()
        with self._lock:
            self._refuse_if_busy()
            live = self._ensure_live()
            if isinstance(command, TargetCommand) and isinstance(command.target, RelativeTarget):
                _check_offset(self.config, live.state(), command.target)   # beyond a limit: refused, not clamped
            live.command(command)
            self._live_quiet_since_s = self._clock()

    def stop(self) -> str:
        """Decelerate whatever moves to rest within the limits; never refused. What was stopped."""
        job = self._job
        if job is not None:
            job.stop_asked = True
            if job.head is not None:
                job.head.request_stop(STOP_SIGNAL)
            return job.kind
        live = self._live
        if live is not None and live.running:
            try:
                live.stop()
            except PantiltError:
                pass        # it has ended already (a fault): nothing moves
            return "live"
        return "nothing"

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
                        lambda head: head.move_to(target.pan_deg, target.tilt_deg, speed_dps=body.get("speed")))

    def home(self, body: Any = None) -> None:
        speed = (body or {}).get("speed") if isinstance(body, dict) else None
        home_motion(self.config, speed, name="speed")
        self._start_job("home", "to pan 0, tilt 0", lambda head: head.home(speed_dps=speed))

    def run_sequence(self, name: str, *, passes: int | None = None) -> None:
        from ..runtime.sequence_run import check_before_the_bus
        from ..sequence.reader import check_speed_limits

        seq = _load(self.sequence_path(name))
        check_speed_limits(seq, self.config)       # what `Head.run` checks first, here: a 400, not a fault
        check_before_the_bus(seq, self.config)
        self._start_job("sequence", name, lambda head: head.run(seq, passes=passes))

    def torque(self, on: Any) -> None:
        if not isinstance(on, bool):
            raise UsageError(f"on: expected true or false, got {on!r}")
        self._refuse_if_busy()
        with self._lock:
            self._refuse_if_busy()
            self._close_live()
            self._clear_fault()
            try:
                self._idle().torque(on)
            except PantiltError as err:
                self._set_fault(err)
                raise
        self._status_at_s = -math.inf      # show it at once

    # ------------------------------------------------------------------ sequences (the folder only)
    def sequences(self) -> list[dict]:
        from ..report.sequences import description

        found = []
        for entry in sorted(os.listdir(self.sequences_dir)):
            path = os.path.join(self.sequences_dir, entry)
            if entry.endswith(".yaml") and os.path.isfile(path):
                try:
                    text = description(path)
                    problem = None
                except PantiltError as err:
                    text, problem = "", str(err)
                found.append({"name": entry[:-len(".yaml")], "description": text, "problem": problem})
        return found

    def sequence_path(self, name: Any) -> str:
        """The file of sequence `name` in the folder; UsageError for any other name (no paths)."""
        names = {s["name"] for s in self.sequences()}
        if not isinstance(name, str) or name not in names:
            raise UsageError(f"no sequence {name!r} in {self.sequences_dir} (known: {', '.join(sorted(names))})")
        return os.path.join(self.sequences_dir, name + ".yaml")

    def dry_run(self, name: str) -> dict:
        """The plan of one pass from where the head is (as `pantilt run NAME --dry-run` lists it)."""
        timeline = self._timeline(name)
        plan = timeline.plan
        return {"name": name, "duration_s": round(timeline.duration_s, 3), "rate_hz": timeline.rate_hz,
                "moves": timeline.n_moves, "waits": timeline.n_waits, "loop_forever": timeline.loop_forever,
                "peak_pan_dps": round(float(plan.peak_pan_speed_dps), 2),
                "peak_tilt_dps": round(float(plan.peak_tilt_speed_dps), 2),
                "steps": [{"n": s.index + 1, "kind": s.kind, "name": s.name, "start_s": round(s.start_s, 3),
                           "duration_s": round(s.duration_s, 3), "pan": round(s.to_pan_deg, 2),
                           "tilt": round(s.to_tilt_deg, 2)} for s in timeline.steps[:200]]}

    def plot_png(self, name: str) -> bytes:
        """The dry-run plot (angles, speeds, sky chart) as `pantilt run NAME --dry-run --plot` draws it."""
        import io

        from ..report.plot import plot_trace, require_matplotlib
        from ..sequence.timeline import plan_columns

        require_matplotlib()
        timeline = self._timeline(name)
        buffer = io.BytesIO()
        plot_trace(plan_columns(timeline.plan), buffer, step_names=timeline.step_names,   # type: ignore[arg-type]
                   title=f"{name} (planned)")
        return buffer.getvalue()

    def _timeline(self, name: str):
        path = self.sequence_path(name)
        state = self.snapshot()
        pan, tilt = state.get("pan"), state.get("tilt")
        return self._planner.plan_sequence(_load(path), from_pan_deg=pan if pan is not None else 0.0,
                                       from_tilt_deg=tilt if tilt is not None else 0.0)

    # ------------------------------------------------------------------ the state
    def snapshot(self) -> dict:
        """The JSON-ready state the page shows (one WebSocket message, `GET /api/state`)."""
        with self._state_lock:
            job = self._job
            angles = self._angles
            if "live_state" in angles:
                d = angles["live_state"].as_dict()
                angles = {"pan": d["pan"], "tilt": d["tilt"], "pan_cmd": d["pan_cmd"], "tilt_cmd": d["tilt_cmd"],
                          "pan_dps": d["pan_dps"], "tilt_dps": d["tilt_dps"], "live": d}
            return {"version": self._version, "server_time": time.time(), "read_time": self._read_wall_s,
                    "mode": "job" if job is not None else ("live" if self._live is not None else "idle"),
                    **angles,
                    "job": None if job is None else _job_dict(job, self._clock()),
                    "servos": self._servos, "fault": self._fault, "faults": self._faults,
                    "notes": list(self._notes),
                    "limits": {"pan": [self.config.pan.min_deg, self.config.pan.max_deg],
                               "tilt": [self.config.tilt.min_deg, self.config.tilt.max_deg]},
                    "speed_dps": self.config.motion.speed_dps}

    def _on_live_state(self, state) -> None:
        """The live session's tick (its loop thread): keep the newest, poke the listeners."""
        with self._state_lock:      # the dict is made when a snapshot is asked for, not every tick
            self._angles = {"live_state": state}
            self._read_wall_s = time.time()
        self._changed()

    def _progress_factory(self, duration_s, step_names, start_s):
        job = self._job
        if job is not None:
            job.duration_s, job.step_names = duration_s, list(step_names) if step_names else None
        last: list[TickInfo] = []

        def sink(tick: TickInfo) -> None:
            pan, tilt = None, None
            if job is not None:
                job.tick = tick
                if job.head is not None:
                    pan, tilt = job.head.last_heard_deg()
            rates: list[float | None] = [None, None]
            if last and tick.t_s > last[0].t_s:   # the commanded joint rates, deg/s
                dt_s = tick.t_s - last[0].t_s
                rates = [(tick.pan_cmd_deg - last[0].pan_cmd_deg) / dt_s,
                         (tick.tilt_cmd_deg - last[0].tilt_cmd_deg) / dt_s]
            last[:] = [tick]
            with self._state_lock:
                self._angles = {"pan": _num(pan), "tilt": _num(tilt), "pan_cmd": _num(tick.pan_cmd_deg),
                                "tilt_cmd": _num(tick.tilt_cmd_deg), "pan_dps": _num(rates[0]),
                                "tilt_dps": _num(rates[1]), "live": None}
                self._read_wall_s = time.time()
            self._changed()
        return sink

    # ------------------------------------------------------------------ internals
    def _refuse_if_busy(self) -> None:
        job = self._job
        if job is not None:
            raise Busy(f"{job.kind} {job.name} is running: press STOP (POST /api/stop) first")

    def _ensure_live(self):
        live = self._live
        if live is not None and live.running:
            return live
        self._end_live()
        self._release_idle_head()
        self._clear_fault()
        head = Head(self.config, warn=self._note)
        live = head.follow()
        live.on_state = self._on_live_state
        try:
            live.start()
        except PantiltError as err:
            _close_quietly(head)
            self._set_fault(err)
            raise
        self._live, self._live_head = live, head
        self._changed()
        return live

    def _end_live(self) -> None:
        """Collect a live session that has ended (a fault): its error becomes the fault shown."""
        live, self._live = self._live, None
        head, self._live_head = self._live_head, None
        if live is None:
            return
        try:
            live.close()
        except PantiltError as err:
            self._set_fault(err)
        if head is not None:
            _close_quietly(head)    # its bus session was closed by the live session
        self._changed()

    def _close_live(self) -> None:
        self._end_live()

    def _idle(self) -> Head:
        if self._idle_head is None:
            self._idle_head = Head(self.config, warn=self._note)
        return self._idle_head

    def _release_idle_head(self) -> None:
        head, self._idle_head = self._idle_head, None
        if head is not None:
            try:
                head.close()
            except PantiltError as err:
                self._set_fault(err)

    def _start_job(self, kind: str, name: str, work: Callable[[Head], Any]) -> None:
        self._refuse_if_busy()
        with self._lock:
            self._refuse_if_busy()
            self._close_live()
            self._release_idle_head()
            self._clear_fault()
            thread = threading.Thread(target=self._run_job, name=f"pantilt-web-{kind}", daemon=True)
            job = _Job(kind, name, thread, self._clock())
            job.head = Head(self.config, progress=self._progress_factory, warn=self._note)
            self._job = job
            self._job_work = work
            thread.start()
        self._changed()

    def _run_job(self) -> None:
        job = self._job
        assert job is not None
        head = job.head
        assert head is not None
        try:   # not under the lock: while `_job` is set, every other head call is refused
            if job.stop_asked:    # STOP came before the run began: nothing moves
                raise MotionInterrupted("stopped before moving", STOP_SIGNAL)
            try:
                self.last_result = self._job_work(head)
            finally:
                head.close()      # the exit policy, now: nothing is left armed while idle
            self._note(f"{job.kind} {job.name}: done")
        except MotionInterrupted as err:
            if job.stop_asked:
                self._note(f"STOP: {job.kind} {job.name}: {str(err).split(': ', 1)[-1]}")
            else:
                self._set_fault(err)
        except PantiltError as err:
            self._set_fault(err)
        except Exception as err:   # a bug: shown rather than lost in a thread
            self._set_fault(err)
        finally:
            with self._state_lock:
                self._job = None
            self._status_at_s = -math.inf
            self._changed()

    def _watch(self) -> None:
        """Collect ended live sessions, close idle ones, read the servos' status when nothing runs."""
        while not self._closing.wait(MONITOR_PERIOD_S):
            try:
                self._watch_once()
            except Exception as err:   # keep watching; show what went wrong
                self._set_fault(err)

    def _watch_once(self) -> None:
        now_s = self._clock()
        job = self._job
        if job is not None and job.stop_asked and job.head is not None:
            job.head.request_stop(STOP_SIGNAL)   # again: a STOP may have come before the run took its latch
        live = self._live
        if live is not None:
            if not live.running:
                with self._lock:
                    self._end_live()
                return
            state = live.state()
            if state.mode != "hold" or not state.settled:
                self._live_quiet_since_s = now_s
            elif now_s - self._live_quiet_since_s > LIVE_IDLE_CLOSE_S:
                with self._lock:
                    if self._live is live and now_s - self._live_quiet_since_s > LIVE_IDLE_CLOSE_S:
                        self._close_live()
            return
        if self._job is None and now_s - self._status_at_s >= STATUS_PERIOD_S:
            if not self._lock.acquire(timeout=0.05):
                return
            try:
                if self._job is None and self._live is None:
                    self._read_status()
            finally:
                self._lock.release()
            self._status_at_s = self._clock()

    def _read_status(self) -> None:
        try:
            status = self._idle().status()
        except PantiltError as err:
            self._set_fault(err, keep=True)
            return
        servos = [{"id": s.servo_id, "joint": s.joint, "answering": s.answering, "torque_on": s.torque_on,
                   "angle_deg": _num(s.angle_deg), "velocity_dps": _num(s.velocity_dps),
                   "temperature_c": _num(s.temperature_c), "voltage_v": _num(s.voltage_v),
                   "hardware_errors": list(s.hardware_errors), "counters": dict(s.counters)}
                  for s in status.servos]
        joints = status.joints
        with self._state_lock:
            self._servos = servos
            pan, tilt = joints["pan"].angle_deg, joints["tilt"].angle_deg
            self._angles = {"pan": _num(pan), "tilt": _num(tilt), "pan_cmd": None, "tilt_cmd": None,
                            "pan_dps": _num(joints["pan"].velocity_dps), "tilt_dps": _num(joints["tilt"].velocity_dps),
                            "live": None}
            self._read_wall_s = time.time()
            if status.problems and self._fault is None:
                self._fault = {"text": "; ".join(status.problems), "kind": "status", "servo_id": None}
        self._changed()

    def _set_fault(self, err: BaseException, keep: bool = False) -> None:
        text = str(err) if isinstance(err, PantiltError) else f"internal error: {type(err).__name__}: {err}"
        with self._state_lock:
            if keep and self._fault is not None and self._fault["text"] == text:
                return
            self._fault = {"text": text, "kind": type(err).__name__,
                           "servo_id": getattr(err, "servo_id", None) if isinstance(err, ServoError) else None,
                           "exit_code": getattr(err, "exit_code", 1)}
            self._faults += 1
        self._changed()

    def _clear_fault(self) -> None:
        with self._state_lock:
            self._fault = None

    def _note(self, text: str) -> None:
        with self._state_lock:
            self._notes.append(text)
        self._changed()


# the move-to form's fields, as messages name them
_FORM_NAMES = {"speed": "speed", "accel": "accel", "jerk": "jerk", "duration": "duration", "rate": "rate",
               "path": "path"}


def _check_offset(config: HeadConfig, state, offset: RelativeTarget) -> None:
    """TargetError when the offset, from the current target (else the commanded pose), leaves the limits."""
    pan_deg, tilt_deg = state.target if state.target is not None else (state.pan_cmd_deg, state.tilt_cmd_deg)
    if math.isfinite(pan_deg) and math.isfinite(tilt_deg):
        check_reachable(config, JointTarget(pan_deg + offset.dpan_deg, tilt_deg + offset.dtilt_deg))


def _close_quietly(head: Head) -> None:
    """Close a head whose error was reported already."""
    try:
        head.close()
    except PantiltError:
        pass


def _load(path: str):
    from ..sequence.reader import load_sequence
    return load_sequence(path)


def _job_dict(job: _Job, now_s: float) -> dict:
    tick = job.tick
    step = None
    if tick is not None and tick.step is not None and job.step_names and 0 <= tick.step < len(job.step_names):
        step = job.step_names[tick.step]
    return {"kind": job.kind, "name": job.name, "elapsed_s": round(now_s - job.started_s, 2),
            "duration_s": None if job.duration_s is None else round(job.duration_s, 2),
            "t_s": None if tick is None else round(tick.t_s, 2), "step": step, "stopping": job.stop_asked}


def _num(value) -> float | None:
    return None if value is None or not math.isfinite(value) else round(float(value), 4)
