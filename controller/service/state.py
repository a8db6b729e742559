"""What a served head publishes: one state snapshot, and the events (pure data, no I/O)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ..runtime.live_session import LiveState

# The events a HeadService says (`HeadService.subscribe_events`): name -> what its fields are
EVENTS = {
    "fault": "error, kind, exit_code, servo_id: what ended the live session",
    "owner": "client, number: a new owner took the head (None: STOP left it without one)",
    "arrived": "pan, tilt: a planned move or sequence arrived",
    "ended": "kind, name, outcome: a planned move ended (outcome \"arrived\", or why not: superseded, a fault)",
    "stopped": "why, pan, tilt: STOP brought the head to rest",
    "deadman": "why: a client went away while its motion ran on; the head was brought to rest",
    "warning": "text: what the head warned about (an exit policy that failed, a clamped target)",
}


@dataclass(frozen=True)
class MoveProgress:
    """A planned move or sequence under way in the live session."""

    kind: str                          # "move", "home", "sequence" (the adapter's words)
    name: str
    started_s: float                   # the service's clock when it was asked for
    duration_s: float | None = None    # of the pass running, once planned
    t_s: float | None = None           # into the pass, once it runs
    step: str | None = None            # the sequence step running
    stopping: bool = False             # STOP was asked

    def as_dict(self, now_s: float) -> dict:
        """The web console's `job` object."""
        return {"kind": self.kind, "name": self.name, "elapsed_s": round(now_s - self.started_s, 2),
                "duration_s": None if self.duration_s is None else round(self.duration_s, 2),
                "t_s": None if self.t_s is None else round(self.t_s, 2), "step": self.step,
                "stopping": self.stopping}


@dataclass(frozen=True)
class ServiceState:
    """One snapshot of a served head: its live session's last tick (None: no session runs), who
    owns it, the move under way, the last faults, why the dead-man last stopped it."""

    live: LiveState | None
    torque_on: bool
    owner: Any
    move: MoveProgress | None
    fault: BaseException | None        # what ended the last session, until the next motion
    faults: tuple[str, ...] = ()       # the last ones, oldest first
    fault_count: int = 0
    deadman: str | None = None

    @property
    def running(self) -> bool:
        return self.live is not None and self.live.running


def finite(doc: Any) -> Any:
    """NaN/inf as null, for JSON."""
    if isinstance(doc, dict):
        return {k: finite(v) for k, v in doc.items()}
    if isinstance(doc, (list, tuple)):
        return [finite(v) for v in doc]
    if isinstance(doc, float) and not math.isfinite(doc):
        return None
    return doc
