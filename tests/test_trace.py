"""Traces: every row is on disk as soon as it is written, cells round-trip, the summary comes last."""
import math

import numpy as np

from pantilt.controller.runtime.trace import TraceWriter, read_trace, trace_columns


def test_rows_are_flushed_as_written_and_read_back(tmp_path):
    path = tmp_path / "t.csv"
    columns = trace_columns(with_step=True, with_measured=True)
    with TraceWriter(str(path), columns) as trace:
        trace.write_row(0.01, *np.array([1.0, 0.0, 0.0, 0.0]), 10.5, -3.25, np.int64(2), 10.4, math.nan, True)
        # a second reader sees the row before the writer is closed (a killed process loses nothing)
        assert path.read_text().splitlines()[1].startswith("0.010000,1.000000")
        trace.write_summary("stop: done; ticks_sent=1")
    data, comments = read_trace(str(path))
    assert list(data) == list(columns)
    assert data["pan_cmd"][0] == 10.5 and data["tilt_cmd"][0] == -3.25 and data["step"][0] == 2
    assert math.isnan(data["tilt_meas"][0]) and data["stale"][0] == 1
    assert comments == ["stop: done; ticks_sent=1"]


def test_a_dry_run_plan_writes_all_rows_at_once(tmp_path):
    path = tmp_path / "plan.csv"
    n = 5
    with TraceWriter(str(path), trace_columns()) as trace:
        trace.write_rows({name: np.linspace(0, 1, n) for name in trace.columns})
        assert trace.rows_written == n
    data, _ = read_trace(str(path))
    np.testing.assert_allclose(data["t"], np.linspace(0, 1, n), atol=1e-6)
