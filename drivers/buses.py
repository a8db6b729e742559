"""The head bus class of a head's protocol: `head_bus_class(head)` -> `HeadBus` (Protocol 2.0,
X-series) or `HeadBus1` (Protocol 1.0: AX, MX on 1.0 firmware), by `head.bus.protocol`."""
from __future__ import annotations

from .head_bus import HeadBus
from .head_bus1 import HeadBus1
from .head_settings import HeadSettings


def head_bus_class(head: HeadSettings) -> type[HeadBus]:
    return HeadBus1 if int(head.bus.protocol) == 1 else HeadBus
