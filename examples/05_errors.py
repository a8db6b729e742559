"""Errors are exceptions of one tree (pantilt.controller.PantiltError): catch what you can handle.

UsageError (and its ConfigError, SequenceError, TargetError): a mistake in what was asked; nothing
moved. BusError (PortError, ServoError, ...): the bus or a servo failed; the head was stopped
safely. MotionInterrupted: a stop (`head.stop()`, or Ctrl-C on a head opened with
`handle_signals=True`) stopped the move. `err.exit_code` is the code the `pantilt` command would
exit with.
"""
import sys

from pantilt.controller import BusError, Head, PantiltError, TargetError, UsageError

config = sys.argv[1] if len(sys.argv) > 1 else None

with Head.open(config) as head:
    try:
        head.move_to(pan_deg=500, tilt_deg=0)           # beyond the pan limit: refused, nothing moves
    except TargetError as err:
        print(f"refused ({type(err).__name__}, exit code {err.exit_code}): {err}")
    try:
        head.move_to(pan_deg=10, tilt_deg=0, speed_dps=-5)
    except UsageError as err:
        print(f"refused ({type(err).__name__}): {err}")
    head.move_to(pan_deg=10, tilt_deg=0)                # the head is still usable after a refusal
    print(f"then moved to pan {head.status().joints['pan'].angle_deg:.2f} deg")

try:
    with Head.open(config, port="/dev/ttyNOSUCHPORT") as head:   # the bus opens at the first use
        head.status()
except BusError as err:
    print(f"bus error ({type(err).__name__}): {err}")
except PantiltError as err:                             # anything else pantilt raises
    print(f"other pantilt error: {err}")
