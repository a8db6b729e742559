"""`RemoteHead`: a served head (`pantilt serve --zenoh`) from anywhere on the network.

    from pantilt.controller import open_remote_head
    with open_remote_head("cam-a", connect=["tcp/10.0.0.5:7447"]) as head:
        head.move_to(pan_deg=30, tilt_deg=10)          # returns when it arrived, as locally
        print(head.status()["servos"][0]["angle_deg"])
        with head.follow() as live:
            live.look_at(2.0, 0.5, 1.0, frame="world")

The same methods as a local `Head` (move_to, look_at, home, run, status, torque, follow); results
are the head's reply (dicts), errors are `RemoteError`s carrying the exit code the error had on the
head. No head of that name answering, or the head going away before it replied, is a `PortError`.

`open_remote_head` is the remote counterpart of `Head.open`. It lives here, not as a `Head` method:
the runtime is below the network layer (`network/server.py` serves a `Head`), so `runtime/head.py`
imports nothing of `network/` (tests/test_layers.py).
"""
from __future__ import annotations

import queue
import time
from typing import Any, Callable, Iterable, Sequence

from ..errors import PortError, UsageError
from . import wire
from .server import HeadKeys
from .zenoh_setup import NetworkOptions, check_name, link_problem, open_session, zenoh_module

QUICK_TIMEOUT_S = 5.0        # describe, status, torque, stop
MOTION_TIMEOUT_S = 3600.0    # a move or a sequence replies when it arrived (a head that goes away ends it sooner)
LineSink = Callable[[str, str], None]   # (stream "stdout" | "stderr", text)


def open_remote_head(name: str, connect: Iterable[str] = (), **options) -> "RemoteHead":
    """The head served as `name` on Eclipse Zenoh (`pantilt serve --zenoh`), reached through the
    endpoints `connect`: a `RemoteHead` with the methods of a local `Head` (`options`: the
    `NetworkOptions` keywords prefix, mode, scout, config_file). Formerly `Head.remote`."""
    return RemoteHead.open(name, connect, **options)


class RemoteHead:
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

    # ------------------------------------------------------------------ the local Head's methods
    def move_to(self, pan_deg: float | None = None, tilt_deg: float | None = None, *,
                quat: Sequence[float] | None = None, look_at: Sequence[float] | None = None, frame: str = "head",
                on_line: LineSink | None = None, **motion) -> dict:
        """Plan and make one move on the head (the keywords of `Head.move_to`: speed_dps, accel_dps2,
        jerk_dps3, path, duration_s; `frame` "world" for a look_at point in the world frame)."""
        fields = {k: v for k, v in (("pan", pan_deg), ("tilt", tilt_deg), ("quat", _list(quat)),
                                    ("look_at", _list(look_at))) if v is not None}
        if frame != "head":
            fields["frame"] = frame
        return self.request("move_to", fields | _given(motion), on_line=on_line)["result"]

    def look_at(self, x: float, y: float, z: float, *, frame: str = "head", **motion) -> dict:
        return self.move_to(look_at=(x, y, z), frame=frame, **motion)

    def home(self, speed_dps: float | None = None, *, on_line: LineSink | None = None) -> dict:
        return self.request("home", _given({"speed_dps": speed_dps}), on_line=on_line)["result"]

    def run(self, sequence: str, *, on_line: LineSink | None = None) -> dict:
        """Run a sequence by name (the head's `--sequences` folder, else a packaged one)."""
        return self.request("run", {"sequence": sequence}, on_line=on_line)["result"]

    def stop(self) -> None:
        self.request("stop", {})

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

    def status(self) -> dict:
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
                timeout_s: float | None = None) -> dict:
        """Send `op` to the head and wait for its final reply (`on_line` gets the lines of each reply
        as they come); RemoteError for the head's error, PortError when nobody replied."""
        if self._closed:
            raise UsageError("this RemoteHead is closed")
        if timeout_s is None:
            timeout_s = MOTION_TIMEOUT_S if op in ("move_to", "home", "run") else QUICK_TIMEOUT_S
        pending = send_query(self._session, self.keys.cmd, {"op": op} | fields, timeout_s)
        try:
            return pending.final(self.name, on_line)
        except PortError:
            problem = link_problem(self._session, self.options)
            if problem is None:
                raise
            raise PortError(f"no head named {self.name} answers: {problem}") from None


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

    def final(self, name: str, on_line: LineSink | None = None) -> dict:
        """The "done" reply (lines of every reply passed to `on_line` first)."""
        heard = False
        while True:
            reply = self.replies.get()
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

    def look_at(self, x: float, y: float, z: float, *, frame: str = "head") -> None:
        self.command({"look_at": [x, y, z], "frame": frame})

    def jog(self, pan_dps: float = 0.0, tilt_dps: float = 0.0, timeout_s: float = 0.5) -> None:
        self.command({"jog": {"pan": pan_dps, "tilt": tilt_dps}, "timeout": timeout_s})

    def stop(self) -> None:
        self.command({"stop": True})

    def close(self) -> None:
        try:
            self._publisher.undeclare()
        except Exception:   # the session closed first
            pass


def _given(values: dict) -> dict:
    return {k: v for k, v in values.items() if v is not None}


def _list(values):
    return None if values is None else [float(v) for v in values]

