"""Point the boresight at a point in space, then read each servo's status.

Base frame: x forward, y left, z up, metres, origin at the head.
"""
import sys

from pantilt.controller import Head

config = sys.argv[1] if len(sys.argv) > 1 else None    # a head config YAML; None: the packaged one

with Head.open(config) as head:
    head.look_at(2.0, 2.0, 0.0, speed_dps=90)            # 45 deg to the left, level: pan 45, tilt 0
    status = head.status()                              # reads only; changes nothing
    for name, servo in status.joints.items():
        print(f"{name}: servo {servo.servo_id} ({servo.model}) at {servo.angle_deg:.2f} deg, "
              f"torque {'on' if servo.torque_on else 'off'}, {servo.temperature_c:.0f} C")
    print("status ok" if status.ok else f"problems: {'; '.join(status.problems)}")
