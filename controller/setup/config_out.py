"""The configuration `pantilt setup` writes: commented YAML, checked by the configuration reader
before it takes the file's place (atomically: a temporary file in the same directory, then a
rename, so the file is the old one or the new one, never half of either). An existing file is
replaced only when asked (`force`), after a copy of it is kept at `FILE.bak` (`.bak2`, ... when
that is taken).
"""
from __future__ import annotations

import datetime
import os
import shutil
import tempfile

from ..errors import ConfigError, OutputError, UsageError
from ..settings.head_file import load_config
from ..settings.model import HeadConfig
from .measure import JointSetup

MAX_BACKUPS = 100


def render(port: str, baud_rate: int, joints: tuple[JointSetup, ...], models: tuple[str, ...],
           today: datetime.date, protocol: int = 2) -> str:
    """The configuration's text (module docstring)."""
    lines = [
        f"# pantilt head configuration, written by `pantilt setup` on {today.isoformat()}.",
        "#",
        "# Keys left out take the values of the packaged config/pantilt.yaml (motion defaults, speeds,",
        "# exit policy): docs/configuration.md describes every key. `pantilt calibrate --config FILE",
        "# --zero --limits` measures the zero and the range again.",
        "",
        "bus:",
        "  # Where the servos are (overridden by --port PATH or --sim).",
        f"  port: {_yaml_text(port)}",
        "  # Bit rate of the bus: the servos' Baud Rate register was set to it (and read back).",
        f"  baud_rate: {baud_rate}",
        "  # Dynamixel protocol the servos speak (2: X-series; 1: AX, MX on 1.0 firmware).",
        f"  protocol: {protocol}.0",
        "",
        "joints:",
    ]
    for joint, model in zip(joints, models):
        turn = "left" if joint.name == "pan" else "up"
        lines += [
            f"  {joint.name}:",
            "    # Dynamixel ID (set by the setup, read back) and the model the servo reported.",
            f"    servo_id: {joint.servo.servo_id}",
            f"    model: {model}",
            "    # Raw position (ticks) where the head pointed straight ahead and level.",
            f"    zero_offset_ticks: {joint.zero_offset_ticks}",
            f"    # +1: turning the head {turn} increases the ticks; -1: it decreases them (as measured).",
            f"    direction: {joint.direction}",
            "    # The ends turned to by hand, a safety margin inside, deg.",
            f"    min_deg: {joint.min_deg:.1f}",
            f"    max_deg: {joint.max_deg:.1f}",
        ]
    return "\n".join(lines) + "\n"


def _yaml_text(text: str) -> str:
    """`text` as a YAML scalar: double-quoted (JSON's escapes are YAML's)."""
    import json

    return json.dumps(text)


def check_writable(path: str, force: bool) -> None:
    """UsageError before anything is asked or written: an existing file without --force, or a
    directory that is not there."""
    if os.path.isdir(path):
        raise UsageError(f"--out {path}: is a directory")
    if os.path.lexists(path) and not force:
        raise UsageError(f"--out {path}: exists; add --force to replace it (a copy is kept at {path}.bak)")
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        raise UsageError(f"--out {path}: no directory {parent}")


def write_config(path: str, text: str, force: bool) -> tuple[HeadConfig, str | None]:
    """Write `text` at `path` (module docstring): the configuration read back, and the backup's
    path (None when there was no file)."""
    check_writable(path, force)
    directory = os.path.dirname(os.path.abspath(path))
    fd, temporary = tempfile.mkstemp(prefix=".pantilt-setup-", suffix=".yaml", dir=directory)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        try:
            load_config(temporary)         # checked before it replaces anything
        except ConfigError as err:
            raise ConfigError(f"{err.reason} (not written)", path, err.line) from None
        backup = _keep_backup(path) if os.path.lexists(path) else None
        os.replace(temporary, path)
    except OSError as err:
        raise OutputError(f"cannot write {path}: {err.strerror or err}") from err
    finally:
        if os.path.lexists(temporary):
            os.unlink(temporary)
    return load_config(path), backup


def _keep_backup(path: str) -> str:
    for n in range(1, MAX_BACKUPS + 1):
        backup = f"{path}.bak" if n == 1 else f"{path}.bak{n}"
        if not os.path.lexists(backup):
            shutil.copy2(path, backup)
            return backup
    raise OutputError(f"cannot keep a backup of {path}: {path}.bak .. .bak{MAX_BACKUPS} all exist; remove old ones")
