"""`RemoteHead`: a served head (`pantilt serve --zenoh`) from anywhere on the network.

    from pantilt.controller import open_remote_head
    with open_remote_head("cam-a", connect=["tcp/10.0.0.5:7447"]) as head:   # was: Head.open(...)
        result = head.move_to(pan_deg=30, tilt_deg=10)  # a RunResult, when it arrived, as locally
        print(result.duration_s, head.status().joints["pan"].angle_deg)
        with head.follow() as live:
            live.look_at(2.0, 0.5, 1.0, frame="world")

The local `Head`'s API: the same methods (move_to, look_at, home, run, status, torque, stop,
follow and the *_async versions), the same result types (`RunResult`, network/remote_results.py
says what a reply cannot carry; `Status`) and the same exceptions: an error on the head is raised
here as its class of the tree in controller/errors.py, with its message, exit code and fields
(network/wire.py), so a script swaps one head for the other by changing how it opens it. What only
a local bus has (trace, rate_hz, through, on_planned) is not taken. No head of that name answering,
or the head going away before it replied, is a `PortError`.

`open_remote_head` is the remote counterpart of `Head.open`. It lives here, not as a `Head` method:
the runtime is below the network layer (`network/server.py` serves a `Head`), so `runtime/head.py`
imports nothing of `network/` (tests/test_layers.py).
"""
from __future__ import annotations

import math
import numbers
import queue
import time
from typing import TYPE_CHECKING, Any, Callable, Iterable, Sequence

from ..errors import MotionError, MotionInterrupted, PortError, UsageError
from ..motion.targets import GREAT_CIRCLE
from ..runtime.head_async import AsyncCalls
from ..runtime.stop_token import StopToken
from . import remote_results, wire
from .server import HeadKeys
from .zenoh_setup import NetworkOptions, check_name, link_problem, open_session, zenoh_module

if TYPE_CHECKING:
    from ..runtime.control_loop import RunResult
    from ..runtime.head_status import Status

QUICK_TIMEOUT_S = 5.0        # describe, status, torque, stop
MOTION_TIMEOUT_S = 3600.0    # a move or a sequence replies when it arrived (a head that goes away ends it sooner)
STOP_POLL_S = 0.02           # how often a waiting move looks at its StopToken
LineSink = Callable[[str, str], None]   # (stream "stdout" | "stderr", text)


def open_remote_head(name: str, connect: Iterable[str] = (), **options) -> "RemoteHead":
    """The head served as `name` on Eclipse Zenoh (`pantilt serve --zenoh`), reached through the
    endpoints `connect`: a `RemoteHead` with the methods of a local `Head` (`options`: the
    `NetworkOptions` keywords prefix, mode, scout, config_file). Formerly `Head.remote`."""
    return RemoteHead.open(name, connect, **options)


class RemoteHead(AsyncCalls):
    """One served head, by name, on a Zenoh session of its own (or a shared one: `session=`)."""

    def __init__(self, name: str, options: NetworkOptions | None = None, *, session: Any = None):
        self.name = check_name(name, "--remote")
        self.options = options or NetworkOptions()
        self.keys = HeadKeys(self.options.prefix, self.name)
        self._own_session = session is None
        self._session = open_session(self.options, serving=False) if session is None else session
        self._closed = False

    @classmethod
    def open(cls, name: str, connect: Iterable[str] = (), **options) -> "RemoteHead":
        """The head `name` reached through the endpoints `connect` (plus NetworkOptions' keywords)."""
        return cls(name, NetworkOptions(connect=tuple(connect), **options))

    def __enter__(self) -> "RemoteHead":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close()

    def close(self) -> None:
        if not self._closed and self._own_session:
            self._session.close()
        self._closed = True

    @property
    def closed(self) -> bool:
        return self._closed

    # ------------------------------------------------------------------ the local Head's methods
    def move_to(self, pan_deg: float | None = None, tilt_deg: float | None = None, *,
                quat: Sequence[float] | None = None, look_at: Sequence[float] | None = None, frame: str = "head",
                speed_dps: float | None = None, accel_dps2: float | None = None, jerk_dps3: float | None = None,
                path: str = GREAT_CIRCLE, duration_s: float | None = None,
                on_line: LineSink | None = None, stop: StopToken | None = None) -> RunResult:
        """Plan and make one move on the head, as `Head.move_to` (`frame` "world": a look_at point
        in the world frame, placed by the head's mount); returns when it arrived. `on_line(stream,
        text)` gets what `pantilt move-to` prints; `stop`: a `StopToken` whose `stop()` stops it."""
        target = {"pan_deg": pan_deg, "tilt_deg": tilt_deg, "quat": _list(quat), "look_at": _list(look_at)}
        motion = {"speed_dps": speed_dps, "accel_dps2": accel_dps2, "jerk_dps3": jerk_dps3, "duration_s": duration_s}
        check_sendable(target, motion)
        fields = {k: v for k, v in (("pan", pan_deg), ("tilt", tilt_deg), ("quat", target["quat"]),
                                    ("look_at", target["look_at"])) if v is not None}
        if frame != "head":
            fields["frame"] = frame
        reply = self.request("move_to", fields | _given(motion | {"path": path}), on_line=on_line, stop=stop)
        return remote_results.run_result(reply["result"])

    def look_at(self, x: float, y: float, z: float, *, frame: str = "head", **motion) -> RunResult:
        """Point the boresight at (x, y, z) metres (base frame, or `frame` "world")."""
        return self.move_to(look_at=(x, y, z), frame=frame, **motion)

    def home(self, speed_dps: float | None = None, *, on_line: LineSink | None = None,
             stop: StopToken | None = None) -> RunResult:
        """Move to pan 0, tilt 0 (as `Head.home`)."""
        check_sendable({}, {"speed_dps": speed_dps})
        reply = self.request("home", _given({"speed_dps": speed_dps}), on_line=on_line, stop=stop)
        return remote_results.run_result(reply["result"])

    def run(self, sequence: str, *, on_line: LineSink | None = None, stop: StopToken | None = None) -> RunResult:
        """Run a sequence by name (the head's `--sequences` folder, else a packaged one)."""
        if not isinstance(sequence, str):
            raise UsageError(f"sequence: give the name of a sequence on the served head, not {type(sequence).__name__}")
        reply = self.request("run", {"sequence": sequence}, on_line=on_line, stop=stop)
        return remote_results.run_result(reply["result"])

    def stop(self) -> bool:
        """From any thread: stop what the head is doing, within its limits (a move under way replies
        that it was superseded). False when it was not moving."""
        reply = self.request("stop", {})
        return bool(reply.get("result", {}).get("was_moving", True))   # an older head: no result

    def request_stop(self, signal_number: int = 2) -> bool:
        """Stop what the head is doing, within its limits (as `Head.request_stop`; the signal number
        is the local API's: a served head stops for a `stop` request). True: the head took it."""
        del signal_number
        self.stop()
        return True

    def last_heard_deg(self) -> tuple[float | None, float | None]:
        """(pan_deg, tilt_deg) as the head last read them back (None: not heard yet)."""
        state = self.state()
        return state.get("pan"), state.get("tilt")

    def status(self) -> Status:
        """Each joint's servo as the head reads it now (reads only), as `Head.status()`."""
        return remote_results.status(self.status_document())

    def status_document(self) -> dict:
        """The document `pantilt status --json` prints, plus `problems` and `notes`."""
        return self.request("status", {})["result"]

    def torque(self, on: bool, *, on_line: LineSink | None = None) -> None:
        self.request("torque", {"on": bool(on)}, on_line=on_line)

    def describe(self) -> dict:
        return self.request("describe", {})["result"]

    def state(self) -> dict:
        """The head's state now (the `state` key's document)."""
        return self.describe()["state"]

    def follow(self) -> "RemoteLive":
        """A live session on the head: commands go to its `target` key (see `RemoteLive`)."""
        return RemoteLive(self._session, self.keys)

    # ------------------------------------------------------------------ the wire
    def request(self, op: str, fields: dict, *, on_line: LineSink | None = None,
                timeout_s: float | None = None, stop: StopToken | None = None) -> dict:
        """Send `op` to the head and wait for its final reply (`on_line` gets the lines of each reply
        as they come); the head's error raised as its class (wire.error_of), PortError when nobody
        replied. `stop` set while waiting: the head is sent a stop, and the call raises
        MotionInterrupted once the head replied (it braked within its limits)."""
        if self._closed:
            raise UsageError("this RemoteHead is closed")
        if timeout_s is None:
            timeout_s = MOTION_TIMEOUT_S if op in ("move_to", "home", "run") else QUICK_TIMEOUT_S
        if stop is not None and stop.is_set:
            raise MotionInterrupted(f"{stop.describe()}: stopped before it was sent; nothing moved", stop.signal_number)
        pending = send_query(self._session, self.keys.cmd, {"op": op} | fields, timeout_s)
        try:
            reply = pending.final(self.name, on_line, stop=stop, on_stop=self._send_stop)
        except PortError:
            problem = link_problem(self._session, self.options)
            if problem is None:
                raise
            raise PortError(f"no head named {self.name} answers: {problem}") from None
        except MotionError:   # "superseded by a stop command": ours, when the token is set
            if stop is not None and stop.is_set:
                raise self._interrupted(stop) from None
            raise
        if stop is not None and stop.is_set:   # came after the move had ended (as runtime/head.py says it)
            raise MotionInterrupted(f"{stop.describe()} after the move had ended", stop.signal_number)
        return reply

    def _send_stop(self) -> None:
        send_query(self._session, self.keys.cmd, {"op": "stop"}, QUICK_TIMEOUT_S)   # its reply: not waited for

    def _interrupted(self, stop: StopToken) -> MotionInterrupted:
        """What a local run raises for a stop asked for while it moved (runtime/control_loop.py)."""
        try:
            state = self.state()
            where = f" at pan {state['pan']:.1f} deg, tilt {state['tilt']:.1f} deg"
        except Exception:   # noqa: BLE001 - the head went away: the stop is still what ended the call
            where = ""
        return MotionInterrupted(f"{stop.describe()}: decelerated to a stop{where}", stop.signal_number)


class PendingQuery:
    """Replies of one query, as they come (several heads may be asked at once)."""

    def __init__(self):
        self.replies: queue.Queue = queue.Queue()
        self.sent_s = time.monotonic()

    def on_reply(self, reply) -> None:
        ok = reply.ok
        if ok is not None:
            try:
                self.replies.put(wire.decode(ok.payload.to_bytes()))
            except wire.PayloadError as err:
                self.replies.put({"ok": False, "phase": "done", "error": f"unreadable reply: {err}", "exit_code": 1})
        else:
            self.replies.put({"ok": False, "phase": "done", "error": reply.err.payload.to_string(), "exit_code": 1})

    def on_done(self) -> None:
        self.replies.put(None)

    def final(self, name: str, on_line: LineSink | None = None, *, stop: StopToken | None = None,
              on_stop: Callable[[], None] | None = None) -> dict:
        """The "done" reply (lines of every reply passed to `on_line` first); `on_stop()` once,
        when `stop` is set while waiting."""
        heard = False
        stop_sent = False
        while True:
            try:
                reply = self.replies.get(timeout=None if stop is None else STOP_POLL_S)
            except queue.Empty:
                if stop is not None and stop.is_set and not stop_sent and on_stop is not None:
                    on_stop()
                    stop_sent = True
                continue
            if reply is None:
                if heard:
                    raise PortError(f"head {name} went away before it replied (its Zenoh session closed)")
                raise PortError(f"no head named {name} answers (is it served, and reached by --connect? "
                                "`pantilt heads` lists the heads that answer)")
            heard = True
            if on_line is not None:
                for stream, text in reply.get("lines", []):
                    on_line(stream, text)
            if reply.get("phase") == "done":
                return wire.raise_for(reply)


def send_query(session, key: str, request: dict, timeout_s: float) -> PendingQuery:
    """Send a query without waiting; its replies arrive in the returned PendingQuery."""
    zenoh = zenoh_module()
    pending = PendingQuery()
    session.get(key, zenoh.handlers.Callback(pending.on_reply, pending.on_done), payload=wire.encode(request),
                consolidation=zenoh.ConsolidationMode.NONE, timeout=timeout_s)
    return pending


def list_heads(session, prefix: str, timeout_s: float = 2.0) -> list[dict]:
    """Every head that answers a `describe` under `<prefix>/*/cmd` within `timeout_s`, by name."""
    zenoh = zenoh_module()
    pending = PendingQuery()
    session.get(f"{prefix}/*/cmd", zenoh.handlers.Callback(pending.on_reply, pending.on_done),
                payload=wire.encode({"op": "describe"}), target=zenoh.QueryTarget.ALL,
                consolidation=zenoh.ConsolidationMode.NONE, timeout=timeout_s)
    heads = []
    while (reply := pending.replies.get()) is not None:
        if reply.get("ok"):
            heads.append(reply["result"])
    return sorted(heads, key=lambda h: h.get("name", ""))


class RemoteLive:
    """Live commands to a served head's `target` key (the JSON of `pantilt follow`); latest wins.
    Opened once the head's subscriber is known here (a command sent before would be lost):
    PortError when no head of that name subscribes within `timeout_s`."""

    def __init__(self, session, keys: HeadKeys, timeout_s: float = QUICK_TIMEOUT_S):
        self._session, self._keys = session, keys
        self._publisher = session.declare_publisher(keys.target)
        deadline_s = time.monotonic() + timeout_s
        while not self._publisher.matching_status.matching:
            if time.monotonic() > deadline_s:
                self.close()
                raise PortError(f"no head named {keys.name} listens on {keys.target} (is it served, and reached "
                                "by --connect?)")
            time.sleep(0.01)

    def __enter__(self) -> "RemoteLive":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close()

    def command(self, command: dict) -> None:
        self._publisher.put(wire.encode(command))

    def target(self, pan_deg: float, tilt_deg: float, pan_rate_dps: float = 0.0, tilt_rate_dps: float = 0.0) -> None:
        self.command({"pan": pan_deg, "tilt": tilt_deg, "pan_rate": pan_rate_dps, "tilt_rate": tilt_rate_dps})

    def look_at(self, x: float, y: float, z: float, omega_dps: Sequence[float] | None = None, *,
                frame: str = "head") -> None:
        """Point at (x, y, z) metres (`frame` "world": placed by the head's mount), as
        `LiveSession.look_at`; `omega_dps`: the direction's angular velocity, deg/s."""
        self.command({"look_at": [x, y, z], "frame": frame} | _omega(omega_dps))

    def point(self, quat: Sequence[float], omega_dps: Sequence[float] | None = None) -> None:
        """Point the boresight of the orientation `quat` (w, x, y, z), as `LiveSession.point`."""
        self.command({"quat": _list(quat)} | _omega(omega_dps))

    def by(self, pan_deg: float = 0.0, tilt_deg: float = 0.0) -> None:
        """Offset the current target (or, without one, the commanded pose)."""
        self.command({"by": {"pan": pan_deg, "tilt": tilt_deg}})

    def jog(self, pan_dps: float = 0.0, tilt_dps: float = 0.0, timeout_s: float = 0.5) -> None:
        self.command({"jog": {"pan": pan_dps, "tilt": tilt_dps}, "timeout": timeout_s})

    def stop(self) -> None:
        self.command({"stop": True})

    def close(self) -> None:
        try:
            self._publisher.undeclare()
        except Exception:   # the session closed first
            pass


def check_sendable(target: dict, motion: dict) -> None:
    """NaN and infinity cannot cross the wire (JSON has neither): refused here with the message the
    head (and a local `Head`) gives for them, from the same checks; they name no limit of a
    configuration, so the packaged one stands in for the served head's."""
    if not any(_not_finite(v) for v in (*target.values(), *motion.values())):
        return
    from ..runtime.head import API_NAMES, make_target, move_motion
    from ..settings.model import DEFAULT_HEAD

    if target:
        make_target(target.get("pan_deg"), target.get("tilt_deg"), target.get("quat"), target.get("look_at"))
    unsendable = {k: v for k, v in motion.items() if _not_finite(v)}
    move_motion(DEFAULT_HEAD, **unsendable, names=API_NAMES)
    name = next(iter(unsendable))   # accel_dps2 inf: a velocity step, taken locally but not sendable
    raise UsageError(f"{name} {unsendable[name]:g}: a served head takes a finite {name} (JSON has no infinity)")


def _not_finite(value) -> bool:
    if isinstance(value, (list, tuple)):
        return any(_not_finite(v) for v in value)
    return isinstance(value, numbers.Real) and not isinstance(value, numbers.Integral) and not math.isfinite(value)


def _omega(omega_dps: Sequence[float] | None) -> dict:
    return {} if omega_dps is None else {"omega": _list(omega_dps)}


def _given(values: dict) -> dict:
    return {k: v for k, v in values.items() if v is not None}


def _list(values):
    """A vector for JSON (numpy numbers as floats); what is not one goes as it is, for the head to
    refuse as a local `Head` refuses it ("quat: expected 4 numbers, got 3")."""
    if values is None or isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
        return values
    return [float(v) if isinstance(v, numbers.Real) and not isinstance(v, bool) else v for v in values]

