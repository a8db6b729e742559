"""Faults the emulated bus can inject: lost, corrupted or delayed replies, noise, timed servo faults.

`FaultConfig` is read by the bus for every reply, so its fields may be changed while it serves.
Rates are probabilities in [0, 1]: `drop_rate` per reply, `corrupt_rate` per reply *byte* (the byte
is XORed with a random non-zero value), `garbage_rate` per reply (1..8 random bytes are sent
before it). `latency_ms` is added to every reply. `scheduled` faults fire at `at_s` seconds after
the bus started: "unplug" (the servo goes silent), "replug", or a hardware error kind (overload,
overheat, voltage, encoder, shock). `seed` makes the random draws reproducible.
"""
from __future__ import annotations

import random
import re
from dataclasses import dataclass, field

SCHEDULED_KINDS = ("unplug", "replug", "overload", "overheat", "voltage", "encoder", "shock")


class FaultSpecError(ValueError):
    """A fault setting or a fault spec ("KIND:ID@SECONDS") the emulator cannot use; the message says
    what was given and what is accepted. (The emulator stands apart from the controller: the
    `pantilt sim` command turns this into its usage error.)"""


_SPEC = re.compile(r"^\s*([a-z]+)\s*:\s*(\d+)\s*@\s*([0-9]*\.?[0-9]+(?:[eE][-+]?\d+)?)\s*$")


@dataclass(frozen=True)
class ScheduledFault:
    """`kind` happens to servo `servo_id` at `at_s` seconds after the bus started."""

    kind: str
    servo_id: int
    at_s: float

    def __post_init__(self):
        if self.kind not in SCHEDULED_KINDS:
            raise FaultSpecError(f"unknown fault kind {self.kind!r}; expected one of {', '.join(SCHEDULED_KINDS)}")
        if not 0 <= self.servo_id <= 252:
            raise FaultSpecError(f"fault servo ID must be 0..252, got {self.servo_id}")
        if not self.at_s >= 0:
            raise FaultSpecError(f"fault time must be >= 0 s, got {self.at_s}")


@dataclass
class FaultConfig:
    """Mutable fault settings of one bus (see the module docstring for units)."""

    drop_rate: float = 0.0
    corrupt_rate: float = 0.0
    garbage_rate: float = 0.0
    latency_ms: float = 0.0
    scheduled: list[ScheduledFault] = field(default_factory=list)
    seed: int | None = None
    rng: random.Random = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        for name in ("drop_rate", "corrupt_rate", "garbage_rate"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise FaultSpecError(f"{name.replace('_', '-')} must be within 0..1, got {value}")
        if not self.latency_ms >= 0:
            raise FaultSpecError(f"latency-ms must be >= 0, got {self.latency_ms}")
        self.scheduled = list(self.scheduled)
        self.rng = random.Random(self.seed)

    @property
    def active(self) -> bool:
        """True when a reply may be altered (the fast path skips all draws otherwise)."""
        return bool(self.drop_rate or self.corrupt_rate or self.garbage_rate or self.latency_ms)

    def mangle(self, reply: bytes) -> bytes | None:
        """The bytes to send instead of `reply` (None: dropped)."""
        rng = self.rng
        if self.drop_rate and rng.random() < self.drop_rate:
            return None
        out = bytearray(reply)
        if self.corrupt_rate:
            for i in range(len(out)):
                if rng.random() < self.corrupt_rate:
                    out[i] ^= rng.randrange(1, 256)
        if self.garbage_rate and rng.random() < self.garbage_rate:
            out[0:0] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 8)))
        return bytes(out)


def parse_fault_spec(text: str) -> ScheduledFault:
    """"KIND:ID@SECONDS", e.g. "unplug:1@2.5" -> ScheduledFault("unplug", 1, 2.5); FaultSpecError if bad."""
    match = _SPEC.match(text)
    if not match:
        raise FaultSpecError(f"bad fault {text!r}: expected KIND:ID@SECONDS, e.g. unplug:1@2.5 "
                         f"(KIND: {', '.join(SCHEDULED_KINDS)})")
    kind, servo_id, at_s = match.group(1), int(match.group(2)), float(match.group(3))
    return ScheduledFault(kind, servo_id, at_s)
