"""`wait_for`: poll a condition on real time until it holds, with a generous deadline (the machine
is shared), never a fixed sleep for an outcome. The tests' modules wrap it with their own defaults."""
from __future__ import annotations

import time
from typing import Callable, TypeVar

T = TypeVar("T")


def wait_for(condition: Callable[[], T], what: str, timeout_s: float, every_s: float = 0.01) -> T:
    """The condition's first truthy value, looked at every `every_s` until `timeout_s` has passed
    (and once more then); AssertionError naming `what` otherwise."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
        time.sleep(every_s)
