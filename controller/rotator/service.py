"""What each rotctld command does to the head: requests in, replies out, over its `HeadService`.

The server (`server.py`) owns the sockets and calls `handle()` for each line in the order the
lines arrive, from one thread; `tick()` between them. The head's `HeadService` (controller/service/)
owns the live session and the arbitration, each connection one client of it: the latest command
wins, so the last `P` of several clients is where the head goes; `S` always wins.

- `P az el`: validated (finite, a bearing, within the elevation range; the limit named on
  stderr, `RPRT -1` to the client), turned into a joint pose (`conventions.py`), then, unless it
  is within `tolerance_deg` of the current target (then nothing moves: relays and motors wear on
  tiny updates), sent with the rate `tracker.py` estimates from that client's successive steps.
- `M dir speed`: a jog at speed % of each joint's speed limit, until `S`, another command, or the
  safety timeout (`jog_timeout_s`, renewed by the next `M`).
- `S`, `R n`: decelerate to rest within the limits. `K`: to the configured park pose.
- The service's dead-man: a client that leaves while it owns a motion that runs on without it (its
  steps being fed forward, a jog: nobody is left to send `S`) brings the head to rest where it is
  (decelerating within the limits, never turning back); otherwise the head holds on its last
  target. A feed-forward past its horizon comes to rest the same way.
"""
from __future__ import annotations

import math
import time
from typing import Callable

import numpy as np

from ..errors import MotionError, PantiltError
from ..geometry import kinematics as kin
from ..live.commands import parse_command
from ..runtime.live_session import LiveState
from ..settings.model import HeadConfig
from . import protocol as proto
from .conventions import MOVE_DIRECTIONS, MOVE_NAMES, OutOfRange, RotatorFrame
from .tracker import RateTracker

ROTOR_MODEL = 1            # what `dump_state` names as the model (Hamlib's own `rotctld -m 1` says 1)
DEFAULT_JOG_SHARE = 50     # `M dir -1` ("no change of speed") before any speed was given, %
MOVING_DPS = 1e-3


class RotatorService:
    """The rotctld commands on `service` (the `HeadService` of the head `head`)."""

    def __init__(self, head: HeadConfig, service, *, tolerance_deg: float = 0.0, jog_timeout_s: float = 30.0,
                 feed_forward: bool = True, note: Callable[[str], None] | None = None,
                 clock: Callable[[], float] = time.monotonic):
        self.head = head
        self.frame = RotatorFrame(head)
        self.service = service
        self.tolerance_deg = tolerance_deg
        self.jog_timeout_s = jog_timeout_s
        self._note = note
        self._clock = clock
        self._tracker = RateTracker((head.pan.max_velocity_dps, head.tilt.max_velocity_dps), feed_forward=feed_forward)
        self._tracking_client: object | None = None
        self._feed_until_s: float | None = None
        self._jog_share = DEFAULT_JOG_SHARE
        self.ignored_steps = 0                  # `P`s within the tolerance
        self.info = f"pantilt pan-tilt head ({head.pan.model} pan, {head.tilt.model} tilt)"

    # ------------------------------------------------------------------ the server's calls
    def handle(self, request: proto.Request, client: object) -> tuple[bytes, bool]:
        """(reply, close the connection) for one request of `client` (any hashable identity)."""
        if request.spec.name == "quit":
            return b"", True
        try:
            values = getattr(self, "_" + request.spec.name)(request, client)
        except proto.ProtocolError as err:
            self._say(f"{request.spec.name} {' '.join(request.args)}: {err}")
            return proto.format_reply(request, (), -err.code), False
        except OutOfRange as err:
            self._say(f"{request.spec.name} {' '.join(request.args)}: refused: {err}")
            return proto.format_reply(request, (), -proto.RIG_EINVAL), False
        except PantiltError:           # the session ended (a fault, a signal): the server ends too
            return proto.format_reply(request, (), -proto.RIG_EIO), False
        return proto.format_reply(request, values), False

    def tick(self) -> None:
        """Between requests: end a feed-forward whose horizon passed (no step came for too long)."""
        if self._feed_until_s is not None and self._clock() >= self._feed_until_s:
            self._end_feed_forward()

    def client_left(self, client: object) -> None:
        if client == self._tracking_client:
            self._tracker.reset()
            self._tracking_client = None
        if self.service.client_left(client, f"{getattr(client, 'name', client)} left while its motion ran on: "
                                            "brought to rest") is not None:
            self._feed_until_s = None

    # ------------------------------------------------------------------ commands
    def _set_pos(self, request: proto.Request, client: object) -> list:
        az = proto.number(request.args[0], "Azimuth")
        el = proto.number(request.args[1], "Elevation")
        state = self._state()
        current = state.target or (state.pan_cmd_deg, state.tilt_cmd_deg)
        pan, tilt = self.frame.joint_pose(az, el, current[0])
        if self.tolerance_deg > 0 and _angle_deg(current, (pan, tilt)) < self.tolerance_deg:
            self.ignored_steps += 1
            return []
        if client != self._tracking_client:
            self._tracker.reset()
            self._tracking_client = client
        step = self._tracker.step(self._clock(), pan, tilt)
        self.service.command(client, parse_command({"pan": step.pan_deg, "tilt": step.tilt_deg,
                                                    "pan_rate": step.pan_rate_dps, "tilt_rate": step.tilt_rate_dps}))
        self._feed_until_s = step.until_s if step.moving else None
        return []

    def _get_pos(self, request: proto.Request, client: object) -> list:
        state = self._state()
        pan = state.pan_deg if math.isfinite(state.pan_deg) else state.pan_cmd_deg
        tilt = state.tilt_deg if math.isfinite(state.tilt_deg) else state.tilt_cmd_deg
        az, el = self.frame.azel(pan, tilt)
        return proto.keyed(request.spec, proto.angle_text(az), proto.angle_text(el))

    def _stop(self, request: proto.Request, client: object) -> list:
        self._halt(client)
        return []

    def _reset(self, request: proto.Request, client: object) -> list:
        if proto.integer(request.args[0], "Reset") < 0:
            raise proto.ProtocolError("Reset: expected a reset kind >= 0 (1: reset all)")
        self._halt(client)
        return []

    def _park(self, request: proto.Request, client: object) -> list:
        park = self.head.rotator.park
        state = self._state()
        if park is None:
            pan, tilt = 0.0, 0.0
        else:
            pan, tilt = self.frame.joint_pose(park[0], park[1], (state.target or (state.pan_cmd_deg,))[0])
        self._forget_tracking()
        self.service.command(client, parse_command({"pan": pan, "tilt": tilt}))
        return []

    def _move(self, request: proto.Request, client: object) -> list:
        word, speed_text = request.args
        numeric = word.lstrip("+-").isdigit()
        direction = proto.integer(word, "Direction") if numeric else MOVE_NAMES.get(word.upper())
        if direction not in MOVE_DIRECTIONS:
            raise proto.ProtocolError(f"Direction: expected 2 (up), 4 (down), 8 (left, CCW), 16 (right, CW), "
                                      f"32, 64, 128 or 256 (diagonals), got {word[:20]!r}")
        speed = proto.integer(speed_text, "Speed")
        if speed == -1:
            speed = self._jog_share
        elif not 1 <= speed <= 100:
            raise proto.ProtocolError(f"Speed: expected 1..100 (% of the joint speed limit) or -1, got {speed}")
        self._jog_share = speed
        pan_sign, tilt_sign = MOVE_DIRECTIONS[direction]
        share = speed / 100.0
        self._forget_tracking()
        rates = {"pan": pan_sign * share * self.head.pan.max_velocity_dps,
                 "tilt": tilt_sign * share * self.head.tilt.max_velocity_dps}
        self.service.command(client, parse_command({"jog": rates, "timeout": self.jog_timeout_s}))
        return []

    def _get_info(self, request: proto.Request, client: object) -> list:
        return proto.keyed(request.spec, self.info)

    def _get_status(self, request: proto.Request, client: object) -> list:
        state = self._state()
        flags = []
        if abs(state.pan_dps) > MOVING_DPS or abs(state.tilt_dps) > MOVING_DPS:
            flags.append("MOVING")
        if abs(state.pan_dps) > MOVING_DPS:
            flags += ["MOVING_AZ", "MOVING_LEFT" if state.pan_dps > 0 else "MOVING_RIGHT"]
        if abs(state.tilt_dps) > MOVING_DPS:
            flags += ["MOVING_EL", "MOVING_UP" if state.tilt_dps > 0 else "MOVING_DOWN"]
        for flag, at_limit in (("LIMIT_UP", state.tilt_cmd_deg >= self.head.tilt.max_deg - 1e-6),
                               ("LIMIT_DOWN", state.tilt_cmd_deg <= self.head.tilt.min_deg + 1e-6),
                               ("LIMIT_LEFT", state.pan_cmd_deg >= self.head.pan.max_deg - 1e-6),
                               ("LIMIT_RIGHT", state.pan_cmd_deg <= self.head.pan.min_deg + 1e-6)):
            if at_limit:
                flags.append(flag)
        return proto.keyed(request.spec, "".join(f"{flag} " for flag in flags))

    def _dump_state(self, request: proto.Request, client: object) -> list:
        limits = self.frame.limits
        return proto.dump_state(ROTOR_MODEL, limits.min_az_deg, limits.max_az_deg, limits.min_el_deg,
                                limits.max_el_deg)

    def _dump_caps(self, request: proto.Request, client: object) -> list:
        limits = self.frame.limits
        lines = [f"Caps dump for model:\t{ROTOR_MODEL}", "Model name:\t\tpantilt pan-tilt head",
                 "Mfg name:\t\tpantilt",
                 "Rot type:\t\tAz-El", f"Min Azimuth:\t\t{limits.min_az_deg:.2f}",
                 f"Max Azimuth:\t\t{limits.max_az_deg:.2f}", f"Min Elevation:\t\t{limits.min_el_deg:.2f}",
                 f"Max Elevation:\t\t{limits.max_el_deg:.2f}", "Can set Position:\tY", "Can get Position:\tY",
                 "Can Stop:\t\tY", "Can Park:\t\tY", "Can Reset:\t\tY", "Can Move:\t\tY", "Can get Info:\t\tY",
                 "Can get Status:\t\tY", "Can set Conf:\t\tN", "Can get Conf:\t\tN", "",
                 "Overall backend warnings: 0"]
        return [(line, line) for line in lines]

    # ------------------------------------------------------------------ helpers
    def _state(self) -> LiveState:
        state = self.service.state().live
        if state is None:
            raise MotionError("the head's live session has ended")
        return state

    def _halt(self, client: object) -> None:
        self._forget_tracking()
        self.service.stop()

    def _forget_tracking(self) -> None:
        self._tracker.reset()
        self._tracking_client = None
        self._feed_until_s = None

    def _end_feed_forward(self) -> None:
        """The head comes to rest within its limits where it is (no turning back to the last step)."""
        self._feed_until_s = None
        self.service.stop("the end of the feed-forward")

    def _say(self, text: str) -> None:
        if self._note is not None:
            self._note(text)


def _angle_deg(a: tuple[float, float], b: tuple[float, float]) -> float:
    """The angle between the boresights of two joint poses, deg."""
    cosine = float(np.dot(kin.boresight(*a), kin.boresight(*b)))
    return math.degrees(math.acos(min(1.0, max(-1.0, cosine))))
