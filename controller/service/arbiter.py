"""Who may command a served head: one owner, the latest command wins, STOP always wins. Pure.

Every adapter (web, Zenoh, rotctld) names its clients (any hashable: a socket, a connection, the
Zenoh link) and asks here before a motion reaches the live session:

- **The latest command wins.** A motion command from any client makes it the owner and supersedes
  whatever ran before (a planned move still waiting for its arrival learns it was superseded, and
  by what: `superseded_by`).
- **An exclusive planned move** (the web console's moves and sequences) refuses every other motion
  command (`Busy`, with the text its requester gave) until it ends. Nothing else is exclusive.
- **STOP always wins**, from anyone, exclusive move or not: it supersedes everything and leaves the
  head without an owner.
- **The dead-man**: a client that goes away (or falls silent) while it owns a motion that keeps the
  head moving on its behalf (a jog, a target moving at a rate, a planned path) brings the head to
  rest; a plain target is held (the head goes there and stays, as a rotator does).
"""
from __future__ import annotations

import threading
from dataclasses import dataclass

from ..errors import UsageError

LATER_COMMAND = "a later command (a target or another cmd)"


class Busy(UsageError):
    """An exclusive planned move runs; only STOP is taken meanwhile."""


@dataclass(frozen=True)
class Owner:
    """The client of the last motion command, and whether that motion runs on without it."""

    client: object
    runs: bool          # a jog, a target with rates, a planned path: the dead-man stops it
    number: int         # the motion's number (each new motion, and each STOP, counts one up)


class Arbiter:
    """The arbitration of one served head (module docstring). Thread-safe."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.number = 0                   # the current motion's number
        self.owner: Owner | None = None
        self.superseded_by = ""           # what ended the motion before the current one
        self._exclusive: tuple[int, str] | None = None   # (number, the refusal's text)

    def claim(self, client: object, *, runs: bool, why: str = LATER_COMMAND,
              exclusive: str | None = None) -> int:
        """A new motion of `client`: its number. Busy while an exclusive move runs. `exclusive`: the
        refusal others get until `release(number)` (the move ended)."""
        with self._lock:
            if self._exclusive is not None:
                raise Busy(self._exclusive[1])
            self.number += 1
            self.superseded_by = why
            self.owner = Owner(client, runs, self.number)
            if exclusive is not None:
                self._exclusive = (self.number, exclusive)
            return self.number

    def check(self) -> None:
        """Busy while an exclusive move runs (a refusal before anything else is touched)."""
        exclusive = self._exclusive
        if exclusive is not None:
            raise Busy(exclusive[1])

    def stop(self, why: str = "a stop command") -> int:
        """STOP (from anyone, never refused): supersedes everything; nobody owns the head."""
        with self._lock:
            self.number += 1
            self.superseded_by = why
            self.owner = None
            self._exclusive = None
            return self.number

    def release(self, number: int) -> None:
        """The motion `number` ended: an exclusive move no longer refuses others."""
        with self._lock:
            if self._exclusive is not None and self._exclusive[0] == number:
                self._exclusive = None

    def current(self, number: int) -> bool:
        """Motion `number` has not been superseded."""
        return self.number == number

    @property
    def busy(self) -> bool:
        return self._exclusive is not None

    def left(self, client: object) -> bool:
        """`client` went away: True when the head must be brought to rest (the dead-man: it owned a
        motion that runs on without it). It owns nothing from now on either way."""
        with self._lock:
            owner = self.owner
            if owner is None or owner.client != client:
                return False
            self.owner = None
            return owner.runs
