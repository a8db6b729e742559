"""CSV traces: one row per control tick, written as it happens and flushed, so that after a failure
or a signal the file still holds every tick that was sent, and a last `# stop: ...` summary line.

Columns (degrees and seconds): `t,qw,qx,qy,qz,pan_cmd,tilt_cmd`, then `step` for sequences, then
`pan_meas,tilt_meas,stale` when a bus was used.
"""
from __future__ import annotations

import io
import math
from typing import Sequence

import numpy as np

PLAN_COLUMNS = ("t", "qw", "qx", "qy", "qz", "pan_cmd", "tilt_cmd")
STEP_COLUMNS = ("step",)
MEASURED_COLUMNS = ("pan_meas", "tilt_meas", "stale")


def trace_columns(with_step: bool = False, with_measured: bool = False) -> tuple[str, ...]:
    return PLAN_COLUMNS + (STEP_COLUMNS if with_step else ()) + (MEASURED_COLUMNS if with_measured else ())


def _format(value) -> str:
    if isinstance(value, float):  # the common case, numpy float64 included: checked first (hot path)
        return f"{value:.6f}" if value == value else ""   # NaN -> empty cell
    if isinstance(value, (bool, np.bool_)):
        return "1" if value else "0"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if value is None:
        return ""
    value = float(value)
    return f"{value:.6f}" if value == value else ""


class TraceWriter:
    """Appends rows to a CSV file and flushes each one. A context manager; `close()` is idempotent."""

    def __init__(self, path: str, columns: Sequence[str]):
        self.path = path
        self.columns = tuple(columns)
        self._file: io.TextIOBase | None = open(path, "w", encoding="utf-8", newline="")
        self._file.write(",".join(self.columns) + "\n")
        self._file.flush()
        self.rows_written = 0

    def write_row(self, *values) -> None:
        """One tick; `values` in the order of `columns`."""
        if len(values) != len(self.columns):
            raise ValueError(f"trace row has {len(values)} values, expected {len(self.columns)}")
        self._file.write(",".join(_format(v) for v in values) + "\n")
        self._file.flush()
        self.rows_written += 1

    def write_rows(self, columns: dict[str, np.ndarray]) -> None:
        """Many ticks at once (a dry-run plan): `columns` maps every column name to an array."""
        arrays = [np.asarray(columns[name]) for name in self.columns]
        buffer = io.StringIO()
        for row in zip(*arrays):
            buffer.write(",".join(_format(v) for v in row) + "\n")
        self._file.write(buffer.getvalue())
        self._file.flush()
        self.rows_written += len(arrays[0]) if arrays else 0

    def write_summary(self, text: str) -> None:
        """The closing `# ...` line: why the run stopped, counters."""
        self._file.write(f"# {text}\n")
        self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> "TraceWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_trace(path: str) -> tuple[dict[str, np.ndarray], list[str]]:
    """Columns as float arrays and the `#` summary lines (for tests and plots)."""
    with open(path, encoding="utf-8") as handle:
        lines = handle.read().splitlines()
    header = lines[0].split(",")
    comments = [line[1:].strip() for line in lines[1:] if line.startswith("#")]
    rows = [line.split(",") for line in lines[1:] if line and not line.startswith("#")]
    data = {name: np.array([float(r[i]) if r[i] != "" else math.nan for r in rows])
            for i, name in enumerate(header)}
    return data, comments
