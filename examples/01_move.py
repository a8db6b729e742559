"""Move the head to a joint pose and read where it arrived.

Runs on the embedded simulated bus (the packaged configuration's port is `sim`); give a head
configuration as the first argument to move a real head:  python examples/01_move.py my-head.yaml
(every example takes it).
"""
import sys

from pantilt.controller import Head

config = sys.argv[1] if len(sys.argv) > 1 else None    # None: the packaged config (port `sim`)

with Head.open(config) as head:                      # leaving the block applies the exit policy
    result = head.move_to(pan_deg=30, tilt_deg=10, speed_dps=45)
    reading = result.final_reading                      # the servos' read-back once settled
    print(f"arrived after {result.duration_s:.2f} s at pan {reading.pan_deg:.2f} deg, "
          f"tilt {reading.tilt_deg:.2f} deg")
