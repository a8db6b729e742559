"""Run a motion sequence file (docs/sequences.md), writing a trace of every control tick.

A sequence is validated and planned whole before anything moves; `loop: forever` sequences run
until Ctrl-C, or `passes=N` times.
"""
import os
import sys
import tempfile

from pantilt.controller import Head, load_sequence

here = os.path.dirname(os.path.abspath(__file__))
sequence = load_sequence(os.path.join(here, "..", "config", "sequences", "demo.yaml"))   # ~11 s

with tempfile.TemporaryDirectory() as folder, Head.open(sys.argv[1] if len(sys.argv) > 1 else None) as head:
    trace = os.path.join(folder, "demo.csv")
    result = head.run(sequence, trace=trace)
    end = result.final_reading
    with open(trace, encoding="utf-8") as rows:
        ticks_in_trace = sum(1 for row in rows if row[:1].isdigit())   # data rows (not the header, not # lines)
    print(f"{sequence.name}: {result.plan.n_samples} samples planned, {result.ticks_sent} ticks sent, "
          f"{ticks_in_trace} rows traced, ended at pan {end.pan_deg:.2f} deg, tilt {end.tilt_deg:.2f} deg")
