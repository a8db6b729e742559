"""Several served heads at once: one world point for all of them (`pantilt group look-at`).

With `arrive_together`, each head first plans its own move to the point (a dry run on the head:
nothing moves), then every head is sent the same duration (the longest) and the same start delay
in one burst, so they start within the network's skew of each other and arrive together, each
planned exactly as `move-to --duration` plans. A head that does not answer or fails is reported
by name; the others go on.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from ..errors import EXIT_FAILURE, PantiltError, UsageError
from .remote import MOTION_TIMEOUT_S, QUICK_TIMEOUT_S, send_query
from .server import HeadKeys
from .zenoh_setup import check_name

START_DELAY_S = 0.2   # every head starts this long after its request came: the burst's skew is absorbed


@dataclass
class HeadOutcome:
    name: str
    reply: dict | None = None          # the head's "done" reply when it succeeded
    error: PantiltError | None = None

    @property
    def exit_code(self) -> int:
        return 0 if self.error is None else getattr(self.error, "exit_code", EXIT_FAILURE)


def head_names(text: str) -> list[str]:
    """`a,b,c` -> ["a", "b", "c"]; UsageError for an empty or repeated name."""
    names = [n.strip() for n in text.split(",")]
    for name in names:
        check_name(name, "--heads")
    if len(set(names)) != len(names):
        raise UsageError(f"--heads {text}: a head is named twice")
    return names


def group_look_at(session, prefix: str, names: Sequence[str], point_m: Sequence[float], *,
                  arrive_together: bool = False, speed_dps: float | None = None) -> list[HeadOutcome]:
    """Point every head at the world point; one outcome per head, in the order named."""
    request: dict = {"op": "move_to", "look_at": [float(c) for c in point_m], "frame": "world"}
    if speed_dps is not None:
        request["speed_dps"] = speed_dps
    outcomes = {name: HeadOutcome(name) for name in names}
    active = list(names)
    if arrive_together:
        plans = _ask(session, prefix, active, request | {"dry_run": True}, QUICK_TIMEOUT_S, outcomes)
        active = [name for name in active if name in plans]
        if active:
            duration_s = max(plans[name]["result"]["duration_s"] for name in active)
            request = {k: v for k, v in request.items() if k != "speed_dps"} | {
                "duration_s": duration_s, "start_delay_s": START_DELAY_S}
    for name, reply in _ask(session, prefix, active, request, MOTION_TIMEOUT_S, outcomes).items():
        outcomes[name].reply = reply
    return [outcomes[name] for name in names]


def _ask(session, prefix: str, names: Sequence[str], request: dict, timeout_s: float,
         outcomes: dict[str, HeadOutcome]) -> dict[str, dict]:
    """Send `request` to every head in one burst, then collect: {name: done reply} of those that
    succeeded; the others' errors go into `outcomes`."""
    pending = {name: send_query(session, HeadKeys(prefix, name).cmd, request, timeout_s) for name in names}
    replies = {}
    for name, query in pending.items():
        try:
            replies[name] = query.final(name)
        except PantiltError as err:
            outcomes[name].error = err
    return replies


def publish_to_all(session, prefix: str, names: Sequence[str]):
    """A `RemoteLive` per head (each waits until its head listens; PortError naming one that does not)."""
    from .remote import RemoteLive

    return [RemoteLive(session, HeadKeys(prefix, name)) for name in names]
