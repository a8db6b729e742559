"""The sequences of the web console's folder: listed, found by name only (never a path), their
dry-run plans and plots from where the head is (as `pantilt run NAME --dry-run [--plot]`)."""
from __future__ import annotations

import os
from typing import Any, Callable

from ..errors import PantiltError, UsageError
from ..runtime.head import Head
from ..settings.model import HeadConfig


class SequenceFolder:
    """The folder `sequences_dir`; `where()`: (pan_deg, tilt_deg) the head is at (None: unknown)."""

    def __init__(self, config: HeadConfig, sequences_dir: str, where: Callable[[], tuple]):
        self.config = config
        self.sequences_dir = sequences_dir
        self._where = where
        self._planner = Head(config)            # dry runs only: never opens the bus

    def sequences(self) -> list[dict]:
        from ..report.sequences import description

        found = []
        for entry in sorted(os.listdir(self.sequences_dir)):
            path = os.path.join(self.sequences_dir, entry)
            if entry.endswith(".yaml") and os.path.isfile(path):
                try:
                    text = description(path)
                    problem = None
                except PantiltError as err:
                    text, problem = "", str(err)
                found.append({"name": entry[:-len(".yaml")], "description": text, "problem": problem})
        return found

    def sequence_path(self, name: Any) -> str:
        """The file of sequence `name` in the folder; UsageError for any other name (no paths)."""
        names = {s["name"] for s in self.sequences()}
        if not isinstance(name, str) or name not in names:
            raise UsageError(f"no sequence {name!r} in {self.sequences_dir} (known: {', '.join(sorted(names))})")
        return os.path.join(self.sequences_dir, name + ".yaml")

    def dry_run(self, name: str) -> dict:
        """The plan of one pass from where the head is (as `pantilt run NAME --dry-run` lists it)."""
        timeline = self._timeline(name)
        plan = timeline.plan
        return {"name": name, "duration_s": round(timeline.duration_s, 3), "rate_hz": timeline.rate_hz,
                "moves": timeline.n_moves, "waits": timeline.n_waits, "loop_forever": timeline.loop_forever,
                "peak_pan_dps": round(float(plan.peak_pan_speed_dps), 2),
                "peak_tilt_dps": round(float(plan.peak_tilt_speed_dps), 2),
                "steps": [{"n": s.index + 1, "kind": s.kind, "name": s.name, "start_s": round(s.start_s, 3),
                           "duration_s": round(s.duration_s, 3), "pan": round(s.to_pan_deg, 2),
                           "tilt": round(s.to_tilt_deg, 2)} for s in timeline.steps[:200]]}

    def plot_png(self, name: str) -> bytes:
        """The dry-run plot (angles, speeds, sky chart) as `pantilt run NAME --dry-run --plot` draws it."""
        import io

        from ..report.plot import plot_trace, require_matplotlib
        from ..sequence.timeline import plan_columns

        require_matplotlib()
        timeline = self._timeline(name)
        buffer = io.BytesIO()
        plot_trace(plan_columns(timeline.plan), buffer, step_names=timeline.step_names,   # type: ignore[arg-type]
                   title=f"{name} (planned)")
        return buffer.getvalue()

    def _timeline(self, name: str):
        path = self.sequence_path(name)
        pan, tilt = self._where()
        return self._planner.plan_sequence(load(path), from_pan_deg=pan if pan is not None else 0.0,
                                           from_tilt_deg=tilt if tilt is not None else 0.0)


def load(path: str):
    from ..sequence.reader import load_sequence
    return load_sequence(path)
