"""`HeadServer`: one head served on Zenoh under `<prefix>/<name>/` (see __init__), a thin adapter
over its `HeadService` (controller/service/).

The service owns the head's one live session for as long as it is served: the `target` key feeds
it, `move_to`, `home` and `run` (`requests.py`) are planned exactly as the local commands plan them
(from the commanded pose, at rest) and run as planned paths in it, `status` reads the servos between
two of its ticks. So nothing but the live session's loop ever talks to the bus. Every request over
the head's Zenoh links is one client of the service (`requests.ZENOH_CLIENT`): the latest command
wins, STOP always does.

Safety: every request is validated as on the command line; a refusal is a reply (and an event),
never a crash. A payload that is not a command is counted and logged with its key. When the head
loses its last Zenoh link (the router gone, the network split, the controlling peer gone) while a
motion of its runs on (a jog, a target moving at a rate, a planned path), the service's dead-man
brings it to rest within its acceleration limits, and why is published on `events` when a link is
back.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from ..errors import MotionError, PantiltError, UsageError
from ..geometry import mount as mount_math
from ..live.commands import parse_command
from ..live.wire_json import describe
from ..runtime.live_session import LiveState
from ..service import HeadService
from ..service.state import finite
from ..settings.model import HeadConfig
from . import requests, wire
from .requests import wire_vector
from .zenoh_setup import NetworkOptions, check_exposure, check_name, open_session

DEFAULT_STATE_RATE_HZ = 50.0
MAX_STATE_RATE_HZ = 1000.0
LINK_CHECK_PERIOD_S = 0.1
_FORWARDED_EVENTS = ("arrived", "stopped", "fault", "warning")   # the service's events said on `events`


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
        self.service = HeadService(config)     # the session kept for as long as the head is served
        self.service.subscribe_events(self._on_service_event)
        self.counters = {"malformed": 0, "refused": 0, "foreign": 0, "commands": 0, "queries": 0, "deadman_stops": 0}
        self._pending_events: list[dict] = []   # said when a link is back (the dead-man's reason)
        self._quit = threading.Event()
        self._session: Any = None
        self._declared: list[Any] = []
        self._publisher: threading.Thread | None = None

    @property
    def faults(self) -> list[str]:
        return list(self.service.state().faults)

    @property
    def deadman(self) -> str | None:
        """Why the dead-man last stopped the head (until the next command)."""
        return self.service.deadman

    # ------------------------------------------------------------------ lifetime
    def __enter__(self) -> "HeadServer":
        self.start()
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close()

    def start(self) -> None:
        """Start the head (servos surveyed and started: a refusal changes nothing) and serve it.
        pantilt takes no stop signal here (the head was opened without `handle_signals`): they stay
        the caller's, who closes the server."""
        check_exposure(self.options, serving=True)   # an unauthenticated wide listen: refused before the head
        try:
            self.service.start()
        except BaseException:
            self.service.close(raise_errors=False)
            raise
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
        self.service.close()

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
            self._malformed(key, str(err))
            return
        except UsageError as err:
            self.counters["refused"] += 1
            self._log(f"{key}: refused: {err}")
            self._event("refused", key=key, error=str(err))
            return
        except Exception as err:   # never raised into Zenoh's callback: a payload no check foresaw
            self._malformed(key, f"{type(err).__name__}: {err}")
            return
        try:
            self.service.command(requests.ZENOH_CLIENT, command)
            self.counters["commands"] += 1
        except PantiltError as err:
            self._log(f"{key}: {err}")
            self._event("refused", key=key, error=str(err))
        except Exception as err:   # a bug: said, not raised into Zenoh's callback
            self._log(f"{key}: not taken: {type(err).__name__}: {err}")
            self._event("failed", key=key, error=f"{type(err).__name__}: {err}")

    def _malformed(self, key: str, why: str) -> None:
        self.counters["malformed"] += 1
        self._log(f"{key}: malformed payload: {why} ({self.counters['malformed']} so far)")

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
                reply({"phase": "done", "ok": True} | self._request(query, reply))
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

    def _request(self, query, reply: Callable[[dict], None]) -> dict:
        payload = query.payload
        if payload is None:
            raise wire.PayloadError('no payload: send {"op": ...}')
        request = wire.decode(payload.to_bytes())
        op = request.get("op")
        if op != "describe" and str(query.key_expr) != self.keys.cmd:
            self.counters["foreign"] += 1
            raise UsageError(f"{query.key_expr}: {describe(op)} must name the head: send it to {self.keys.cmd}")
        return requests.handle(self, request, lambda doc: reply({"phase": "planned", "ok": True} | doc))

    def describe(self) -> dict:
        mount = self.config.mount
        return {"name": self.name, "prefix": self.keys.prefix, "port": self.config.bus.port,
                "simulated": self.config.bus.port == "sim", "state": self.state_document(),
                "mount": {"position_m": list(mount.position_m), "yaw_deg": mount.yaw_deg,
                          "pitch_deg": mount.pitch_deg, "roll_deg": mount.roll_deg}}

    def simulated_lines(self) -> list[list[str]]:
        """A simulation is never to be mistaken for a head that moved: said as locally."""
        if self.config.bus.port == "sim" and self.texts.simulated_note:
            return [["stdout", self.texts.simulated_note]]
        return []

    # ------------------------------------------------------------------ state, events, dead-man
    def state_document(self) -> dict:
        state = self.service.state()
        doc = state.live.as_dict() if state.live is not None else {"running": False}
        return doc | {"name": self.name, "time": time.time(), "torque": state.torque_on, "deadman": state.deadman,
                      "faults": list(state.faults[-5:]), "counters": dict(self.counters)}

    def _on_service_event(self, name: str, fields: dict) -> None:
        if name == "deadman":
            self.counters["deadman_stops"] += 1
            self._log(fields["why"])
            self._pending_events.append({"event": "deadman", "why": fields["why"]})
        elif name in _FORWARDED_EVENTS:
            self._event(name, **({k: v for k, v in fields.items() if k != "servo_id"}))

    def _event(self, event: str, **fields) -> None:
        doc = {"event": event, "name": self.name, "time": time.time()} | fields
        self._log(f"event {event}: " + ", ".join(f"{k}={v}" for k, v in fields.items()))
        pub = getattr(self, "_events_pub", None)
        if pub is not None and self._session is not None:
            try:
                pub.put(wire.encode(finite(doc)))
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
            self.service.collect()      # a fault (or a signal) that ended the session: a `fault` event
            try:
                self._state_pub.put(wire.encode(finite(self.state_document())))
            except Exception as err:
                self._log(f"{self.keys.state}: not published: {err}")
            if now_s >= next_link_check_s:
                next_link_check_s = now_s + LINK_CHECK_PERIOD_S
                had_links = self._check_links(had_links)

    def _check_links(self, had_links: bool) -> bool:
        """The dead-man: the last link gone is the Zenoh client gone; said once a link is back."""
        session = self._session
        if session is None:
            return had_links
        info = session.info
        has_links = bool(info.routers_zid()) or bool(info.peers_zid())
        if had_links and not has_links:
            self.service.client_left(requests.ZENOH_CLIENT, _deadman_text,
                                     superseded_by="the dead-man: every Zenoh link was lost")
        if has_links and self._pending_events:
            pending, self._pending_events = self._pending_events, []
            for doc in pending:
                self._event(doc.pop("event"), **doc)
        return has_links


def _deadman_text(state: LiveState) -> str:
    return (f"lost every Zenoh link while in {state.mode} mode: stopped within the acceleration limits "
            f"from pan {state.pan_deg:.2f} deg, tilt {state.tilt_deg:.2f} deg")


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

