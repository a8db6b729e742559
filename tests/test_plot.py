"""Plots: a real PNG of sensible size from a plan or a bus trace; a clear error without matplotlib."""
import struct
import sys
import textwrap

import numpy as np
import pytest

from pantilt.controller.cli.plot import plot_trace, require_matplotlib
from pantilt.controller.errors import UsageError
from pantilt.controller.sequence.reader import load_sequence_text
from pantilt.controller.sequence.timeline import boresight_speed_dps, plan_columns, plan_sequence
from pantilt.controller.settings.model import DEFAULT_HEAD

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == PNG_SIGNATURE and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def planned_columns():
    seq = load_sequence_text(textwrap.dedent("""\
    speed: 60
    steps:
      - move: {pan: 40, tilt: 10}
      - wait: 0.3
      - move: {look_at: [1, -1, 1]}
      - move: {by: {pan: -20}}
    """), "p.yaml")
    timeline = plan_sequence(seq, DEFAULT_HEAD)
    return plan_columns(timeline.plan), timeline.step_names


@pytest.mark.slow      # over a second of CPU: `make test` runs it, `make test-fast` does not
def test_plan_plot_is_a_png_of_sensible_size(tmp_path):
    columns, names = planned_columns()
    path = tmp_path / "plan.png"
    fig = plot_trace(columns, str(path), step_names=names, title="test")
    ax_angles = fig.axes[0]
    assert len(ax_angles.collections[0].get_segments()) == len(names) - 1   # step boundaries marked
    data = path.read_bytes()
    width, height = png_size(data)
    assert (width, height) == (1300, 800)
    assert 30_000 < len(data) < 2_000_000


@pytest.mark.slow      # over a second of CPU: `make test` runs it, `make test-fast` does not
def test_plot_is_a_png_under_exactly_the_name_given(tmp_path):
    # matplotlib would pick the format from the suffix (or append .png to a bare name)
    columns, names = planned_columns()
    for name in ("plan.out", "plan"):
        plot_trace(columns, str(tmp_path / name), step_names=names)
        assert png_size((tmp_path / name).read_bytes()) == (1300, 800)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan", "plan.out"]


@pytest.mark.slow      # over a second of CPU: `make test` runs it, `make test-fast` does not
def test_trace_plot_with_read_back_columns(tmp_path):
    columns, names = planned_columns()
    rng = np.random.default_rng(1)
    columns = dict(columns)
    columns["pan_meas"] = columns["pan_cmd"] + rng.normal(0, 0.05, len(columns["t"]))
    columns["tilt_meas"] = columns["tilt_cmd"] + rng.normal(0, 0.05, len(columns["t"]))
    columns["stale"] = np.zeros(len(columns["t"]))
    path = tmp_path / "measured.png"
    fig = plot_trace(columns, str(path), step_names=names)
    assert png_size(path.read_bytes()) == (1300, 800)
    ax_angles, _, ax_sky = fig.axes
    labels = [line.get_label() for line in ax_angles.get_lines()]
    assert labels == ["pan commanded", "tilt commanded", "pan read back", "tilt read back"]
    assert "read back" in [line.get_label() for line in ax_sky.get_lines()]
    np.testing.assert_allclose(ax_angles.get_lines()[2].get_ydata(), columns["pan_meas"])


@pytest.mark.slow   # about a second or more of emulator time or examples
def test_many_steps_and_missing_step_column_still_plot(tmp_path):
    t = np.arange(0, 20, 0.01)
    columns = {"t": t, "pan_cmd": 30 * np.sin(t), "tilt_cmd": 10 * np.cos(t), "step": (t // 0.1)}
    fig = plot_trace(columns, str(tmp_path / "many.png"))
    assert len(fig.axes[0].collections[0].get_segments()) == 199   # a boundary per step change
    del columns["step"]
    plot_trace(columns, str(tmp_path / "nostep.png"))
    assert png_size((tmp_path / "nostep.png").read_bytes()) == (1300, 800)


def test_empty_trace_and_unwritable_path_are_usage_errors(tmp_path):
    with pytest.raises(UsageError, match="no samples"):
        plot_trace({"t": np.array([]), "pan_cmd": np.array([]), "tilt_cmd": np.array([])},
                   str(tmp_path / "e.png"))
    columns, _ = planned_columns()
    with pytest.raises(UsageError, match="cannot write the plot"):
        plot_trace(columns, str(tmp_path / "missing-dir" / "x.png"))


def test_missing_matplotlib_says_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(UsageError, match=r"pip install 'pantilt\[plot\]'"):
        require_matplotlib()


def test_boresight_speed_against_closed_form():
    # along the horizon at 30 deg/s, then up a meridian at 20 deg/s: speeds are exactly those
    t = np.arange(0, 2.01, 0.01)
    pan = np.where(t <= 1, 30 * t, 30.0)
    tilt = np.where(t <= 1, 0.0, 20 * (t - 1))
    speed = boresight_speed_dps(t, pan, tilt)
    assert speed[1:100] == pytest.approx(30.0, rel=1e-6)
    assert speed[102:] == pytest.approx(20.0, rel=1e-6)
    # at tilt 60 a pan rate of 40 deg/s moves the boresight at 40 cos 60 = 20 deg/s (small steps)
    pan = 40 * t
    speed = boresight_speed_dps(t, pan, np.full_like(t, 60.0))
    assert speed[1:] == pytest.approx(20.0, rel=1e-3)
