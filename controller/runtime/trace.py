"""CSV traces: one row per control tick, written as it happens and flushed, so that after a failure
or a signal the file still holds every tick that was sent, and a last `# stop: ...` summary line.

Columns (degrees and seconds): `t,qw,qx,qy,qz,pan_cmd,tilt_cmd`, then `step` for sequences, then
`pan_meas,tilt_meas,stale` when a bus was used (then `pan_target,tilt_target` in a live session's
trace, `follow`), then, last in every trace of a run on a bus (`move-to`, `run`, `follow`), `t_sent,t_read`.

- `t`: the tick's time on the path (the plan's time, shifted by the ticks the step clamp held the
  path back: `runtime/goal_limiter.py`); rows are one control period apart.
- `t_sent`: when the row's goal was written to the bus, and `t_read`: when its read-back
  (`pan_meas,tilt_meas,stale`) was complete, both in seconds since the run started, on the
  loop's clock (`time.monotonic`, or the virtual clock under test). The read-back of a row is the
  reading taken after that row's goal was sent (the same tick), so `t_read - t_sent` is the
  tick's bus time and `diff(t_sent)` the real tick spacing. `t_read` is empty when the read failed
  (the row then carries the last good reading, `stale` 1).
- A dry run's trace (`--dry-run --trace`) is the plan alone: no bus, no `t_sent,t_read`.
"""
from __future__ import annotations

import contextlib
import io
import math
import os
from typing import Sequence

import numpy as np

from ..errors import OutputError, UsageError

PLAN_COLUMNS = ("t", "qw", "qx", "qy", "qz", "pan_cmd", "tilt_cmd")
STEP_COLUMNS = ("step",)
MEASURED_COLUMNS = ("pan_meas", "tilt_meas", "stale")
TIMING_COLUMNS = ("t_sent", "t_read")     # appended last (module docstring)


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
    """Appends rows to a CSV file and flushes each one. A context manager; `close()` is idempotent.

    `max_bytes` caps the file: a row that would take it past the cap first moves it to
    `PATH.1` (replacing an older one) and starts `PATH` afresh with the header, so a run that
    never ends keeps at most two files of `max_bytes` each, the newest ticks in `PATH`.

    A write that fails (a full disk, `ulimit -f`) raises `OutputError` naming the file and the
    OS reason, once; the writer is then `failed` and drops everything after, so the caller can
    still stop the head in its own time.
    """

    def __init__(self, path: str, columns: Sequence[str], max_bytes: int | None = None):
        self.path = path
        self.columns = tuple(columns)
        self.max_bytes = max_bytes
        self.rows_written = 0
        self.failed: OutputError | None = None
        self._header = ",".join(self.columns) + "\n"
        self._file: io.TextIOBase | None = None
        self._size = 0
        if max_bytes is not None:
            with contextlib.suppress(FileNotFoundError):   # an older run's: not part of this one
                os.unlink(self.rotated_path)
        self._open()

    @property
    def rotated_path(self) -> str:
        return self.path + ".1"

    def _open(self) -> None:
        self._file = open(self.path, "w", encoding="utf-8", newline="")
        self._size = 0
        self._emit(self._header)

    def _opened(self) -> io.TextIOBase:
        assert self._file is not None, "rows are written between open and close"
        return self._file

    def _emit(self, text: str, n_bytes: int | None = None) -> None:
        """Write and flush `text` (whole lines; `n_bytes` long, or ASCII like every row), rotating
        first when it would pass the cap."""
        if self.failed is not None:
            return
        n_bytes = len(text) if n_bytes is None else n_bytes
        try:
            if self.max_bytes is not None and self._size > len(self._header) \
                    and self._size + n_bytes > self.max_bytes:
                self._opened().close()
                os.replace(self.path, self.rotated_path)
                self._open()
            file = self._opened()
            file.write(text)
            file.flush()
            self._size += n_bytes
        except OSError as err:
            self._fail(err)

    def _fail(self, err: OSError) -> None:
        self.failed = OutputError(f"cannot write the trace {self.path}: {err.strerror or err}")
        with contextlib.suppress(OSError):  # what is still buffered fails again: let it go
            if self._file is not None:
                self._file.close()
        self._file = None
        raise self.failed from err

    def write_row(self, *values) -> None:
        """One tick; `values` in the order of `columns`."""
        if len(values) != len(self.columns):
            raise ValueError(f"trace row has {len(values)} values, expected {len(self.columns)}")
        if self.failed is None:
            self._emit(",".join(_format(v) for v in values) + "\n")
            self.rows_written += 1

    def write_rows(self, columns: dict[str, np.ndarray]) -> None:
        """Many ticks at once (a dry-run plan): `columns` maps every column name to an array."""
        arrays = [np.asarray(columns[name]) for name in self.columns]
        lines = [",".join(_format(v) for v in row) + "\n" for row in zip(*arrays)]
        if self.max_bytes is None:
            self._emit("".join(lines))
            self.rows_written += len(lines)
            return
        for line in lines:
            self._emit(line)
            self.rows_written += 1

    def write_summary(self, text: str) -> None:
        """The closing `# ...` line: why the run stopped, counters."""
        line = f"# {text}\n"
        self._emit(line, len(line.encode("utf-8")))

    def close(self) -> None:
        if self._file is not None:
            file, self._file = self._file, None
            try:
                file.close()
            except OSError as err:
                if self.failed is None:
                    self.failed = OutputError(f"cannot write the trace {self.path}: {err.strerror or err}")
                    raise self.failed from err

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


def open_trace(path: str, columns: Sequence[str], max_bytes: int | None = None) -> TraceWriter:
    """A `TraceWriter` for a run; a path that cannot be written is the user's error, naming it."""
    try:
        return TraceWriter(path, columns, max_bytes=max_bytes)
    except OSError as err:
        raise UsageError(f"cannot write the trace {path}: {err.strerror or err}") from err
