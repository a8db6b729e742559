"""The small things users expect (issue 10): `python -m pantilt.controller`, `status --json` when
the port cannot be opened, `home --speed`, `move-to --duration`, `scan --all-bauds`, `pantilt
sequences` and `pantilt run NAME`, the dry-run table's `--all`, and a wheel that carries the LICENSE,
the example sequences and their format description.

References are independent of the code under test: the trace's own time and angle columns, the
files in config/sequences/ and docs/, the emulator's registers, the wheel's zip listing.

The commands run in this process (`main(argv)`, output captured); `python -m pantilt.controller`
itself and the wheel build are the `contract` tests, in a process of their own.
"""
import glob
import json
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from cli_run import run_in_process as pantilt

from pantilt.controller.runtime.trace import read_trace
from pantilt.controller.settings.model import DEFAULT_HEAD
from pantilt.sim.bus import SimBus

pytestmark = pytest.mark.slow   # emulated moves and bus commands of a second or more (`make test-fast` skips)

ROOT = Path(__file__).resolve().parent.parent
TICKS_PER_DEG = 4096 / 360.0


# ------------------------------------------------------------------ python -m
@pytest.mark.contract
def test_python_dash_m_pantilt_controller_is_the_pantilt_command(tmp_path):
    result = subprocess.run([sys.executable, "-m", "pantilt.controller", "--help"], capture_output=True,
                            text=True, timeout=60, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "move-to" in result.stdout and "sequences" in result.stdout
    bad = subprocess.run([sys.executable, "-m", "pantilt.controller", "fly-away"], capture_output=True,
                         text=True, timeout=60, cwd=tmp_path)
    assert bad.returncode == 2 and "invalid choice" in bad.stderr


# ------------------------------------------------------------------ status --json
def test_status_json_prints_an_error_document_when_the_port_cannot_be_opened(tmp_path):
    missing = str(tmp_path / "ttyUSB9")
    result = pantilt("status", "--json", "--port", missing)
    assert result.returncode == 1, result.stderr
    document = json.loads(result.stdout)            # stdout is one JSON document, nothing else
    assert document["ok"] is False
    assert document["port"] == missing
    assert missing in document["error"] and "no such device" in document["error"]
    assert document["exit_code"] == 1
    assert result.stderr.startswith("pantilt status: error: cannot open port ")   # and the usual line


def test_status_json_on_a_busy_port_says_busy(tmp_path):
    with SimBus() as sim, open(sim.port_path, "rb") as holder:
        import fcntl

        fcntl.flock(holder, fcntl.LOCK_EX | fcntl.LOCK_NB)    # another program holds the port
        result = pantilt("status", "--json", "--port", sim.port_path)
    assert result.returncode == 1
    document = json.loads(result.stdout)
    assert document["ok"] is False and "busy" in document["error"]


# ------------------------------------------------------------------ home --speed
def _peak_boresight_dps(trace_path) -> tuple[float, float]:
    """(peak commanded pan speed, commanded duration) from the trace (tilt stays at 0: pan = boresight)."""
    data, _ = read_trace(str(trace_path))
    rate = DEFAULT_HEAD.motion.control_rate_hz
    return float(np.max(np.abs(np.diff(data["pan_cmd"]))) * rate), float(data["t"][-1])


@pytest.mark.parametrize("speed", [20.0, 60.0])
def test_home_speed_sets_the_speed_of_the_way_home(tmp_path, speed):
    with SimBus() as sim:
        sim.servo(1).move_horn_ticks(round(80 * TICKS_PER_DEG))    # pan turned by hand to +80 deg
        trace = tmp_path / "home.csv"
        result = pantilt("home", "--port", sim.port_path, "--speed", str(speed), "--trace", str(trace))
        assert result.returncode == 0, result.stderr
        assert abs(sim.servo(1).read_register("Present Position") - 2048) <= 0.5 * TICKS_PER_DEG
    peak_dps, duration_s = _peak_boresight_dps(trace)
    assert speed * 0.97 <= peak_dps <= speed * 1.01 + 1e-6
    assert duration_s >= 80.0 / speed                  # a cruise at `speed` takes at least this long


def test_home_speed_is_checked_like_move_to_speed():
    result = pantilt("home", "--sim", "--speed", "0")
    assert result.returncode == 2 and "--speed" in result.stderr and len(result.stderr.splitlines()) == 1


# ------------------------------------------------------------------ move-to --duration
@pytest.mark.parametrize("path", ["great-circle", "joint"])
@pytest.mark.parametrize("duration", [1.5, 4.0])
def test_move_to_duration_takes_that_long_within_the_limits(tmp_path, duration, path):
    trace = tmp_path / "plan.csv"
    result = pantilt("move-to", "--pan", "60", "--tilt", "20", "--duration", str(duration), "--path", path,
                     "--dry-run", "--trace", str(trace))
    assert result.returncode == 0, result.stderr
    assert f"in a fixed {duration:g} s" in result.stdout
    data, _ = read_trace(str(trace))
    rate = DEFAULT_HEAD.motion.control_rate_hz
    assert data["t"][-1] == pytest.approx(duration, abs=1.0 / rate)
    assert (data["pan_cmd"][-1], data["tilt_cmd"][-1]) == pytest.approx((60.0, 20.0))
    for joint, column in ((DEFAULT_HEAD.pan, "pan_cmd"), (DEFAULT_HEAD.tilt, "tilt_cmd")):
        assert np.max(np.abs(np.diff(data[column]))) * rate <= joint.max_velocity_dps + 1e-6


def test_move_to_duration_on_the_bus_arrives_after_that_long(tmp_path, virtual_sim):
    trace = tmp_path / "move.csv"
    result = pantilt("move-to", "--sim", "--pan", "30", "--tilt", "10", "--duration", "2", "--trace", str(trace))
    assert result.returncode == 0, result.stderr
    assert "arrived" in result.stdout
    data, _ = read_trace(str(trace))
    moving = np.flatnonzero(np.abs(np.diff(data["pan_cmd"])) > 0)   # commanded motion, not the settle
    assert (moving[-1] + 1 - moving[0]) / DEFAULT_HEAD.motion.control_rate_hz == pytest.approx(2.0, abs=0.02)


@pytest.mark.parametrize("flags, reason", [
    (("--duration", "0.1"), r"needs at least \d"),                      # faster than the limits allow
    (("--duration", "2", "--speed", "30"), r"--speed or --duration, not both"),
    (("--duration", "0"), r"--duration"),
    (("--duration", "nan"), r"--duration"),
])
def test_move_to_duration_refusals_say_why_and_move_nothing(flags, reason):
    with SimBus() as sim:
        result = pantilt("move-to", "--port", sim.port_path, "--pan", "60", "--tilt", "20", *flags)
        assert result.returncode == 2, result.stderr
        assert re.search(reason, result.stderr), result.stderr
        assert len(result.stderr.splitlines()) == 1
        for servo_id in (1, 2):          # nothing moved (a refusal leaving torque as it was: item 1)
            assert sim.servo(servo_id).read_register("Goal Position") == 2048
            assert sim.servo(servo_id).read_register("Present Position") == 2048


# ------------------------------------------------------------------ scan --all-bauds
# A Protocol 1.0 scan of every ID costs one packet timeout per silent ID at each rate (254 x 7):
# these limit it to IDs 1-5 (`--ids`); the full range is scanned at one rate below.
def test_scan_all_bauds_finds_the_servos_at_their_own_rate_only():
    from pantilt.controller.settings.head_file import BAUD_RATES

    # servos set to 57600 baud (`pantilt sim --match-baud` on that config); the scan starts from 1 Mbps
    with SimBus(baud_rate=57600, match_baud=True) as sim:
        port = sim.port_path
        result = pantilt("scan", "--port", port, "--all-bauds", "--ids", "1-5")
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert "2 servos on " + port + " at 57600 baud" in lines
    for baud in BAUD_RATES:
        if baud != 57600:
            assert f"no servo answers on {port} at {baud} baud" in lines, result.stdout
    assert [line.split()[0] for line in lines if re.match(r"\d+\s+XM430", line)] == ["1", "2"]


def test_scan_all_bauds_on_a_silent_bus_exits_1(tmp_path):
    with SimBus([]) as sim:
        result = pantilt("scan", "--port", sim.port_path, "--all-bauds", "--ids", "1-5")
    assert result.returncode == 1
    assert "at any of" in result.stdout


def test_scan_baud_and_all_bauds_exclude_each_other():
    result = pantilt("scan", "--sim", "--baud", "57600", "--all-bauds")
    assert result.returncode == 2 and "--all-bauds" in result.stderr


# ------------------------------------------------------------------ sequences, run NAME
def _packaged_files() -> dict[str, Path]:
    return {Path(p).stem: Path(p) for p in glob.glob(str(ROOT / "config" / "sequences" / "*.yaml"))}


def test_sequences_lists_every_packaged_example_with_its_description(tmp_path):
    result = pantilt("sequences", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    listed = {line.split()[0]: line for line in result.stdout.splitlines()
              if line and not line.startswith(("run ", "the ")) and line.split()[0] in _packaged_files()}
    assert set(listed) == set(_packaged_files())
    # the first sentence of each file's leading comment, as written there
    assert listed["demo"].split(None, 1)[1] == "pantilt demo: a short survey of the room (~12 s)."
    assert listed["survey"].split(None, 1)[1].startswith("Survey sweep: a raster of five rows")
    doc_line = next(line for line in result.stdout.splitlines() if line.startswith("the sequence format: "))
    doc = Path(doc_line.split(": ", 1)[1])
    assert doc.read_text(encoding="utf-8") == (ROOT / "docs" / "sequences.md").read_text(encoding="utf-8")


def test_a_description_key_is_the_listed_description(tmp_path):
    from pantilt.controller.cli.commands.sequences import description

    seq = tmp_path / "s.yaml"
    seq.write_text("# a comment. More.\nname: s\ndescription: >\n  Looks left,\n  then right.\nsteps:\n  - wait: 1\n")
    assert description(str(seq)) == "Looks left, then right."
    seq.write_text("# A comment line\n# that goes on. More.\n#   pantilt run s.yaml\nname: s\nsteps:\n  - wait: 1\n")
    assert description(str(seq)) == "A comment line that goes on."


def test_run_finds_a_packaged_sequence_by_name_from_anywhere(tmp_path):
    by_path = pantilt("run", str(ROOT / "config" / "sequences" / "survey.yaml"), "--dry-run")
    for name in ("survey", "survey.yaml"):
        by_name = pantilt("run", name, "--dry-run", cwd=tmp_path)
        assert by_name.returncode == 0, by_name.stderr
        assert by_name.stdout == by_path.stdout


def test_a_local_file_wins_over_a_packaged_name(tmp_path):
    (tmp_path / "demo").write_text("name: mine\nsteps:\n  - wait: 0.5\n")
    result = pantilt("run", "demo", "--dry-run", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("mine: 1 steps")


def test_run_of_an_unknown_name_lists_the_packaged_ones(tmp_path):
    result = pantilt("run", "no-such-sequence", "--dry-run", cwd=tmp_path)
    assert result.returncode == 2
    assert len(result.stderr.splitlines()) == 1
    assert "no-such-sequence" in result.stderr and "pantilt sequences" in result.stderr
    for name in _packaged_files():
        assert name in result.stderr


# ------------------------------------------------------------------ dry run --all
def test_dry_run_all_lists_every_step(tmp_path):
    steps = 45
    seq = tmp_path / "many.yaml"
    seq.write_text("name: many\nsteps:\n" + "".join(
        f"  - move: {{pan: {i % 2 * 10}, tilt: 0}}\n    name: step{i + 1}\n" for i in range(steps)))
    short = pantilt("run", str(seq), "--dry-run")
    full = pantilt("run", str(seq), "--dry-run", "--all")
    assert short.returncode == 0 and full.returncode == 0, short.stderr + full.stderr
    rows = lambda text: re.findall(r"^\s+\d+\s+[\d.]+ s .*\bstep(\d+)$", text, re.M)
    assert len(rows(short.stdout)) < steps and re.search(r"more steps \(--all lists them\)", short.stdout)
    assert [int(n) for n in rows(full.stdout)] == list(range(1, steps + 1))
    assert "more steps" not in full.stdout


# ------------------------------------------------------------------ the wheel
@pytest.mark.contract
def test_the_wheel_carries_the_license_the_sequences_and_their_format(tmp_path):
    # built from a copy of the tree: setuptools reuses a source tree's build/ folder, whose files
    # may be from an older layout
    source = tmp_path / "source"
    shutil.copytree(ROOT, source, symlinks=True,
                    ignore=shutil.ignore_patterns(".venv", "build", ".git", "*.egg-info", "__pycache__",
                                                  ".hypothesis", ".pytest_cache"))
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--disable-pip-version-check",
                            "-q", "-w", str(tmp_path), str(source)], capture_output=True, text=True, timeout=600)
    if build.returncode != 0 and re.search(r"(?i)no matching distribution|could not find a version", build.stderr):
        pytest.skip("no package index for the build requirements")
    assert build.returncode == 0, build.stderr
    (wheel,) = tmp_path.glob("pantilt-*.whl")
    with zipfile.ZipFile(wheel) as archive:
        names = archive.namelist()
        licenses = [n for n in names if re.match(r"pantilt-[^/]+\.dist-info/(licenses/)?LICENSE$", n)]
        assert licenses, names
        assert archive.read(licenses[0]).decode() == (ROOT / "LICENSE").read_text()
        assert "MIT License" in (ROOT / "LICENSE").read_text()
        for name in _packaged_files():
            assert f"pantilt/config/sequences/{name}.yaml" in names
        assert (archive.read("pantilt/config/sequences/sequences.md").decode()
                == (ROOT / "docs" / "sequences.md").read_text(encoding="utf-8"))
        assert "pantilt/controller/__main__.py" in names
        assert "pantilt/controller/cli/commands/sequences.py" in names
        for module in ("motion/planner.py", "motion/retime.py", "geometry/boresight.py", "settings/numbers.py",
                       "report/plot.py"):
            assert f"pantilt/controller/{module}" in names
