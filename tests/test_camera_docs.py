"""docs/camera.md's first example, run as a user copies it: a head.yaml with a camera: section in
the working directory, the snippet as written, and the head then turned to the pixel it was given."""
from __future__ import annotations

import json
import math
import re
import subprocess
import sys
import textwrap
from pathlib import Path

from packaged_config import SLACK, write_packaged_config

PAGE = Path(__file__).resolve().parent.parent / "docs" / "camera.md"
CAMERA_SECTION = "\ncamera:\n  width_px: 640\n  height_px: 480\n  hfov_deg: 60\n"


def _first_python_block(text: str) -> str:
    return re.search(r"```python\n(.*?)```", text, re.S).group(1)


def test_the_pages_first_python_example_runs_as_written_and_centres_the_pixel(tmp_path):
    head = Path(write_packaged_config(tmp_path / "head.yaml", SLACK))
    head.write_text(head.read_text() + CAMERA_SECTION)
    snippet = _first_python_block(PAGE.read_text(encoding="utf-8"))
    # after the snippet's lines, inside its session: once the head has turned and come to rest
    # (unchanged over half a second; a generous deadline), say where it is
    probe = textwrap.indent(textwrap.dedent("""
        import json
        deadline_s = time.monotonic() + 60
        while time.monotonic() < deadline_s:
            time.sleep(0.1)
            pose, before = live.pose_at(live.now_s()), live.pose_at(live.now_s() - 0.5)
            if before and abs(pose[0]) > 1 and max(abs(a - b) for a, b in zip(pose, before)) < 0.01:
                break
        print(json.dumps(pose))
        """), "    ")
    script = tmp_path / "example.py"
    script.write_text(snippet + probe)
    result = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr
    pan_deg, tilt_deg = json.loads(result.stdout.strip().splitlines()[-1])
    # the pinhole in closed form, seen from pan 0, tilt 0 (where the head was for both pictures):
    # fx = 320 / tan(30 deg); the ray (fx, -(u - cx), -(v - cy)) in the base frame (x forward, y left,
    # z up); the last pixel, (414.0, 231.5), is the one held when lost
    fx_px = 320 / math.tan(math.radians(30))
    x, y, z = fx_px, -(414.0 - 320), -(231.5 - 240)
    assert abs(pan_deg - math.degrees(math.atan2(y, x))) < 0.3, result.stdout
    assert abs(tilt_deg - math.degrees(math.atan2(z, math.hypot(x, y)))) < 0.3, result.stdout
