"""Plan without a bus: a move and a whole sequence, from a chosen start. Nothing moves, no port
is opened (`plan_move` and `load_config` need no driver at all)."""
import os
import sys

from pantilt.controller import Head, JointTarget, load_config, plan_move

here = os.path.dirname(os.path.abspath(__file__))
config = load_config(sys.argv[1] if len(sys.argv) > 1 else os.path.join(here, "..", "config", "pantilt.yaml"))

# The planner itself: from pan 0, tilt 0 to pan 90, tilt 45.
plan = plan_move(config, 0.0, 0.0, JointTarget(90.0, 45.0), speed_dps=60.0, accel_dps2=240.0, rate_hz=100.0)
print(f"move: {plan.duration_s:.2f} s, {plan.n_samples} samples, boresight path {plan.path_angle_deg:.1f} deg, "
      f"peak pan speed {plan.peak_pan_speed_dps:.1f} deg/s")

# The same through a Head (motion defaults from the configuration); still no bus.
with Head.open(config) as head:
    again = head.plan_move(90, 45, speed_dps=60, accel_dps2=240, rate_hz=100)
    timeline = head.plan_sequence(os.path.join(here, "..", "config", "sequences", "patrol.yaml"),
                                  from_pan_deg=0, from_tilt_deg=0)
print(f"same plan through Head: {again.duration_s == plan.duration_s}")
print(f"patrol: {len(timeline.steps)} steps, one pass {timeline.duration_s:.2f} s")
