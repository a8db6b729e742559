"""`pantilt follow` takes pixel targets on stdin (the head's `camera:` from --config), warns about
the bad ones with their line numbers and goes on."""
from __future__ import annotations

import pytest
from test_follow_cli import run_follow

from pantilt.controller.runtime.trace import read_trace

pytestmark = pytest.mark.slow

CONFIG = "camera:\n  width_px: 640\n  height_px: 480\n  hfov_deg: 60\n  lost_timeout_s: 5\n"


def test_pixel_lines_steer_the_head_and_bad_ones_are_warned_and_skipped(tmp_path):
    config = tmp_path / "head.yaml"
    config.write_text(CONFIG)
    trace = tmp_path / "follow.csv"
    lines = "\n".join([
        '{"pixel": [700, 10]}',                    # outside the picture
        '{"pixel": [1, 2], "pan": 3}',             # a pixel with a joint target
        '{"lost": 1}',
        '{"pixel": [20, 20], "age_s": 20}',        # older than any pose
        '{"pixel": [480, 240], "age_s": 0}',       # 160 px right of the centre: pan -16.1 deg
    ]) + "\n"
    done = run_follow(lines, "--config", str(config), "--trace", str(trace))
    err = done.stderr.decode()
    assert done.returncode == 0, err
    warnings = [line for line in err.splitlines() if "warning" in line]
    assert [w.split("stdin:")[1].split(":")[0] for w in warnings] == ["1", "2", "3", "4"], warnings
    assert "pixel[0] 700: outside the picture's 0..640 px" in warnings[0]
    assert "unknown key 'pan'" in warnings[1] and "lost: expected true" in warnings[2]
    assert "age_s 20: must be 0 to 10" in warnings[3]
    assert "Traceback" not in err
    columns, _ = read_trace(str(trace))
    # atan(160 / fx), fx = 320 / tan(30 deg): 16.10 deg to the right, at the read-back
    assert columns["pan_meas"][-1] == pytest.approx(-16.102, abs=0.15)
    assert columns["tilt_meas"][-1] == pytest.approx(0.0, abs=0.15)
