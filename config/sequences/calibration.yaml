# Calibration routine: visit each joint's working extremes slowly, pausing so that the zero
# offsets and directions in the head config can be checked against marks (or a level and a
# compass). Stops well inside the default limits (pan +-180, tilt +-90).
#   pantilt run config/sequences/calibration.yaml --config my-head.yaml --trace cal.csv
name: calibration
speed: 15
accel: 30

poses:
  zero:       {pan: 0, tilt: 0}
  pan_plus:   {pan: 90, tilt: 0}
  pan_minus:  {pan: -90, tilt: 0}
  tilt_up:    {pan: 0, tilt: 60}
  tilt_down:  {pan: 0, tilt: -30}

steps:
  - move: zero
    name: zero (check the boresight is level and straight ahead)
  - wait: 3
  - move: pan_plus
    name: pan +90 (the camera should face left)
  - wait: 2
  - move: pan_minus
    name: pan -90 (the camera should face right)
    speed: 30
  - wait: 2
  - move: zero
    name: back to zero
  - move: tilt_up
    name: tilt +60 (the camera should look up)
  - wait: 2
  - move: tilt_down
    name: tilt -30 (the camera should look down)
  - wait: 2
  - move: zero
    name: zero again (repeatability)
  - wait: 3
