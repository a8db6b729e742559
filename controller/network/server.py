"""`HeadServer`: one head's live session served on Zenoh under `<prefix>/<name>/` (see __init__).

The head runs one live session (`Head.follow()`) for as long as it is served: the `target` key
feeds it, `move_to`, `home` and `run` are planned exactly as the local commands plan them (from the
commanded pose, at rest) and run as planned paths in it, `status` reads the servos between two of
its ticks. So nothing but the live session's loop ever talks to the bus.

Safety: every request is validated as on the command line; a refusal is a reply (and an event),
never a crash. A payload that is not a command is counted and logged with its key. When the head
loses its last Zenoh link (the router gone, the network split, the controlling peer gone) while it
follows, jogs or runs a path, it stops within its acceleration limits (the dead-man) and publishes
why on `events` when a link is back.
"""
from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from ..errors import MotionError, PantiltError, UsageError
from ..geometry import mount as mount_math
from ..live.commands import parse_command
from ..live.generator import PlannedPath
from ..live.wire_json import boolean, describe, known_keys
from ..runtime.head import (
    API_NAMES,
    HOME,
    Head,
    check_reachable,
    home_motion,
    make_target,
    move_motion,
    move_planner,
)
from ..runtime.head_status import read_status
from ..runtime.live_session import LiveSession, LiveState
from ..settings.model import HeadConfig
from . import wire
from .zenoh_setup import NetworkOptions, check_exposure, check_name, open_session

DEFAULT_STATE_RATE_HZ = 50.0
MAX_STATE_RATE_HZ = 1000.0
LINK_CHECK_PERIOD_S = 0.1
REST_TIMEOUT_S = 10.0        # a stop before a planned move must come to rest within this
MOVING_MODES = ("track", "jog", "planned")
_MOVE_KEYS = {"pan", "tilt", "quat", "look_at", "frame", "speed_dps", "accel_dps2", "jerk_dps3", "path",
              "duration_s", "start_delay_s", "dry_run"}
_OP_KEYS: dict[str, set[str]] = {
    "move_to": _MOVE_KEYS, "home": {"speed_dps", "start_delay_s"}, "run": {"sequence"}, "stop": set(),
    "torque": {"on"}, "status": set(), "describe": set(),
}
MAX_START_DELAY_S = 10.0


@dataclass(frozen=True)
class CommandTexts:
    """The words the local commands print, for the replies' `lines` (the CLI passes its own, so a
    remote command prints what the local one does; without them the replies carry results only).
    `move_summary(plan, from_pan_deg, from_tilt_deg, motion, quat_target)`: move-to's paragraph."""

    move_summary: Callable[..., str] | None = None
    simulated_note: str = ""


class HeadKeys:
    """The keys of one head: `<prefix>/<name>/{state,target,cmd,events}`."""

    def __init__(self, prefix: str, name: str):
        self.prefix, self.name = prefix, name
        base = f"{prefix}/{name}"
        self.state, self.target, self.cmd, self.events = (f"{base}/{k}" for k in ("state", "target", "cmd", "events"))


class HeadServer:
    """Serve `config`'s head as `name` on the network `options` describe. `start()`, then `close()`
    (or a `with` block). `log(text)` gets one line per refusal, malformed payload and event."""

    def __init__(self, config: HeadConfig, name: str, options: NetworkOptions, *,
                 state_rate_hz: float = DEFAULT_STATE_RATE_HZ, sequences_dir: str | None = None,
                 log: Callable[[str], None] | None = None, texts: CommandTexts = CommandTexts()):
        if not (isinstance(state_rate_hz, (int, float)) and 0 < state_rate_hz <= MAX_STATE_RATE_HZ):
            raise UsageError(f"--state-rate {state_rate_hz!r}: give more than 0 and at most {MAX_STATE_RATE_HZ:g} Hz")
        self.config = config
        self.name = check_name(name)
        self.options = options
        self.keys = HeadKeys(options.prefix, name)
        self.state_period_s = 1.0 / float(state_rate_hz)
        self.sequences_dir = sequences_dir
        self.texts = texts
        self._log = log or (lambda text: None)
        self._head = Head(config, warn=lambda text: self._event("warning", text=text))
        self._lock = threading.RLock()          # the live session's lifetime (start, torque off, fault)
        self._live: LiveSession | None = None
        self._torque_on = True
        self._motion_number = 0                 # each new motion command supersedes the one before
        self._superseded_by = ""
        self.counters = {"malformed": 0, "refused": 0, "foreign": 0, "commands": 0, "queries": 0, "deadman_stops": 0}
        self.faults: list[str] = []
        self._last_fault: tuple[LiveSession, PantiltError] | None = None   # what ended which live session
        self._pending_events: list[dict] = []   # said when a link is back (the dead-man's reason)
        self.deadman: str | None = None         # why the dead-man last stopped the head (until the next command)
        self._quit = threading.Event()
        self._session: Any = None
        self._declared: list[Any] = []
        self._publisher: threading.Thread | None = None
        self.failure: BaseException | None = None   # what ended serving (a signal in the live session)

    # ------------------------------------------------------------------ lifetime
    def __enter__(self) -> "HeadServer":
        self.start()
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close()

    def start(self) -> None:
        """Start the head (servos surveyed and started: a refusal changes nothing) and serve it."""
        check_exposure(self.options, serving=True)   # an unauthenticated wide listen: refused before the head
        self._start_live_off_main_thread()
        try:
            self._session = open_session(self.options, serving=True, warn=self._log)
            s = self._session
            self._state_pub = s.declare_publisher(self.keys.state)
            self._events_pub = s.declare_publisher(self.keys.events)
            self._declared = [self._state_pub, self._events_pub,
                              s.declare_subscriber(self.keys.target, self._on_target),
                              s.declare_queryable(self.keys.cmd, self._on_query)]
        except BaseException:
            self.close()
            raise
        self._publisher = threading.Thread(target=self._publish_loop, name="pantilt-zenoh-state", daemon=True)
        self._publisher.start()
        self._event("serving", text=f"serving {self.keys.prefix}/{self.name}/")

    def close(self) -> None:
        """Stop the head within its limits, apply the exit policy, leave the network; safe twice."""
        self._quit.set()
        if self._publisher is not None:
            self._publisher.join(5.0)
            self._publisher = None
        for entity in self._declared:
            try:
                entity.undeclare()
            except Exception:  # already gone with the session
                pass
        self._declared = []
        session, self._session = self._session, None
        if session is not None:
            session.close()
        with self._lock:
            live, self._live = self._live, None
        try:
            if live is not None:
                live.close()
        finally:
            self._head.close()

    # ------------------------------------------------------------------ the live session
    def _ensure_live(self) -> LiveSession:
        with self._lock:
            if self._live is not None and self._live.running:
                return self._live
            if self._live is not None:       # ended by a fault: said by the publisher; start again
                self._end_live()
            live = self._head.follow()
            live.start()
            self._live, self._torque_on = live, True
            return live

    def _start_live_off_main_thread(self) -> None:
        """The first live session, started from a thread of its own: the session's signal latch is
        then not installed, and stop signals stay with the caller (who closes the server)."""
        failure: list[BaseException] = []

        def start() -> None:
            try:
                self._ensure_live()
            except BaseException as err:   # handed to the caller below
                failure.append(err)
        thread = threading.Thread(target=start, name="pantilt-zenoh-start")
        thread.start()
        thread.join()
        if failure:
            raise failure[0]

    def _end_live(self) -> None:
        live, self._live = self._live, None
        if live is None:
            return
        try:
            live.close()
        except PantiltError as err:
            self._last_fault = (live, err)
            self.faults.append(str(err))
            del self.faults[:-20]
            self._event("fault", error=str(err), kind=type(err).__name__, exit_code=err.exit_code)

    def _supersede(self, why: str = "a later command (a target or another cmd)") -> int:
        """A new motion: a cmd still waiting for its arrival replies that it was superseded, and why."""
        with self._lock:
            self._motion_number += 1
            self._superseded_by = why
            self.deadman = None
            return self._motion_number

    # ------------------------------------------------------------------ target (subscriber)
    def _on_target(self, sample) -> None:
        key = str(sample.key_expr)
        if key != self.keys.target:      # a wildcard put: not addressed to this head by name
            self.counters["foreign"] += 1
            self._log(f"{key}: ignored: not addressed to {self.name} by name")
            return
        try:
            command = self._command_of(wire.decode(sample.payload.to_bytes()))
        except wire.PayloadError as err:
            self.counters["malformed"] += 1
            self._log(f"{key}: malformed payload: {err} ({self.counters['malformed']} so far)")
            return
        except UsageError as err:
            self.counters["refused"] += 1
            self._log(f"{key}: refused: {err}")
            self._event("refused", key=key, error=str(err))
            return
        except Exception as err:   # never raised into Zenoh's callback: a payload no check foresaw
            self.counters["malformed"] += 1
            self._log(f"{key}: malformed payload: {type(err).__name__}: {err} ({self.counters['malformed']} so far)")
            return
        try:
            self._supersede()
            self._ensure_live().command(command)
            self.counters["commands"] += 1
        except PantiltError as err:
            self._log(f"{key}: {err}")
            self._event("refused", key=key, error=str(err))
        except Exception as err:   # a bug: said, not raised into Zenoh's callback
            self._log(f"{key}: not taken: {type(err).__name__}: {err}")
            self._event("failed", key=key, error=f"{type(err).__name__}: {err}")

    def _command_of(self, obj: dict):
        """A live command from its JSON, with `frame: world` points turned into the base frame."""
        if check_frame(obj) == "world":
            return parse_command(self._to_base_frame({k: v for k, v in obj.items() if k != "frame"}))
        return parse_command({k: v for k, v in obj.items() if k != "frame"})

    def _to_base_frame(self, obj: dict) -> dict:
        point = wire_vector("look_at", obj["look_at"])
        obj["look_at"] = list(mount_math.world_to_base(self.config.mount, point))
        if "omega" in obj:   # a direction's angular velocity turns with the mount, it is not displaced
            rotation = mount_math.base_to_world_rotation(self.config.mount)
            obj["omega"] = (rotation.T @ np.asarray(wire_vector("omega", obj["omega"]))).tolist()
        return obj

    # ------------------------------------------------------------------ cmd (queryable)
    def _on_query(self, query) -> None:
        self.counters["queries"] += 1
        threading.Thread(target=self._answer, args=(query,), name="pantilt-zenoh-cmd", daemon=True).start()

    def _answer(self, query) -> None:
        def reply(doc: dict) -> None:
            query.reply(self.keys.cmd, wire.encode(doc))
        try:
            try:
                payload = query.payload
                if payload is None:
                    raise wire.PayloadError('no payload: send {"op": ...}')
                request = wire.decode(payload.to_bytes())
                op = request.get("op")
                if op != "describe" and str(query.key_expr) != self.keys.cmd:
                    self.counters["foreign"] += 1
                    raise UsageError(f"{query.key_expr}: {describe(op)} must name the head: send it to {self.keys.cmd}")
                result = self._handle(request, lambda doc: reply({"phase": "planned", "ok": True} | doc))
                reply({"phase": "done", "ok": True} | result)
            except wire.PayloadError as err:
                self.counters["malformed"] += 1
                self._log(f"{self.keys.cmd}: malformed payload: {err}")
                reply(wire.error_reply(err))
            except PantiltError as err:
                if isinstance(err, UsageError):
                    self.counters["refused"] += 1
                self._event("refused" if isinstance(err, UsageError) else "failed", key=self.keys.cmd, error=str(err))
                reply(wire.error_reply(err))
            except Exception as err:   # a request no check foresaw: still an error reply, never silence
                self._log(f"{self.keys.cmd}: internal error: {type(err).__name__}: {err}")
                self._event("failed", key=self.keys.cmd, error=f"{type(err).__name__}: {err}")
                reply(wire.error_reply(MotionError(f"internal error: {type(err).__name__}: {err}")))
        except Exception as err:   # the session went away while replying: nobody to tell
            self._log(f"{self.keys.cmd}: reply not sent: {err}")
        finally:
            query.drop()

    def _handle(self, request: dict, planned: Callable[[dict], None]) -> dict:
        op = request.get("op")
        if not isinstance(op, str) or op not in _OP_KEYS:
            raise UsageError(f"op {describe(op)}: give one of {', '.join(_OP_KEYS)}")
        known_keys({k: v for k, v in request.items() if k != "op"}, _OP_KEYS[op], op)
        return getattr(self, f"_op_{op}")(request, planned)

    def _op_describe(self, request: dict, planned) -> dict:
        return {"result": self.describe()}

    def describe(self) -> dict:
        mount = self.config.mount
        return {"name": self.name, "prefix": self.keys.prefix, "port": self.config.bus.port,
                "simulated": self.config.bus.port == "sim", "state": self.state_document(),
                "mount": {"position_m": list(mount.position_m), "yaw_deg": mount.yaw_deg,
                          "pitch_deg": mount.pitch_deg, "roll_deg": mount.roll_deg}}

    def _op_move_to(self, request: dict, planned) -> dict:
        frame = request.get("frame", "head")
        if frame not in ("head", "world"):
            raise UsageError(f"frame {frame!r}: give head or world")
        look_at = request.get("look_at")
        if frame == "world":
            if look_at is None:
                raise UsageError("frame world goes with look_at (a world point, metres)")
            look_at = mount_math.world_to_base(self.config.mount, wire_vector("look_at", look_at))
        target = make_target(request.get("pan"), request.get("tilt"), request.get("quat"), look_at)
        motion = move_motion(self.config, speed_dps=request.get("speed_dps"), accel_dps2=request.get("accel_dps2"),
                             jerk_dps3=request.get("jerk_dps3"), path=request.get("path", "great-circle"),
                             duration_s=request.get("duration_s"), names=API_NAMES)
        check_reachable(self.config, target)
        from ..motion.targets import QuatTarget

        def describe(plan, from_pan, from_tilt) -> str | None:
            summary = self.texts.move_summary
            if summary is None:
                return None
            return summary(plan, from_pan, from_tilt, motion, quat_target=isinstance(target, QuatTarget))
        build = move_planner(self.config, target, motion)
        if boolean("dry_run", request.get("dry_run", False)):   # planned from where the head is now; nothing moves
            state = self._ensure_live().state()
            plan = build(state.pan_cmd_deg, state.tilt_cmd_deg)
            text = describe(plan, state.pan_cmd_deg, state.tilt_cmd_deg)
            return {"lines": [] if text is None else [["stdout", text]],
                    "result": {"duration_s": plan.duration_s}}
        return self._run_path(request, build, describe, planned)

    def _op_home(self, request: dict, planned) -> dict:
        from ..geometry.kinematics import check_joint_pose

        check_joint_pose(self.config, 0.0, 0.0, what="home")
        motion = home_motion(self.config, request.get("speed_dps"))
        return self._run_path(request, move_planner(self.config, HOME, motion), None, planned)

    def _op_run(self, request: dict, planned) -> dict:
        from ..sequence.reader import check_speed_limits, load_sequence
        from ..sequence.timeline import plan_sequence
        from .sequences import find_sequence

        seq = load_sequence(find_sequence(request.get("sequence"), self.sequences_dir))
        check_speed_limits(seq, self.config)
        from ..runtime.sequence_run import check_before_the_bus

        check_before_the_bus(seq, self.config)
        if seq.loop_forever:
            raise UsageError(f"{seq.path}: loop: forever does not run on a served head (it would never reply); "
                             "give the sequence a loop: N")
        label = seq.name or str(request.get("sequence"))
        return self._run_path(request, lambda pan, tilt: plan_sequence(seq, self.config, pan, tilt).plan, None,
                              planned, label=label)

    def _run_path(self, request: dict, build_plan, describe, planned, *, label: str = "") -> dict:
        """Plan from the commanded pose at rest, run it in the live session, wait for the arrival."""
        received_s = time.monotonic()
        delay_s = request.get("start_delay_s", 0.0)
        if isinstance(delay_s, bool) or not isinstance(delay_s, (int, float)) or not 0 <= delay_s <= MAX_START_DELAY_S:
            raise UsageError(f"start_delay_s {delay_s!r}: give 0 to {MAX_START_DELAY_S:g} s")
        live = self._ensure_live()
        number = self._supersede()
        start = self._at_rest(live)
        plan = build_plan(start.pan_cmd_deg, start.tilt_cmd_deg)
        pan_deg, tilt_deg = _at_rate(plan, live.rate_hz)
        lines = self._simulated_lines()
        text = None if describe is None else describe(plan, start.pan_cmd_deg, start.tilt_cmd_deg)
        if text is not None:
            lines.append(["stdout", text])
        if lines:
            planned({"lines": lines})
        if self._motion_number != number:
            raise MotionError(f"superseded by {self._superseded_by} before it started")
        wait_s = received_s + float(delay_s) - time.monotonic()
        if wait_s > 0:
            time.sleep(wait_s)
        before = live.state()
        started_unix_s = time.time()
        try:
            live.follow_path(PlannedPath(pan_deg, tilt_deg))
            path_end_unix_s = self._wait_path_end(live, before.ticks)
            settled = live.wait_settled(plan.duration_s + self.config.motion.settle_timeout_s + 1.0)
        except UsageError:   # "this live session has ended": say what ended it, if a fault did
            fault = self._last_fault
            if fault is not None and fault[0] is live:
                raise fault[1] from None
            raise
        arrived_unix_s = time.time()
        if self._motion_number != number:
            raise MotionError(f"superseded by {self._superseded_by} before it arrived")
        final = live.state()
        if not settled:
            raise MotionError(f"the head did not reach pan {pan_deg[-1]:.2f} deg, tilt {tilt_deg[-1]:.2f} deg within "
                              f"{self.config.motion.settle_timeout_s:g} s of the end of the path")
        took_s = arrived_unix_s - started_unix_s
        planned_note = f" (planned {plan.duration_s:.2f} s)" if abs(took_s - plan.duration_s) >= 0.005 else ""
        prefix = f"{label}: " if label else ""
        arrival = (f"{prefix}arrived at pan {final.pan_deg:.2f} deg, tilt {final.tilt_deg:.2f} deg (target pan "
                   f"{pan_deg[-1]:.2f} deg, tilt {tilt_deg[-1]:.2f} deg) after {took_s:.2f} s{planned_note}, "
                   f"{final.ticks - before.ticks} ticks, {final.ticks_late - before.ticks_late} late")
        self._event("arrived", pan=final.pan_deg, tilt=final.tilt_deg)
        return {"lines": [["stdout", arrival]],
                "result": {"duration_s": plan.duration_s, "arrived_after_s": took_s, "pan_deg": final.pan_deg,
                           "tilt_deg": final.tilt_deg, "started_unix_s": started_unix_s,
                           "path_end_unix_s": path_end_unix_s, "arrived_unix_s": arrived_unix_s,
                           "ticks": final.ticks - before.ticks, "ticks_late": final.ticks_late - before.ticks_late,
                           "pan_dps": final.pan_dps, "tilt_dps": final.tilt_dps, "stale": final.stale}}

    def _simulated_lines(self) -> list[list[str]]:
        """A simulation is never to be mistaken for a head that moved: said as locally."""
        if self.config.bus.port == "sim" and self.texts.simulated_note:
            return [["stdout", self.texts.simulated_note]]
        return []

    def _wait_path_end(self, live: LiveSession, ticks_before: int) -> float | None:
        """The wall-clock time the last planned sample went out (polled at a few ms)."""
        saw_planned = False
        deadline_s = time.monotonic() + 3600.0
        while time.monotonic() < deadline_s and live.running:
            state = live.state()
            if state.mode == "planned" and state.ticks > ticks_before:
                saw_planned = True
            elif saw_planned or state.ticks > ticks_before + 2:
                return time.time()
            time.sleep(0.002)
        return None

    def _at_rest(self, live: LiveSession) -> LiveState:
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

    def _op_stop(self, request: dict, planned) -> dict:
        self._supersede("a stop command")
        with self._lock:
            live = self._live if self._live is not None and self._live.running else None
        if live is None:
            return {"lines": [["stdout", "stopped: the head was not moving"]], "result": {"was_moving": False}}
        was_moving = live.state().mode in MOVING_MODES
        state = self._at_rest(live)
        self._event("stopped", why="stop command", pan=state.pan_deg, tilt=state.tilt_deg)
        return {"lines": [["stdout", f"stopped at pan {state.pan_deg:.2f} deg, tilt {state.tilt_deg:.2f} deg"]],
                "result": {"was_moving": was_moving}}

    def _op_torque(self, request: dict, planned) -> dict:
        on = request.get("on")
        if not isinstance(on, bool):
            raise UsageError(f"torque: on must be true or false, got {on!r}")
        self._supersede("a torque command")
        with self._lock:
            if on:
                self._ensure_live()
            else:   # stop within the limits and leave the live session, then go limp
                if self._live is not None:
                    self._end_live()
                self._head.torque(False)
                self._torque_on = False
        joints = ", ".join(f"{j.name} (ID {j.servo_id})" for j in self.config.joints)
        return {"lines": self._simulated_lines() + [["stdout", f"torque {'on' if on else 'off'}: {joints}"]]}

    def _op_status(self, request: dict, planned) -> dict:
        import dataclasses

        with self._lock:
            live = self._live if self._live is not None and self._live.running else None
        if live is not None:
            status = live.on_bus(lambda bus: read_status(self.config, bus))
        else:
            status = self._head.status()
        return {"result": {"port": status.port, "device": status.device, "baud_rate": status.baud_rate,
                           "ok": status.ok,
                           "servos": [dict(dataclasses.asdict(s), hardware_errors=list(s.hardware_errors))
                                      for s in status.servos],
                           "problems": list(status.problems), "notes": list(status.notes)}}

    # ------------------------------------------------------------------ state, events, dead-man
    def state_document(self) -> dict:
        with self._lock:
            live = self._live
        doc = live.state().as_dict() if live is not None else {"running": False}
        return doc | {"name": self.name, "time": time.time(), "torque": self._torque_on, "deadman": self.deadman,
                      "faults": self.faults[-5:], "counters": dict(self.counters)}

    def _event(self, event: str, **fields) -> None:
        doc = {"event": event, "name": self.name, "time": time.time()} | fields
        self._log(f"event {event}: " + ", ".join(f"{k}={v}" for k, v in fields.items()))
        pub = getattr(self, "_events_pub", None)
        if pub is not None and self._session is not None:
            try:
                pub.put(wire.encode(_finite(doc)))
            except Exception:   # the session is closing
                pass

    def _publish_loop(self) -> None:
        next_s = time.monotonic()
        next_link_check_s = next_s
        had_links = False
        while not self._quit.is_set():
            now_s = time.monotonic()
            if now_s < next_s:
                self._quit.wait(next_s - now_s)
                continue
            next_s = max(next_s + self.state_period_s, now_s)
            with self._lock:
                live = self._live
                if live is not None and not live.running:   # a fault (or a signal) ended it
                    self._end_live()
                    live = None
            try:
                self._state_pub.put(wire.encode(_finite(self.state_document())))
            except Exception as err:
                self._log(f"{self.keys.state}: not published: {err}")
            if now_s >= next_link_check_s:
                next_link_check_s = now_s + LINK_CHECK_PERIOD_S
                had_links = self._check_links(had_links, live)

    def _check_links(self, had_links: bool, live: LiveSession | None) -> bool:
        """The dead-man: the last link gone while moving stops the head; said once a link is back."""
        session = self._session
        if session is None:
            return had_links
        info = session.info
        has_links = bool(info.routers_zid()) or bool(info.peers_zid())
        if had_links and not has_links and live is not None:
            state = live.state()
            if state.mode in MOVING_MODES:
                self._supersede("the dead-man: every Zenoh link was lost")
                live.stop()
                self.counters["deadman_stops"] += 1
                text = (f"lost every Zenoh link while in {state.mode} mode: stopped within the acceleration limits "
                        f"from pan {state.pan_deg:.2f} deg, tilt {state.tilt_deg:.2f} deg")
                self._log(text)
                self.deadman = text
                self._pending_events.append({"event": "deadman", "why": text})
        if has_links and self._pending_events:
            pending, self._pending_events = self._pending_events, []
            for doc in pending:
                self._event(doc.pop("event"), **doc)
        return has_links


def check_frame(obj: dict) -> str:
    """The frame of a target command ("head" or "world"), the command checked as the head checks
    it (CommandError, a UsageError, naming the key)."""
    frame = obj.get("frame", "head")
    if frame not in ("head", "world"):
        raise UsageError(f"frame {frame!r}: give head or world")
    if frame == "world" and "look_at" not in obj:
        raise UsageError("frame world goes with look_at (a world point, metres)")
    parse_command({k: v for k, v in obj.items() if k != "frame"})
    return frame


def wire_vector(name: str, value: Any) -> tuple[float, float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 3 or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value):
        raise UsageError(f"{name}: expected a list of 3 finite numbers, got {value!r}")
    return (float(value[0]), float(value[1]), float(value[2]))


def _at_rate(plan, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """The plan's joint samples one live tick apart (a plan at another rate is resampled)."""
    if abs(plan.rate_hz - rate_hz) < 1e-9:
        return np.asarray(plan.pan_deg, dtype=float), np.asarray(plan.tilt_deg, dtype=float)
    t_s = np.arange(0.0, plan.duration_s + 0.5 / rate_hz, 1.0 / rate_hz)
    return np.interp(t_s, plan.t_s, plan.pan_deg), np.interp(t_s, plan.t_s, plan.tilt_deg)


def _finite(doc):
    """NaN/inf as null, for JSON."""
    if isinstance(doc, dict):
        return {k: _finite(v) for k, v in doc.items()}
    if isinstance(doc, (list, tuple)):
        return [_finite(v) for v in doc]
    if isinstance(doc, float) and not math.isfinite(doc):
        return None
    return doc
