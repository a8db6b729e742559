"""Warnings for bad input lines that cannot flood stderr (`pantilt follow`, local and `--remote`).

The first FIRST_WARNINGS bad lines get one warning each, with their line number; after that the
bad lines are counted and said at most once every SUMMARY_PERIOD_S ("N more bad lines since line
L ..."), and whatever is left when the input ends (`finish()`). The command's last line gives the
total ("..., 38500 bad lines skipped").
"""
from __future__ import annotations

import threading
import time
from typing import Callable

FIRST_WARNINGS = 10
SUMMARY_PERIOD_S = 5.0


class BadLines:
    """Counts bad lines and warns about them through `warn(text)`, bounded as the docstring says."""

    def __init__(self, warn: Callable[[str], None], source: str = "stdin", *,
                 clock: Callable[[], float] = time.monotonic):
        self.warn, self.source, self._clock = warn, source, clock
        self.count = 0
        self._lock = threading.Lock()
        self._unsaid = 0                  # bad lines since the last warning or summary
        self._unsaid_from = 0             # ... the first of them
        self._last: tuple[int, str] = (0, "")
        self._said_s = 0.0

    def bad(self, line_number: int, problem: str) -> None:
        """One more bad line: a warning (the first few), or counted for the next summary."""
        with self._lock:
            self.count += 1
            if self.count <= FIRST_WARNINGS:
                self._said_s = self._clock()
                tail = (f" (further bad lines are summarised every {SUMMARY_PERIOD_S:g} s)"
                        if self.count == FIRST_WARNINGS else "")
                self.warn(f"{self.source}:{line_number}: {problem}; line skipped{tail}")
                return
            if not self._unsaid:
                self._unsaid_from = line_number
            self._unsaid += 1
            self._last = (line_number, problem)
            if self._clock() - self._said_s >= SUMMARY_PERIOD_S:
                self._summarise()

    def poll(self) -> None:
        """Say the summary if one is due (called now and then while the input is quiet)."""
        with self._lock:
            if self._unsaid and self._clock() - self._said_s >= SUMMARY_PERIOD_S:
                self._summarise()

    def finish(self) -> None:
        """The input ended: say what is left unsaid."""
        with self._lock:
            if self._unsaid:
                self._summarise()

    def _summarise(self) -> None:
        number, problem = self._last
        plural = "s" * (self._unsaid != 1)
        self.warn(f"{self.source}: {self._unsaid} more bad line{plural} since line {self._unsaid_from}, skipped "
                  f"(the last, line {number}: {problem})")
        self._unsaid = 0
        self._said_s = self._clock()
