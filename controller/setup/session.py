"""What `pantilt setup` and `pantilt calibrate` work on: the bus (a device, or the emulated head
of --sim with its hand) and where the answers come from (a terminal, or --answers FILE / `-`)."""
from __future__ import annotations

import contextlib
import sys
from typing import Callable, Iterator

from ..errors import UsageError
from ..settings.model import DEFAULT_HEAD, HeadConfig
from .answers import MAX_ANSWERS_BYTES, FileAnswers, HandAction, TerminalAnswers
from .emulator import configured_head, factory_new_head
from .wire import SetupWire


@contextlib.contextmanager
def wizard_wire(port: str | None, sim: bool, head: HeadConfig | None = None, *, new: HeadConfig | None = None
                ) -> Iterator[tuple[SetupWire, HandAction | None]]:
    """(the wire, the emulated hand or None) for the block: the device at `port`, or with `sim`
    an emulated head: `head`'s servos as configured (`pantilt calibrate --sim`), else factory-new
    (`new`'s servos: the packaged configuration's by default)."""
    if not sim:
        assert port is not None
        if not port.strip():
            raise UsageError(f"--port {port!r} is empty (an unset shell variable?); give the serial port "
                             "or pty path, or --sim for an emulated head")
        yield SetupWire(port, port), None
        return
    emulated = factory_new_head(new or DEFAULT_HEAD) if head is None else configured_head(head)
    with emulated as (device, hand):
        yield SetupWire(device, "the emulated head"), hand


def answers_for(path: str | None, keys: set[str], hand: HandAction | None, say: Callable[[str], None]):
    """A terminal's answers (stdin) without `path`; else the file's (`-`: stdin read as the file)."""
    if path is None:
        if hand is not None:
            say("(an emulated head: type `hand pan 30` to turn its pan servo 30 deg, `hand tilt unplug` to unplug "
                "the tilt one)")
        return TerminalAnswers(sys.stdin, say, hand)
    if path == "-":
        text = sys.stdin.read(MAX_ANSWERS_BYTES + 1)
        if len(text) > MAX_ANSWERS_BYTES:
            raise UsageError(f"--answers -: standard input is larger than {MAX_ANSWERS_BYTES // 1024} KiB")
        return FileAnswers("<stdin>", text, keys, hand, say)
    return FileAnswers.load(path, keys, hand, say)
