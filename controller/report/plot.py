"""A PNG of a run or a plan: joint angles and angular speeds against time, and the boresight path on
a sky chart, with step boundaries marked.

Takes trace columns (the dict of arrays of `trace.read_trace`, or `sequence.plan_columns` for a dry
run), so a bus run is plotted after the fact from its trace, measured angles included. matplotlib is
an optional extra, imported only here and only when a plot is asked for; it draws off-screen (Agg
canvas, no pyplot, no display needed).
"""
from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np

from ..errors import UsageError
from ..sequence.timeline import boresight_speed_dps

MAX_LABELLED_STEPS = 40   # beyond this, step numbers would only be ink
MAX_NAMED_STEPS = 12      # step names along the time axis up to this many steps


def require_matplotlib() -> None:
    """UsageError (exit 2) telling how to install matplotlib when it is missing; call it before moving."""
    try:
        import matplotlib  # noqa: F401
        from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: F401
        from matplotlib.figure import Figure  # noqa: F401
    except ImportError as err:
        raise UsageError("--plot needs matplotlib: pip install 'pantilt[plot]'") from err


def plot_trace(columns: Mapping[str, np.ndarray], path: str, *, step_names: Sequence[str] | None = None,
               title: str | None = None, waypoints: Sequence[tuple[float, float]] = ()):
    """Draw `columns` (t, pan_cmd, tilt_cmd; optional step, pan_meas, tilt_meas) into the PNG `path`.
    `waypoints`: (pan_deg, tilt_deg) of the waypoints of paths through them, marked on the sky chart.
    Returns the matplotlib Figure (axes: angles, speeds, sky chart)."""
    require_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    t_s = np.asarray(columns.get("t", ()), dtype=float)
    if t_s.size == 0:
        raise UsageError(f"nothing to plot into {path}: the trace has no samples")
    pan_deg = np.asarray(columns["pan_cmd"], dtype=float)
    tilt_deg = np.asarray(columns["tilt_cmd"], dtype=float)
    measured = _measured(columns)
    boundaries = _step_boundaries(t_s, columns.get("step"))

    fig = Figure(figsize=(13, 8), dpi=100)   # fixed margins: constrained layout doubles the time
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2, 2, width_ratios=(1.6, 1), left=0.06, right=0.97, bottom=0.07, top=0.88,
                            wspace=0.18, hspace=0.12)
    ax_angles = fig.add_subplot(grid[0, 0])
    ax_speed = fig.add_subplot(grid[1, 0], sharex=ax_angles)
    ax_sky = fig.add_subplot(grid[:, 1], projection="polar")
    fig.suptitle(title or "pantilt motion")

    _angles_panel(ax_angles, t_s, pan_deg, tilt_deg, measured)
    _speeds_panel(ax_speed, t_s, pan_deg, tilt_deg)
    label_steps = len(boundaries) <= MAX_LABELLED_STEPS
    _step_marks(ax_angles, ax_speed, t_s, boundaries, step_names, label_steps)
    _sky_chart(ax_sky, t_s, pan_deg, tilt_deg, measured, boundaries, label_steps)
    _waypoint_marks(ax_sky, waypoints)
    try:
        # PNG whatever the name ends in (the CLI asks for .png); fast compression, still small
        fig.savefig(path, format="png", pil_kwargs={"compress_level": 3})
    except OSError as err:
        raise UsageError(f"cannot write the plot {path}: {err.strerror or err}") from err
    return fig


def _angles_panel(ax, t_s, pan_deg, tilt_deg, measured) -> None:
    """Joint angles over time, commanded and (when traced) read back."""
    ax.plot(t_s, pan_deg, color="tab:blue", label="pan commanded")
    ax.plot(t_s, tilt_deg, color="tab:orange", label="tilt commanded")
    if measured is not None:
        ax.plot(t_s, measured[0], color="tab:blue", linestyle="--", alpha=0.7, label="pan read back")
        ax.plot(t_s, measured[1], color="tab:orange", linestyle="--", alpha=0.7, label="tilt read back")
    ax.set_ylabel("joint angle (deg)")
    ax.legend(loc="best", fontsize="small")
    ax.grid(True, alpha=0.3)


def _speeds_panel(ax, t_s, pan_deg, tilt_deg) -> None:
    """The boresight's angular speed and each joint's rate over time."""
    ax.plot(t_s, boresight_speed_dps(t_s, pan_deg, tilt_deg), color="black", label="boresight")
    ax.plot(t_s, np.abs(_rate(t_s, pan_deg)), color="tab:blue", alpha=0.6, label="|pan rate|")
    ax.plot(t_s, np.abs(_rate(t_s, tilt_deg)), color="tab:orange", alpha=0.6, label="|tilt rate|")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("angular speed (deg/s)")
    ax.legend(loc="best", fontsize="small")
    ax.grid(True, alpha=0.3)


def _step_marks(ax_angles, ax_speed, t_s, boundaries, step_names, label_steps: bool) -> None:
    """A line where each step starts; above the angles, its number (and name, when few)."""
    starts_s = [start_s for start_s, _ in boundaries[1:]]
    for ax in (ax_angles, ax_speed):  # one collection, not one artist per step: fast with 1000 steps
        ax.vlines(starts_s, 0.0, 1.0, transform=ax.get_xaxis_transform(), color="grey",
                  linewidth=0.6, alpha=0.5)
    if not label_steps:
        return
    top = ax_angles.get_xaxis_transform()
    named = bool(step_names) and len(boundaries) <= MAX_NAMED_STEPS
    min_gap_s = 0.015 * (t_s[-1] - t_s[0])   # labels closer than this would print over each other
    for i, (start_s, step) in enumerate(boundaries):
        if i + 1 < len(boundaries) and boundaries[i + 1][0] - start_s < min_gap_s:
            continue  # a very short step: its successor's label takes the place
        text = str(step + 1)
        if named and 0 <= step < len(step_names):
            text += f" {_short(step_names[step])}"
        ax_angles.text(start_s, 1.01, text, transform=top, fontsize=7, color="grey",
                       ha="left", va="bottom", rotation=30 if named else 0)


def _sky_chart(ax, t_s, pan_deg, tilt_deg, measured, boundaries, label_steps: bool) -> None:
    """Azimuth = pan (0 = straight ahead at the top, counter-clockwise seen from above); radius =
    90 - elevation, so the zenith is the centre and the horizon the 90 deg circle."""
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(1)
    radius = 90.0 - tilt_deg
    ax.plot(np.radians(pan_deg), radius, color="black", linewidth=1.2, label="commanded")
    if measured is not None:
        ax.plot(np.radians(measured[0]), 90.0 - measured[1], color="tab:red", linestyle="--",
                linewidth=1.0, alpha=0.8, label="read back")
    ax.plot([math.radians(pan_deg[0])], [radius[0]], marker="o", color="tab:green", label="start")
    ends = [_last_index(t_s, boundaries, i) for i in range(len(boundaries))]
    ax.plot(np.radians(pan_deg[ends]), radius[ends], linestyle="none", marker=".", color="tab:purple")
    if label_steps:
        for i, index in enumerate(ends):
            ax.annotate(str(boundaries[i][1] + 1), (math.radians(pan_deg[index]), radius[index]),
                        fontsize=7, color="tab:purple", xytext=(3, 3), textcoords="offset points")
    outer = max(90.0, float(np.nanmax(radius)) + 5.0)
    ax.set_rlim(0.0, outer)
    ticks = [r for r in (0, 30, 60, 90, 120, 150, 180) if r <= outer]
    ax.set_rticks(ticks)
    ax.set_yticklabels([f"{90 - r:g}°" for r in ticks], fontsize=7)
    ax.set_title("boresight, azimuth/elevation (seen from above)", fontsize="medium")
    ax.legend(loc="lower left", fontsize="small", bbox_to_anchor=(-0.1, -0.12))


def _waypoint_marks(ax, waypoints: Sequence[tuple[float, float]]) -> None:
    """Each waypoint a path through waypoints passes, as a diamond on the sky chart."""
    if not len(waypoints):
        return
    pan_deg, tilt_deg = np.asarray(waypoints, dtype=float).reshape(-1, 2).T
    ax.plot(np.radians(pan_deg), 90.0 - tilt_deg, linestyle="none", marker="D", markersize=5,
            markerfacecolor="none", markeredgecolor="tab:red", label="waypoint")
    ax.legend(loc="lower left", fontsize="small", bbox_to_anchor=(-0.1, -0.12))


def _measured(columns) -> tuple[np.ndarray, np.ndarray] | None:
    if "pan_meas" not in columns or "tilt_meas" not in columns:
        return None
    pan = np.asarray(columns["pan_meas"], dtype=float)
    tilt = np.asarray(columns["tilt_meas"], dtype=float)
    if not np.isfinite(pan).any():
        return None
    return pan, tilt


def _step_boundaries(t_s: np.ndarray, step) -> list[tuple[float, int]]:
    """(start time, step index) of each step present in the samples, in order."""
    if step is None:
        return [(float(t_s[0]), 0)]
    step = np.asarray(step, dtype=float)
    valid = np.isfinite(step)
    if not valid.any():
        return [(float(t_s[0]), 0)]
    step = np.where(valid, step, -1).astype(int)
    changes = np.flatnonzero(np.concatenate([[True], step[1:] != step[:-1]]))
    return [(float(t_s[i]), int(step[i])) for i in changes if step[i] >= 0]


def _short(name: str, most: int = 24) -> str:
    """A step name for a label: cut with an ellipsis, so a cut one does not read as the whole."""
    return name if len(name) <= most else name[:most - 1] + "\u2026"


def _last_index(t_s, boundaries, i: int) -> int:
    if i + 1 < len(boundaries):
        return max(0, int(np.searchsorted(t_s, boundaries[i + 1][0])) - 1)
    return len(t_s) - 1


def _rate(t_s: np.ndarray, angle_deg: np.ndarray) -> np.ndarray:
    if len(t_s) < 2:
        return np.zeros(len(t_s))
    return np.gradient(angle_deg, t_s)

