"""Benchmark: validate and plan a 1,000-step sequence (target < 1 s). Prints medians of runs.

The sequences mix every step form: named and inline pan/tilt targets, quaternions, look-at points,
relative moves and waits, at 100 Hz with trapezoidal ramps. Three cases: all 1,000 moves different
(poses up to tilt 60, where some paths pass near the zenith and the planner re-times them; and
poses within tilt 30), and a patrol-like 10-step pattern repeated 100 times (moves that recur from
the same start are planned once).
Run: .venv/bin/python benchmarks/sequence.py [--steps N] [--runs R]
"""
from __future__ import annotations

import argparse
import math
import random
import statistics
import time

from pantilt.controller.sequence.reader import load_sequence_text
from pantilt.controller.sequence.timeline import plan_sequence
from pantilt.controller.settings.model import DEFAULT_HEAD


def _parts(n_steps: int, seed: int, tilt_max_deg: float) -> tuple[list[str], list[list[str]]]:
    """Pose lines and step blocks (each a list of lines, unindented)."""
    rng = random.Random(seed)
    t = tilt_max_deg
    poses = [f"p{i}: {{pan: {rng.uniform(-150, 150):.2f}, tilt: {rng.uniform(-t, t):.2f}}}" for i in range(10)]
    steps = []
    for i in range(n_steps):
        kind = i % 6
        if kind == 0:
            steps.append([f"- move: p{rng.randrange(10)}"])
        elif kind == 1:
            steps.append([f"- move: {{pan: {rng.uniform(-150, 150):.2f}, tilt: {rng.uniform(-t, t):.2f}}}",
                          f"  name: inline {i}"])
        elif kind == 2:
            steps.append([f"- move: {{by: {{pan: {rng.uniform(-20, 20):.2f}, tilt: {rng.uniform(-10, 10):.2f}}}}}"])
        elif kind == 3:
            half = math.radians(rng.uniform(-t, t)) / 2
            steps.append([f"- move: {{quat: [{math.cos(half):.6f}, 0, {math.sin(half):.6f}, 0]}}", "  speed: 90"])
        elif kind == 4:
            steps.append([f"- move: {{look_at: [{rng.uniform(0.5, 3):.2f}, {rng.uniform(-2, 2):.2f}, "
                          f"{rng.uniform(-1, 1):.2f}]}}", "  duration: 1.5"])
        else:
            steps.append(["- wait: 0.2"])
    return poses, steps


def _document(poses: list[str], steps: list[list[str]], indent: int = 2) -> list[str]:
    lines = ["speed: 60", "accel: 240", "poses:"] + ["  " + p for p in poses] + ["steps:"]
    return lines + [" " * indent + line for block in steps for line in block]


def make_sequence(n_steps: int, seed: int = 1, tilt_max_deg: float = 60.0) -> str:
    """`n_steps` different steps; poses up to +-`tilt_max_deg`."""
    poses, steps = _parts(n_steps, seed, tilt_max_deg)
    return "\n".join(_document(poses, steps)) + "\n"


def make_repeated(n_steps: int, seed: int = 2) -> str:
    """A 10-step pattern that starts and ends at pose p0, repeated to `n_steps` steps."""
    poses, steps = _parts(9, seed, 60.0)
    pattern = [["- move: p0"]] + steps
    lines = _document(poses, [[f"- repeat: {max(1, n_steps // 10)}", "  steps:"]])
    lines += ["      " + line for block in pattern for line in block]
    return "\n".join(lines) + "\n"


def bench(text: str, runs: int):
    load_times, plan_times, totals = [], [], []
    for _ in range(runs):
        t0 = time.perf_counter()
        seq = load_sequence_text(text, "bench.yaml")
        t1 = time.perf_counter()
        timeline = plan_sequence(seq, DEFAULT_HEAD)
        t2 = time.perf_counter()
        load_times.append(t1 - t0)
        plan_times.append(t2 - t1)
        totals.append(t2 - t0)
    return timeline, load_times, plan_times, totals


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    cases = (("all moves different, poses up to tilt 60", make_sequence(args.steps, tilt_max_deg=60.0)),
             ("all moves different, poses within tilt 30", make_sequence(args.steps, tilt_max_deg=30.0)),
             ("a 10-step pattern repeated (patrol-like)", make_repeated(args.steps)))
    for label, text in cases:
        timeline, load_times, plan_times, totals = bench(text, args.runs)
        plan = timeline.plan
        slowed_steps = len(set(plan.step[plan.slowed].tolist()))
        median = statistics.median(totals)
        print(f"sequence, {label}: {len(timeline.steps)} steps ({timeline.n_moves} moves, {slowed_steps} "
              f"re-timed near the zenith), {timeline.duration_s:.0f} s of motion, {plan.n_samples} samples")
        print(f"  validate {statistics.median(load_times):.3f} s + plan {statistics.median(plan_times):.3f} s "
              f"= {median:.3f} s median of {args.runs} (min {min(totals):.3f}, max {max(totals):.3f}); "
              f"target < 1 s: {'ok' if median < 1.0 else 'MISSED'}")


if __name__ == "__main__":
    main()
