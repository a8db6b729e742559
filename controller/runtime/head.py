"""`Head`: the pan-tilt head from Python, one bus session per open head.

    from pantilt.controller import Head
    with Head.open() as head:                      # default config: the embedded simulated bus
        result = head.move_to(pan_deg=30, tilt_deg=10, speed_dps=45)
        print(result.duration_s, head.status().joints["pan"].angle_deg)

The same session, planner and checks as the `pantilt` commands (which are built on them), so the
two cannot drift apart. Nothing prints: results are objects (`RunResult`, `Plan`, `Timeline`,
`Status`), errors are the `PantiltError` tree (controller/errors.py), and progress, the planned
move and warnings are optional callbacks. Degrees, seconds, metres.
"""
from __future__ import annotations

import math
import os
import signal
from typing import TYPE_CHECKING, Callable, Sequence

import numpy as np

from ..errors import MotionInterrupted, UsageError
from ..geometry import kinematics as kin
from ..geometry import quaternion as quat_math
from ..live.wire_json import describe
from ..motion.planner import Plan, plan_move
from ..motion.targets import (
    GREAT_CIRCLE,
    JOINT,
    PATH_KINDS,
    QUAT_NORM_TOLERANCE,
    JointTarget,
    LookAtTarget,
    QuatTarget,
    Target,
)
from ..motion.through import plan_through
from ..settings.model import (
    MAX_ACCEL_DPS2,
    MAX_DURATION_S,
    MAX_JERK_DPS3,
    MAX_RATE_HZ,
    MIN_ACCEL_DPS2,
    MIN_JERK_DPS3,
    MIN_RATE_HZ,
    MIN_SPEED_DPS,
    HeadConfig,
    accel_and_jerk,
    speed_limit_problem,
)
from .output_paths import check_output_paths, trace_outputs

# The bus side (session, control loop, status) and the sequence modules load when a head is opened
# or a sequence is given: planning one move (`pantilt move-to --dry-run`) needs neither.
if TYPE_CHECKING:
    from ..sequence.reader import SequenceFile
    from ..sequence.timeline import Timeline
    from .control_loop import RunResult, SignalLatch
    from .head_status import Status
    from .live_session import LiveSession
    from .session import PlanBuilder, ProgressFactory

# How the motion settings are named in messages: the API's keywords (the CLI passes its flags).
API_NAMES = {"speed": "speed_dps", "accel": "accel_dps2", "jerk": "jerk_dps3", "duration": "duration_s",
             "rate": "rate_hz", "path": "path"}


class Head:
    """One pan-tilt head on one bus session. Use `Head.open()` (a context manager).

    The bus opens lazily, at the first call that needs it (`move_to`, `look_at`, `home`, `run`,
    `status`, `torque`), and stays open for every later call; the servos are started (configured,
    torque on) by the first move, after it was planned from their read-back position, so a move
    refused then changes nothing on the head. `close()` (or leaving the `with` block) applies the
    configured exit policy when the head has moved, then closes the port; it is safe to call twice.
    A head that only switched torque or read status leaves the servos as they are.

    A stop signal (Ctrl-C, SIGTERM, ...) during a move decelerates the head within its limits and
    raises `MotionInterrupted`. A fault or a stop applies the exit policy and closes the bus at
    once (the next call opens it again); a refusal (`UsageError`) changes nothing.
    """

    def __init__(self, config: HeadConfig, *, progress: ProgressFactory | None = None,
                 warn: Callable[[str], None] | None = None):
        from .session import BusSession

        self.config = config
        self._session = BusSession(config, progress=progress, warn=warn)
        self._warn = warn
        self._closed = False
        self._live: LiveSession | None = None
        self._running_signals: SignalLatch | None = None   # the latch of the run under way, if any

    @classmethod
    def open(cls, config: HeadConfig | str | os.PathLike | None = None, port: str | None = None, *,
             progress: ProgressFactory | None = None, warn: Callable[[str], None] | None = None) -> "Head":
        """A head for `config` (a YAML path, a `HeadConfig`, or None: the packaged default, whose
        port is `sim`, the embedded simulated bus); `port` overrides the configuration's port.
        `progress(duration_s, step_names, start_s)` makes a per-tick progress sink for each run;
        `warn(text)` gets an exit policy that failed on close (without it, `close()` raises it)."""
        return cls(head_config(config, port), progress=progress, warn=warn)

    def __enter__(self) -> "Head":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self._close(raise_errors=exc is None)

    def close(self) -> None:
        """Apply the exit policy (after any move) and close the bus; again: nothing."""
        self._close(raise_errors=True)

    def _close(self, raise_errors: bool) -> None:
        self._closed = True
        if self._live is not None:
            live, self._live = self._live, None
            live.close(raise_errors=raise_errors)
        self._session.close(raise_errors=raise_errors)

    @property
    def closed(self) -> bool:
        return self._closed

    # ------------------------------------------------------------------ moves
    def move_to(self, pan_deg: float | None = None, tilt_deg: float | None = None, *,
                quat: Sequence[float] | None = None, look_at: Sequence[float] | None = None,
                speed_dps: float | None = None, accel_dps2: float | None = None, jerk_dps3: float | None = None,
                path: str = GREAT_CIRCLE, rate_hz: float | None = None, duration_s: float | None = None,
                trace: str | None = None, trace_max_bytes: int | None = None,
                on_planned: Callable[[Plan], None] | None = None,
                through: Sequence | None = None) -> RunResult:
        """Move to joint angles (`pan_deg`, `tilt_deg`), an orientation (`quat`: w, x, y, z; roll
        about the boresight is dropped) or a point (`look_at`: x, y, z metres, base frame), from
        wherever the head is. Motion settings default to the configuration's motion section;
        `duration_s` fixes the duration (the speed is derived; not with `speed_dps`); `path` is
        "great-circle" or "joint". `through`: waypoints passed on the way without stopping, in
        order, each a (pan_deg, tilt_deg) pair or a target (`JointTarget`, `QuatTarget`,
        `LookAtTarget`): the boresight follows a smooth curve through them (not with path "joint";
        `Plan.waypoints` gives their pass times). `trace`: a CSV with one row per control tick.
        Returns the run's `RunResult` (`duration_s`, `final_reading`, `ticks_sent`, `plan`, ...)."""
        target = make_target(pan_deg, tilt_deg, quat, look_at)
        motion = move_motion(self.config, speed_dps=speed_dps, accel_dps2=accel_dps2, jerk_dps3=jerk_dps3,
                             rate_hz=rate_hz, path=path, duration_s=duration_s)
        waypoints = make_waypoints(self.config, through, path)
        check_reachable(self.config, target)
        self._check_trace(trace, trace_max_bytes)
        return self._run(move_planner(self.config, target, motion, through=waypoints), trace_path=trace,
                         trace_max_bytes=trace_max_bytes, on_planned=on_planned)

    def look_at(self, x: float, y: float, z: float, **motion) -> RunResult:
        """Point the boresight at (x, y, z) metres in the base frame (x forward, y left, z up);
        `motion`: the keywords of `move_to`."""
        return self.move_to(look_at=(x, y, z), **motion)

    def home(self, speed_dps: float | None = None, *, trace: str | None = None,
             trace_max_bytes: int | None = None) -> RunResult:
        """Move to pan 0, tilt 0 with the configured motion settings (the speed `speed_dps` if
        given; above the slowest joint's max_velocity_dps it is refused, as `move_to` refuses it)."""
        kin.check_joint_pose(self.config, 0.0, 0.0, what="home")
        motion = home_motion(self.config, speed_dps)
        self._check_trace(trace, trace_max_bytes)
        return self._run(move_planner(self.config, HOME, motion), trace_path=trace, trace_max_bytes=trace_max_bytes)

    def run(self, sequence: SequenceFile | str | os.PathLike, *, trace: str | None = None,
            trace_max_bytes: int | None = None, passes: int | None = None,
            on_planned: Callable[[Plan], None] | None = None,
            on_pass_done: Callable[[int], None] | None = None) -> RunResult:
        """Validate, plan and run a sequence (a YAML path, a packaged example's name such as
        "patrol", or a loaded `SequenceFile`) from where the
        head is, on this head's configuration (a `config:` in the file is not used). `loop:
        forever` runs until a stop signal (`MotionInterrupted`), or `passes` passes when given;
        `on_pass_done(n)` after each pass but the last."""
        from ..sequence.reader import check_speed_limits
        from ..sequence.timeline import step_names
        from .sequence_run import SequencePlanner, check_before_the_bus

        seq = as_sequence(sequence)
        if passes is not None and (not seq.loop_forever or isinstance(passes, bool)
                                   or not isinstance(passes, int) or passes < 1):
            raise UsageError(f"passes={passes!r}: a whole number of at least 1, for a `loop: forever` sequence "
                             "(other sequences repeat with `loop: N` in the file)")
        self._check_trace(trace, trace_max_bytes, sequence=seq)
        check_speed_limits(seq, self.config)
        check_before_the_bus(seq, self.config)
        if not seq.loop_forever:
            passes = 1
        return self._run(SequencePlanner(seq, self.config), trace_path=trace, trace_max_bytes=trace_max_bytes,
                         step_names=step_names(seq), passes=passes, on_planned=on_planned,
                         on_pass_done=on_pass_done)

    def _run(self, build_plan: PlanBuilder, **options) -> RunResult:
        from .control_loop import SignalLatch

        self._check_open()
        with SignalLatch() as signals:
            self._running_signals = signals
            try:
                result = self._session.run(build_plan, signals=signals, **options)
            finally:
                self._running_signals = None
        if signals.signal_number is not None:   # came after the run had ended
            name = signal.Signals(signals.signal_number).name
            raise MotionInterrupted(f"{name} after the move had ended", signals.signal_number)
        return result

    def request_stop(self, signal_number: int = signal.SIGINT) -> bool:
        """From another thread: stop the move or sequence under way as that stop signal would (it
        decelerates within the limits and the running call raises `MotionInterrupted`). A signal
        handler only reaches a run in the main thread; this reaches one in any thread (the web
        console's STOP). False when no run is under way."""
        latch = self._running_signals
        if latch is None:
            return False
        if latch.signal_number is None:
            latch.signal_number = signal_number
        return True

    def last_heard_deg(self) -> tuple[float | None, float | None]:
        """(pan_deg, tilt_deg) as last read back on this head's bus (None: not heard yet, or no bus
        open); for a display in another thread while a move runs."""
        bus = self._session.bus
        return (None, None) if bus is None else bus.last_heard_deg()

    # ------------------------------------------------------------------ live
    def follow(self, *, rate_hz: float | None = None, trace: str | None = None,
               trace_max_bytes: int | None = None) -> LiveSession:
        """A live session (`with head.follow() as live:`): the head steered while it moves, by
        targets, jogs and stops from any thread; see `runtime/live_session.py`. Other calls on
        this head wait for it to end (they are refused meanwhile)."""
        # ruckig and the live package: only a live session needs them (the other commands start faster)
        from .live_session import LiveSession

        self._check_open()
        rate_hz = _within(API_NAMES["rate"], rate_hz, MIN_RATE_HZ, MAX_RATE_HZ, "Hz")
        self._check_trace(trace, trace_max_bytes)
        live = LiveSession(self.config, self._session, rate_hz=rate_hz, trace_path=trace,
                           trace_max_bytes=trace_max_bytes, warn=self._warn)
        self._live = live
        return live

    # ------------------------------------------------------------------ servos
    def status(self) -> Status:
        """Each joint's servo as read now (reads only): `status().joints["pan"].angle_deg`, `.ok`,
        `.problems`, `.notes`."""
        from .head_status import read_status

        self._check_open()
        return read_status(self.config, self._session.open_bus())

    def torque(self, on: bool) -> None:
        """Torque on (holds where the head is; refused when a joint is outside its limits) or off
        (limp) for both joints."""
        self._check_open()
        self._session.open_bus().set_torque(bool(on))

    # ------------------------------------------------------------------ dry runs (no bus)
    def plan_move(self, pan_deg: float | None = None, tilt_deg: float | None = None, *,
                  quat: Sequence[float] | None = None, look_at: Sequence[float] | None = None,
                  speed_dps: float | None = None, accel_dps2: float | None = None, jerk_dps3: float | None = None,
                  path: str = GREAT_CIRCLE, rate_hz: float | None = None, duration_s: float | None = None,
                  from_pan_deg: float = 0.0, from_tilt_deg: float = 0.0, through: Sequence | None = None) -> Plan:
        """The `Plan` `move_to` would run from (`from_pan_deg`, `from_tilt_deg`); nothing moves."""
        target = make_target(pan_deg, tilt_deg, quat, look_at)
        motion = move_motion(self.config, speed_dps=speed_dps, accel_dps2=accel_dps2, jerk_dps3=jerk_dps3,
                             rate_hz=rate_hz, path=path, duration_s=duration_s)
        waypoints = make_waypoints(self.config, through, path)
        check_reachable(self.config, target)
        kin.check_joint_pose(self.config, from_pan_deg, from_tilt_deg, what="start")
        return move_planner(self.config, target, motion, through=waypoints)(from_pan_deg, from_tilt_deg)

    def plan_sequence(self, sequence: SequenceFile | str | os.PathLike, *, from_pan_deg: float = 0.0,
                      from_tilt_deg: float = 0.0) -> Timeline:
        """The planned `Timeline` of one pass of a sequence from the given start; nothing moves."""
        from ..sequence.reader import check_speed_limits
        from ..sequence.timeline import check_forever_loop, plan_sequence

        seq = as_sequence(sequence)
        check_speed_limits(seq, self.config)
        kin.check_joint_pose(self.config, from_pan_deg, from_tilt_deg, what="start")
        timeline = plan_sequence(seq, self.config, from_pan_deg, from_tilt_deg)
        check_forever_loop(seq, self.config, timeline)
        return timeline

    def _check_trace(self, trace, trace_max_bytes, sequence: SequenceFile | None = None) -> None:
        """UsageError for a trace the CLI's --trace would refuse (runtime/output_paths.py): a
        directory, a device, the bus port, the configuration's or the sequence's own file."""
        if trace is None or trace == "":   # not given (as the CLI takes an empty --trace)
            return
        if not isinstance(trace, (str, os.PathLike)) or not isinstance(os.fspath(trace), str):
            raise UsageError(f"trace: give a file path (str or os.PathLike), not {trace!r}")
        inputs = [("sequence file", sequence.path if sequence else None), ("configuration file", self.config.source)]
        check_output_paths(trace_outputs("trace", trace, trace_max_bytes is not None), inputs,
                           port=self.config.bus.port)

    def _check_open(self) -> None:
        if self._closed:
            raise UsageError("this Head is closed; open a new one with Head.open()")
        if self._live is not None and self._live.running:
            raise UsageError("this Head is in a live session (follow()): steer it through that session, "
                             "or close the session first")


# ---------------------------------------------------------------------- shared with the commands
def head_config(config: HeadConfig | str | os.PathLike | None = None, port: str | None = None) -> HeadConfig:
    """The configuration: a `HeadConfig`, a YAML path, or None (the packaged default); `port`
    overrides its port."""
    from ..settings.head_file import load_config, load_default_config

    if config is None:
        head = load_default_config()
    elif isinstance(config, HeadConfig):
        head = config
    elif isinstance(config, (str, os.PathLike)):
        head = load_config(os.fspath(config))
    else:
        raise UsageError(f"config: give a YAML path, a HeadConfig or None, not {type(config).__name__}")
    if port is not None:
        if not str(port).strip():
            raise UsageError(f"port {port!r} is empty; give the serial port or pty path, or 'sim' for the "
                             "embedded simulated bus")
        head = head.with_bus(port=str(port))
    return head


def as_sequence(sequence: SequenceFile | str | os.PathLike) -> SequenceFile:
    from ..sequence.packaged import sequence_path
    from ..sequence.reader import SequenceFile, load_sequence

    if isinstance(sequence, SequenceFile):
        return sequence
    if isinstance(sequence, (str, os.PathLike)):   # a file, else a packaged example's name ("patrol")
        return load_sequence(sequence_path(os.fspath(sequence)))
    raise UsageError(f"sequence: give a YAML path or a SequenceFile, not {type(sequence).__name__}")


def make_target(pan_deg=None, tilt_deg=None, quat=None, look_at=None):
    """The one target given: JointTarget, QuatTarget or LookAtTarget; UsageError otherwise."""
    forms = [name for name, given in (("pan_deg/tilt_deg", pan_deg is not None or tilt_deg is not None),
                                      ("quat", quat is not None), ("look_at", look_at is not None)) if given]
    if len(forms) != 1:
        raise UsageError("give exactly one target: pan_deg= and tilt_deg=, quat=(w, x, y, z) or look_at=(x, y, z)"
                         + (f" (got {' and '.join(forms)})" if forms else ""))
    if forms[0] == "pan_deg/tilt_deg":
        if pan_deg is None or tilt_deg is None:
            raise UsageError("pan_deg and tilt_deg go together: give both")
        return JointTarget(_number("pan_deg", pan_deg), _number("tilt_deg", tilt_deg))
    if forms[0] == "quat":
        wxyz = _vector("quat", quat, 4)
        norm = math.sqrt(sum(c * c for c in wxyz))
        if norm > 0 and abs(norm - 1.0) > QUAT_NORM_TOLERANCE:   # zero: QuatTarget says so
            raise UsageError(f"quat has norm {norm:.4g}, not 1 (within {QUAT_NORM_TOLERANCE:g}); "
                             "give a unit quaternion (w, x, y, z)")
        return QuatTarget(wxyz)
    return LookAtTarget(_vector("look_at", look_at, 3))


def check_reachable(head: HeadConfig, target) -> None:
    """TargetError (exit 2) for a target that no pose within the joint limits reaches, from any
    start: joint angles outside the limits, a direction no joint branch points at. Called before the
    bus opens, so such a typo never even switches the torque on."""
    if isinstance(target, JointTarget):
        kin.check_joint_pose(head, target.pan_deg, target.tilt_deg)
        return
    if isinstance(target, QuatTarget):
        direction = quat_math.boresight_of(np.array(target.wxyz))
    else:
        direction = np.array(target.direction, dtype=float)
    kin.nearest_solution(head, direction, 0.0, 0.0)   # raises naming the limit when there is none


def move_motion(head: HeadConfig, *, speed_dps=None, accel_dps2=None, jerk_dps3=None, rate_hz=None,
                path: str = GREAT_CIRCLE, duration_s=None, names: dict[str, str] = API_NAMES) -> dict:
    """The keywords of `plan_move` for one move: those given, else the head's motion defaults.
    UsageError naming the setting (as `names` calls it) for a value out of range."""
    n = names
    speed_dps = _within(n["speed"], speed_dps, MIN_SPEED_DPS, math.inf, "deg/s")
    accel_dps2 = _within(n["accel"], accel_dps2, MIN_ACCEL_DPS2, MAX_ACCEL_DPS2, "deg/s^2", allow_inf=True)
    jerk_dps3 = _within(n["jerk"], jerk_dps3, MIN_JERK_DPS3, MAX_JERK_DPS3, "deg/s^3")
    rate_hz = _within(n["rate"], rate_hz, MIN_RATE_HZ, MAX_RATE_HZ, "Hz")
    duration_s = _within(n["duration"], duration_s, 0.0, MAX_DURATION_S, "s", exclusive_low=True)
    if path not in PATH_KINDS:
        raise UsageError(f"{n['path']} {path!r}: give one of {', '.join(PATH_KINDS)}")
    if jerk_dps3 is not None and accel_dps2 == math.inf:
        raise UsageError(f"{n['jerk']} needs a finite {n['accel']} ({n['accel']} inf asks for a velocity step, "
                         "no ramp to shape)")
    if duration_s is not None and speed_dps is not None:
        raise UsageError(f"give {n['speed']} or {n['duration']}, not both (with {n['duration']} the speed is "
                         "derived)")
    problem = speed_limit_problem(head, n["speed"], speed_dps) if speed_dps is not None else None
    if problem:
        raise UsageError(problem)
    motion = head.motion
    accel_dps2, jerk_dps3 = accel_and_jerk((accel_dps2, motion.accel_dps2), (jerk_dps3, motion.jerk_dps3))
    return dict(speed_dps=speed_dps if speed_dps is not None else motion.speed_dps,
                accel_dps2=accel_dps2, jerk_dps3=jerk_dps3,
                rate_hz=rate_hz if rate_hz is not None else motion.control_rate_hz,
                path_kind=path, duration_s=duration_s)


HOME = JointTarget(0.0, 0.0)


def home_motion(head: HeadConfig, speed_dps: float | None = None, name: str = "speed_dps") -> dict:
    """`plan_move`'s keywords for `home`: the configuration's motion settings, `speed_dps` if given."""
    speed_dps = _within(name, speed_dps, MIN_SPEED_DPS, math.inf, "deg/s")
    problem = speed_limit_problem(head, name, speed_dps) if speed_dps is not None else None
    if problem:    # refused as move-to refuses it, not slowed silently
        raise UsageError(problem)
    return move_motion(head, names=API_NAMES) | ({} if speed_dps is None else {"speed_dps": speed_dps})


def move_planner(head: HeadConfig, target, motion: dict, through: Sequence[Target] = ()) -> PlanBuilder:
    """The session's plan builder for one move (through `through` when given, see motion/through.py):
    plans from the start it is given."""
    if through:
        settings = {key: value for key, value in motion.items() if key != "path_kind"}

        def build_through(from_pan_deg: float, from_tilt_deg: float) -> Plan:
            return plan_through(head, from_pan_deg, from_tilt_deg, [*through, target], **settings)
        return build_through

    def build(from_pan_deg: float, from_tilt_deg: float) -> Plan:
        return plan_move(head, from_pan_deg, from_tilt_deg, target, **motion)
    return build


def make_waypoints(head: HeadConfig, through: Sequence | None, path: str = GREAT_CIRCLE) -> list[Target]:
    """`through=` as targets: (pan_deg, tilt_deg) pairs become JointTargets (checked against the
    limits), targets stay; UsageError naming the waypoint otherwise."""
    if through is None:
        return []
    if isinstance(through, (str, bytes)) or not isinstance(through, Sequence):
        raise UsageError(f"through: expected a list of waypoints, got {type(through).__name__}")
    if through and path == JOINT:
        raise UsageError("through= makes the boresight follow a smooth curve through the waypoints; "
                         "it does not go with path='joint'")
    waypoints: list[Target] = []
    for k, item in enumerate(through):
        name = f"through[{k}]"
        if isinstance(item, (JointTarget, QuatTarget, LookAtTarget)):
            waypoint = item
        else:
            pan_deg, tilt_deg = _vector(name, item, 2)
            waypoint = JointTarget(pan_deg, tilt_deg)
        if isinstance(waypoint, JointTarget):
            kin.check_joint_pose(head, waypoint.pan_deg, waypoint.tilt_deg, what=name)
        else:
            check_reachable(head, waypoint)
        waypoints.append(waypoint)
    return waypoints


def _number(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise UsageError(f"{name}: expected a number, got {value!r}")
    value = _as_float(name, value)
    if not math.isfinite(value):
        raise UsageError(f"{name}: expected a finite number, got {value:g}")
    return value


def _as_float(name: str, value) -> float:
    try:
        return float(value)
    except OverflowError:    # an int beyond any float (10**400): refused, named
        raise UsageError(f"{name}: {describe(value)} is beyond the range of a float (give a finite number)") from None


def _vector(name: str, values, size: int) -> tuple[float, ...]:
    try:
        items = list(values)
    except TypeError:
        raise UsageError(f"{name}: expected {size} numbers, got {values!r}") from None
    if len(items) != size:
        raise UsageError(f"{name}: expected {size} numbers, got {len(items)}")
    return tuple(_number(f"{name}[{i}]", v) for i, v in enumerate(items))


def _within(name: str, value, low: float, high: float, unit: str, *, allow_inf: bool = False,
            exclusive_low: bool = False) -> float | None:
    """None, or `value` as a float within low..high (`inf` only with `allow_inf`)."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise UsageError(f"{name}: expected a number in {unit}, got {value!r}")
    value = _as_float(name, value)
    if allow_inf and value == math.inf:
        return value
    if not math.isfinite(value) or value < low or (exclusive_low and value == low) or value > high:
        bound = f"more than {low:g}" if exclusive_low else f"at least {low:g}"
        if math.isfinite(high):
            bound += f" and at most {high:g}"
        raise UsageError(f"{name} {value:g}: must be {bound} {unit}" + (" (or inf)" if allow_inf else ""))
    return value
