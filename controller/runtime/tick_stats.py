"""Tick start-time errors in bounded memory: a log-spaced histogram instead of a list per tick.

A `loop: forever` run ticks 360,000 times an hour at 100 Hz; keeping every error would grow by
~11.5 MB an hour. The histogram has a fixed number of bins (1 % wide, 1 us to 10 s), so a
percentile read from it is within 0.5 % of the exact one, far finer than the figures printed
(0.01 ms); the count, mean and maximum are exact.
"""
from __future__ import annotations

import math
from typing import Iterable, Sequence

_LOW_S = 1e-6                  # errors below this (and exact zeros) share the first bin
_HIGH_S = 10.0                 # errors above this share the last bin (the max stays exact)
_RATIO = 1.01                  # neighbouring bin edges differ by 1 %
_LOG_RATIO = math.log(_RATIO)
_N_BINS = int(math.ceil(math.log(_HIGH_S / _LOW_S) / _LOG_RATIO)) + 2


class ErrorHistogram:
    """Non-negative errors in seconds: `add()` one, `percentile_s(p)`, `merge()` another."""

    __slots__ = ("counts", "count", "total_s", "max_s")

    def __init__(self, values_s: Iterable[float] = ()):
        self.counts = [0] * _N_BINS
        self.count = 0
        self.total_s = 0.0
        self.max_s = 0.0
        for value_s in values_s:
            self.add(value_s)

    def add(self, value_s: float) -> None:
        if value_s < _LOW_S:
            index = 0
        elif value_s >= _HIGH_S:
            index = _N_BINS - 1
        else:
            index = 1 + int(math.log(value_s / _LOW_S) / _LOG_RATIO)
        self.counts[index] += 1
        self.count += 1
        self.total_s += value_s
        if value_s > self.max_s:
            self.max_s = value_s

    def merge(self, other: "ErrorHistogram") -> None:
        self.counts = [a + b for a, b in zip(self.counts, other.counts)]
        self.count += other.count
        self.total_s += other.total_s
        self.max_s = max(self.max_s, other.max_s)

    def __len__(self) -> int:
        return self.count

    def percentile_s(self, percentile: float) -> float:
        """The `percentile` (0..100) in seconds, NaN when empty: the geometric centre of the bin
        holding that rank (the nearest-rank definition), never above the exact maximum."""
        if self.count == 0:
            return math.nan
        rank = max(1, math.ceil(percentile / 100.0 * self.count))
        if rank >= self.count:
            return self.max_s
        seen = 0
        for index, n in enumerate(self.counts):
            seen += n
            if seen >= rank:
                return min(_bin_centre_s(index), self.max_s)
        return self.max_s

    def percentiles_ms(self, percentiles: Sequence[float]) -> list[float]:
        return [self.percentile_s(p) * 1e3 for p in percentiles]


def _bin_centre_s(index: int) -> float:
    if index == 0:
        return 0.0
    if index == _N_BINS - 1:
        return _HIGH_S
    return _LOW_S * _RATIO ** (index - 0.5)
