"""What a dry run loads: planning needs no driver, no SDK, no serial port, no plotting, no network
(issue 23 item 7: `move-to --dry-run` started 3x slower than `import numpy` because it imported the
driver). Each command runs through `main(argv)` in a fresh interpreter, which then reports the
modules it loaded; a behaviour check, not a timing one (benchmarks/startup.py measures the time)."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow   # each test starts a Python process: `make test` runs them, `make test-fast` does not

ROOT = Path(__file__).resolve().parent.parent
DEMO = str(ROOT / "config" / "sequences" / "demo.yaml")

# What only a bus, a plot, a live session or a network service needs (top-level names: a
# submodule counts as its package).
BUS = {"dynamixel_sdk", "dynamixel_easy_sdk", "serial", "pantilt.drivers.head_bus", "pantilt.drivers.buses",
       "pantilt.sim", "pantilt.controller.runtime.session", "pantilt.controller.runtime.control_loop"}
ELSEWHERE = {"matplotlib", "scipy", "ruckig", "zenoh", "starlette", "uvicorn", "websockets",
             "pantilt.controller.live.generator", "pantilt.controller.web", "pantilt.controller.rotator",
             "pantilt.controller.network.server", "pantilt.controller.network.remote", "pantilt.controller.service"}
SEQUENCES = {"pantilt.controller.sequence.reader", "pantilt.controller.sequence.timeline"}

PROBE = """
import contextlib, io, json, sys
from pantilt.controller.cli.app import main
out = io.StringIO()
with contextlib.redirect_stdout(out):
    code = main(sys.argv[1:])
loaded = sorted(sys.modules)
import pantilt.drivers.head_bus   # the names watched are the real ones: opening a bus loads them
print(json.dumps({"code": code, "stdout": out.getvalue(), "loaded": loaded,
                  "bus_loads": sorted(m for m in sys.modules if m.split(".")[0] in ("dynamixel_sdk", "serial"))}))
"""


def loaded_by(*argv: str) -> dict:
    done = subprocess.run([sys.executable, "-c", PROBE, *argv], capture_output=True, text=True, timeout=120,
                          cwd=ROOT, check=False)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def among(loaded: list[str], watched: set[str]) -> list[str]:
    """The modules in `loaded` that are one of `watched` or inside one of them."""
    return sorted(m for m in loaded if any(m == w or m.startswith(w + ".") for w in watched))


@pytest.mark.parametrize("argv", [
    ("move-to", "--dry-run", "--pan", "10", "--tilt", "5"),
    ("move-to", "--dry-run", "--pan", "40", "--tilt", "20", "--through", "20,30"),
    ("move-to", "--dry-run", "--quat", "1", "0", "0", "0"),
], ids=["pan-tilt", "through", "quat"])
def test_a_move_dry_run_loads_no_bus_no_sequence_reader_no_extras(argv):
    report = loaded_by(*argv)
    assert report["code"] == 0 and report["stdout"].startswith("Move from"), report["stdout"]
    assert among(report["loaded"], BUS | ELSEWHERE | SEQUENCES) == []
    assert "dynamixel_sdk" in report["bus_loads"] and "serial" in report["bus_loads"]   # watched for real


def test_a_sequence_dry_run_loads_no_bus_and_no_extras():
    report = loaded_by("run", "--dry-run", DEMO)
    assert report["code"] == 0 and "home" in report["stdout"], report["stdout"]
    assert among(report["loaded"], BUS | ELSEWHERE) == []
    assert among(report["loaded"], SEQUENCES) == sorted(SEQUENCES)   # it did read the sequence


def test_help_loads_neither_numpy_nor_any_command():
    # --help exits through argparse's SystemExit: this probe prints what was loaded after it
    probe = ("import sys\nfrom pantilt.controller.cli.app import main\n"
             "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
             "print('\\n'.join(sorted(sys.modules)), file=sys.stderr)\n")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120,
                          cwd=ROOT, check=False)
    assert done.returncode == 0 and "move-to" in done.stdout, done.stderr
    loaded = done.stderr.split()
    assert "pantilt.controller.cli.app" in loaded
    assert among(loaded, {"numpy", "yaml", "pantilt.controller.cli.commands"} | BUS | ELSEWHERE) == []
