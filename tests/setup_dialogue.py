"""A person at `pantilt setup`'s terminal, for the Ctrl-C tests: the lines typed (answers, and the
emulated hand's `hand ...` lines, which answer nothing), and a terminal that stops at question N."""
from __future__ import annotations

import io


class InterruptedInput(io.StringIO):
    """A terminal whose user types `lines`, then presses Ctrl-C at the next question."""

    def readline(self, *args):
        line = super().readline(*args)
        if not line:
            raise KeyboardInterrupt
        return line


def typed(lines) -> str:
    return "".join(f"{line}\n" for line in lines)


def questions_in(lines) -> int:
    """How many questions `lines` answer (a `hand ...` line answers none)."""
    return sum(1 for line in lines if not line.startswith("hand "))


def interrupted_at(lines, answered: int) -> InterruptedInput:
    """A terminal on which the first `answered` questions get their lines of `lines` (and the hand
    lines before them), then Ctrl-C."""
    kept, asked = [], 0
    for line in lines:
        if not line.startswith("hand ") and asked == answered:
            break
        asked += 0 if line.startswith("hand ") else 1
        kept.append(line)
    return InterruptedInput(typed(kept))


def holding(bus) -> None:
    """A head left holding: every emulated servo's torque on (a `VirtualSim.prepare`)."""
    for servo in bus.servos:
        servo.write_register("Torque Enable", 1)
