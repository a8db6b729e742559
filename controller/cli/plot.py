"""The CLI's `--plot`: `report/plot.py` draws it (shared with the web console); re-exported here."""
from __future__ import annotations

from ..report.plot import MAX_LABELLED_STEPS, MAX_NAMED_STEPS, plot_trace, require_matplotlib  # noqa: F401
