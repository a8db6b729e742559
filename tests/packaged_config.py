"""The packaged configuration (pantilt/config/pantilt.yaml) written out with a few of its lines
changed, for the tests that run `pantilt` or an example as a subprocess and so need a file."""
from __future__ import annotations

from importlib import resources
from pathlib import Path

# The slack a loaded machine needs: the embedded emulator shares two busy cores, and ticks without
# a reply or an expired Bus Watchdog are not what those tests are about (they have their own tests).
SLACK = {"max_consecutive_failures: 5": "max_consecutive_failures: 100",
         "watchdog_ms: 100": "watchdog_ms: 0"}


def write_packaged_config(path: Path, changes: dict[str, str]) -> str:
    """The packaged configuration with each line `old` of `changes` replaced by its `new`, written
    to `path`; returns the path as a string. An `old` missing from the file fails the test (the
    packaged file changed: the test would no longer change what it means to)."""
    text = resources.files("pantilt.config").joinpath("pantilt.yaml").read_text()
    for old, new in changes.items():
        assert old in text, f"the packaged pantilt.yaml no longer has {old!r}"
        text = text.replace(old, new)
    path.write_text(text)
    return str(path)
