"""The `cmd` requests of a served head: each op checked as on the command line, run on the head's
`HeadService`, and its reply built (here only: `{"lines": [...], "result": {...}}`; the server adds
`phase` and `ok`)."""
from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, Callable, Protocol

from ..errors import UsageError
from ..geometry import mount as mount_math
from ..live.wire_json import boolean, describe, known_keys
from ..runtime.head import API_NAMES, HOME, check_reachable, home_motion, make_target, move_motion, move_planner
from ..service import HeadService, MoveRequest, MoveResult

ZENOH_CLIENT = "zenoh"      # every cmd and target over the head's Zenoh links: one client of the service
MAX_START_DELAY_S = 10.0
MOVING_MODES = ("track", "jog", "planned")   # a `stop` reply's `was_moving`
_MOVE_KEYS = {"pan", "tilt", "quat", "look_at", "frame", "speed_dps", "accel_dps2", "jerk_dps3", "path",
              "duration_s", "start_delay_s", "dry_run"}
OP_KEYS: dict[str, set[str]] = {
    "move_to": _MOVE_KEYS, "home": {"speed_dps", "start_delay_s"}, "run": {"sequence"}, "stop": set(),
    "torque": {"on"}, "status": set(), "describe": set(),
}


class HeadServer(Protocol):
    """What the requests need of their server (server.py)."""

    config: Any
    texts: Any
    sequences_dir: str | None
    service: HeadService

    def describe(self) -> dict: ...
    def simulated_lines(self) -> list[list[str]]: ...


def handle(server: HeadServer, request: dict, planned: Callable[[dict], None]) -> dict:
    """The `done` reply's body of `request`; `planned(body)` sends the `planned` one."""
    op = request.get("op")
    if not isinstance(op, str) or op not in OP_KEYS:
        raise UsageError(f"op {describe(op)}: give one of {', '.join(OP_KEYS)}")
    known_keys({k: v for k, v in request.items() if k != "op"}, OP_KEYS[op], op)
    return _OPS[op](server, request, planned)


def _describe(server: HeadServer, request: dict, planned) -> dict:
    return {"result": server.describe()}


def _move_to(server: HeadServer, request: dict, planned) -> dict:
    from ..motion.targets import QuatTarget

    config = server.config
    frame = request.get("frame", "head")
    if frame not in ("head", "world"):
        raise UsageError(f"frame {frame!r}: give head or world")
    look_at = request.get("look_at")
    if frame == "world":
        if look_at is None:
            raise UsageError("frame world goes with look_at (a world point, metres)")
        look_at = mount_math.world_to_base(config.mount, wire_vector("look_at", look_at))
    target = make_target(request.get("pan"), request.get("tilt"), request.get("quat"), look_at)
    motion = move_motion(config, speed_dps=request.get("speed_dps"), accel_dps2=request.get("accel_dps2"),
                         jerk_dps3=request.get("jerk_dps3"), path=request.get("path", "great-circle"),
                         duration_s=request.get("duration_s"), names=API_NAMES)
    check_reachable(config, target)

    def summary(plan, from_pan, from_tilt) -> str | None:
        words = server.texts.move_summary
        if words is None:
            return None
        return words(plan, from_pan, from_tilt, motion, quat_target=isinstance(target, QuatTarget))
    build = move_planner(config, target, motion)
    if boolean("dry_run", request.get("dry_run", False)):   # planned from where the head is now; nothing moves
        state = server.service.live().state()
        plan = build(state.pan_cmd_deg, state.tilt_cmd_deg)
        text = summary(plan, state.pan_cmd_deg, state.tilt_cmd_deg)
        return {"lines": [] if text is None else [["stdout", text]], "result": {"duration_s": plan.duration_s}}
    return _run_path(server, request, build, summary, planned)


def _home(server: HeadServer, request: dict, planned) -> dict:
    from ..geometry.kinematics import check_joint_pose

    check_joint_pose(server.config, 0.0, 0.0, what="home")
    motion = home_motion(server.config, request.get("speed_dps"))
    return _run_path(server, request, move_planner(server.config, HOME, motion), None, planned)


def _run(server: HeadServer, request: dict, planned) -> dict:
    from ..runtime.sequence_run import check_before_the_bus
    from ..sequence.reader import check_speed_limits, load_sequence
    from ..sequence.timeline import plan_sequence
    from .sequences import find_sequence

    seq = load_sequence(find_sequence(request.get("sequence"), server.sequences_dir))
    check_speed_limits(seq, server.config)
    check_before_the_bus(seq, server.config)
    if seq.loop_forever:
        raise UsageError(f"{seq.path}: loop: forever does not run on a served head (it would never reply); "
                         "give the sequence a loop: N")
    label = seq.name or str(request.get("sequence"))
    return _run_path(server, request, lambda pan, tilt: plan_sequence(seq, server.config, pan, tilt).plan, None,
                     planned, label=label)


def _run_path(server: HeadServer, request: dict, build_plan, summary, planned, *, label: str = "") -> dict:
    """Planned from the commanded pose at rest and run in the live session; the reply on arrival."""
    received_s = time.monotonic()
    delay_s = request.get("start_delay_s", 0.0)
    if isinstance(delay_s, bool) or not isinstance(delay_s, (int, float)) or not 0 <= delay_s <= MAX_START_DELAY_S:
        raise UsageError(f"start_delay_s {delay_s!r}: give 0 to {MAX_START_DELAY_S:g} s")

    def on_planned(plan, start) -> None:
        lines = server.simulated_lines()
        text = None if summary is None else summary(plan, start.pan_cmd_deg, start.tilt_cmd_deg)
        if text is not None:
            lines.append(["stdout", text])
        if lines:
            planned({"lines": lines})
    moved = server.service.run_plan(ZENOH_CLIENT, MoveRequest(build_plan, kind="move", name=label,
                                                              start_at_s=received_s + float(delay_s),
                                                              on_planned=on_planned))
    return arrival_reply(moved, label)


def arrival_reply(moved: MoveResult, label: str = "") -> dict:
    plan, final = moved.plan, moved.final
    took_s = moved.took_s
    planned_note = f" (planned {plan.duration_s:.2f} s)" if abs(took_s - plan.duration_s) >= 0.005 else ""
    prefix = f"{label}: " if label else ""
    arrival = (f"{prefix}arrived at pan {final.pan_deg:.2f} deg, tilt {final.tilt_deg:.2f} deg (target pan "
               f"{plan.pan_deg[-1]:.2f} deg, tilt {plan.tilt_deg[-1]:.2f} deg) after {took_s:.2f} s{planned_note}, "
               f"{moved.ticks} ticks, {moved.ticks_late} late")
    return {"lines": [["stdout", arrival]],
            "result": {"duration_s": plan.duration_s, "arrived_after_s": took_s, "pan_deg": final.pan_deg,
                       "tilt_deg": final.tilt_deg, "started_unix_s": moved.started_unix_s,
                       "path_end_unix_s": moved.path_end_unix_s, "arrived_unix_s": moved.arrived_unix_s,
                       "ticks": moved.ticks, "ticks_late": moved.ticks_late,
                       "pan_dps": final.pan_dps, "tilt_dps": final.tilt_dps, "stale": final.stale}}


def _stop(server: HeadServer, request: dict, planned) -> dict:
    live = server.service.live_if_running()
    was_moving = live is not None and live.state().mode in MOVING_MODES
    state = server.service.stop_at_rest()
    if state is None:
        return {"lines": [["stdout", "stopped: the head was not moving"]], "result": {"was_moving": False}}
    return {"lines": [["stdout", f"stopped at pan {state.pan_deg:.2f} deg, tilt {state.tilt_deg:.2f} deg"]],
            "result": {"was_moving": was_moving}}


def _torque(server: HeadServer, request: dict, planned) -> dict:
    on = request.get("on")
    if not isinstance(on, bool):
        raise UsageError(f"torque: on must be true or false, got {on!r}")
    server.service.torque(on)
    joints = ", ".join(f"{j.name} (ID {j.servo_id})" for j in server.config.joints)
    return {"lines": server.simulated_lines() + [["stdout", f"torque {'on' if on else 'off'}: {joints}"]]}


def _status(server: HeadServer, request: dict, planned) -> dict:
    status = server.service.status()
    return {"result": {"port": status.port, "device": status.device, "baud_rate": status.baud_rate,
                       "ok": status.ok,
                       "servos": [dict(dataclasses.asdict(s), hardware_errors=list(s.hardware_errors))
                                  for s in status.servos],
                       "problems": list(status.problems), "notes": list(status.notes)}}


_OPS: dict[str, Callable[..., dict]] = {"move_to": _move_to, "home": _home, "run": _run, "stop": _stop,
                                        "torque": _torque, "status": _status, "describe": _describe}


def wire_vector(name: str, value: Any) -> tuple[float, float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 3 or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value):
        raise UsageError(f"{name}: expected a list of 3 finite numbers, got {value!r}")
    return (float(value[0]), float(value[1]), float(value[2]))
