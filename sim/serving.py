"""`ServingThread`: what the emulator's servers (the pty bus, the hand's socket) share: they serve
from one daemon thread, started by `start()` and ended by `close()` (idempotent), and are context
managers. A subclass writes `_serve` (it returns once `_stopping` is set), its `start()` (open what
it serves on, then `_start_serving`) and its `close()` (`_stop_serving`, then release it)."""
from __future__ import annotations

import threading
from typing import Callable, Self


class ServingThread:
    def __init__(self) -> None:
        self._thread: threading.Thread | None = None
        self._stopping = threading.Event()

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    def start(self) -> Self:
        raise NotImplementedError

    def close(self) -> None:
        raise NotImplementedError

    def _serve(self) -> None:
        raise NotImplementedError

    def _start_serving(self, name: str) -> None:
        """`_serve` in a daemon thread called `name`."""
        self._thread = threading.Thread(target=self._serve, name=name, daemon=True)
        self._thread.start()

    def _stop_serving(self, wake: Callable[[], None] | None = None) -> bool:
        """Set `_stopping`, `wake()` a thread that may be blocked waiting, and wait for it to end (5 s
        at most); False when it was not serving (nothing to release)."""
        thread, self._thread = self._thread, None
        if thread is None:
            return False
        self._stopping.set()
        if wake is not None:
            wake()
        thread.join(timeout=5.0)
        return True
