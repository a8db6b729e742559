"""The `utc_s` column of a tracking trace (`pantilt track --trace`): the UTC (Unix seconds) each row's
goal was sent for, inserted beside `t` once the run has ended (the live trace is written by the
loop, which knows no UTC). Rows are mapped through the provider's clock: the trace's `t_sent` is
seconds on the loop's clock since the loop started, and one tick's state (`LiveState`: its `t_s`
and `monotonic_s`) ties the two clocks together."""
from __future__ import annotations

import math
import os


def add_utc_column(path: str, utc_at, t_s: float, monotonic_s: float) -> int:
    """Rewrite the trace at `path` with `utc_s` after `t`; `utc_at(loop_clock_s)` gives the UTC.
    (t_s, monotonic_s): a tick of the run (its row's t, and the loop clock when it was sent).
    Returns the number of rows given a UTC."""
    with open(path, encoding="utf-8") as handle:
        lines = handle.read().splitlines()
    if not lines:
        return 0
    header = lines[0].split(",")
    t_col, sent_col = header.index("t"), header.index("t_sent")
    origin_s = _origin(lines[1:], t_col, sent_col, t_s, monotonic_s)
    out = [",".join(header[:t_col + 1] + ["utc_s"] + header[t_col + 1:])]
    done = 0
    for line in lines[1:]:
        if line.startswith("#"):
            out.append(line)
            continue
        cells = line.split(",")
        sent = cells[sent_col] if sent_col < len(cells) else ""
        utc = f"{utc_at(origin_s + float(sent)):.3f}" if sent and math.isfinite(origin_s) else ""
        done += bool(utc)
        out.append(",".join(cells[:t_col + 1] + [utc] + cells[t_col + 1:]))
    temporary = path + ".utc"
    with open(temporary, "w", encoding="utf-8") as handle:
        handle.write("\n".join(out) + "\n")
    os.replace(temporary, path)
    return done


def _origin(rows: list[str], t_col: int, sent_col: int, t_s: float, monotonic_s: float) -> float:
    """The loop clock at the loop's start: the tick `t_s` was sent at `monotonic_s`, its row says
    `t_sent` seconds after the start."""
    for line in rows:
        cells = line.split(",")
        if line.startswith("#") or len(cells) <= sent_col or not cells[sent_col]:
            continue
        if abs(float(cells[t_col]) - t_s) < 1e-6:
            return monotonic_s - float(cells[sent_col])
    return math.nan
