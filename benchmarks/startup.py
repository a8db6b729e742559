"""Start-up time of the `pantilt` program: wall time of whole processes, side by side with
`python -c "import numpy"` (issue 23: `move-to --dry-run` at most 1.5x that). The commands run
interleaved (one of each per round, after a warm-up round) so a drift in the machine's speed hits
them all alike; prints each command's median, min and max and the ratio of its median to numpy's.
Prints figures; asserts nothing. The machine's load average is printed too: quote the ratios.
Run: .venv/bin/python benchmarks/startup.py [--runs N]
"""
from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent
PANTILT = str(BIN / "pantilt")
SEQUENCE = str(ROOT / "config" / "sequences" / "demo.yaml")

# label -> argv; the first is the reference the others are compared with
COMMANDS: dict[str, list[str]] = {
    'python -c "import numpy"': [sys.executable, "-c", "import numpy"],
    "pantilt move-to --dry-run": [PANTILT, "move-to", "--dry-run", "--pan", "10", "--tilt", "5"],
    "pantilt --help": [PANTILT, "--help"],
    "pantilt run --dry-run demo.yaml": [PANTILT, "run", "--dry-run", SEQUENCE],
}


def _children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def timed_run(argv: list[str], env: dict[str, str]) -> tuple[float, float]:
    """One run's wall and CPU (user + sys) seconds; a command that fails is an error (the time of
    an error message is no figure)."""
    cpu_before_s = _children_cpu_s()
    begin = time.perf_counter()
    done = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env, check=False)
    wall_s = time.perf_counter() - begin
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} exited {done.returncode}: {done.stderr.decode(errors='replace')}")
    return wall_s, _children_cpu_s() - cpu_before_s


def measure(runs: int, env: dict[str, str]) -> dict[str, tuple[list[float], list[float]]]:
    """label -> (wall times, CPU times), one run of each command per round, in turn."""
    times_s: dict[str, tuple[list[float], list[float]]] = {label: ([], []) for label in COMMANDS}
    for round_index in range(runs + 1):        # round 0 warms the caches and is not counted
        for label, argv in COMMANDS.items():
            wall_s, cpu_s = timed_run(argv, env)
            if round_index:
                times_s[label][0].append(wall_s)
                times_s[label][1].append(cpu_s)
    return times_s


def child_environment() -> dict[str, str]:
    """The commands' environment, with Python's bytecode cache allowed as an installed pantilt runs:
    numpy's cache is in site-packages, and with PYTHONDONTWRITEBYTECODE=1 and no cache an editable
    pantilt would be compiled from source on every run, which no user sees."""
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=15, help="counted runs of each command (default 15)")
    args = parser.parse_args()
    runs = max(1, args.runs)
    env = child_environment()
    load_before = os.getloadavg()
    times_s = measure(runs, env)
    load_after = os.getloadavg()
    print(f"start-up, {runs} interleaved runs each (bytecode cache on); load average "
          f"{load_before[0]:.2f} before, {load_after[0]:.2f} after (1 min)")
    print(f"{'command':<34} {'wall median':>11} {'min':>6} {'max':>6} {'x numpy':>8} {'cpu median':>11} {'x numpy':>8}")
    reference_wall_s, reference_cpu_s = (statistics.median(samples) for samples in next(iter(times_s.values())))
    for label, (wall_s, cpu_s) in times_s.items():
        wall_median_s, cpu_median_s = statistics.median(wall_s), statistics.median(cpu_s)
        print(f"{label:<34} {wall_median_s:9.3f} s {min(wall_s):6.3f} {max(wall_s):6.3f} "
              f"{wall_median_s / reference_wall_s:8.2f} {cpu_median_s:9.3f} s {cpu_median_s / reference_cpu_s:8.2f}")


if __name__ == "__main__":
    main()
