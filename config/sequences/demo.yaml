# pantilt demo: a short survey of the room (~12 s). `make demo` runs it on the simulated bus:
#   pantilt run config/sequences/demo.yaml --sim --plot demo.png --trace demo.csv
# Try `pantilt run config/sequences/demo.yaml --dry-run` to see the plan without a bus.
name: demo survey
speed: 60          # deg/s of the camera axis
accel: 240         # deg/s^2 ramps at both ends of each move

poses:
  ahead:   {pan: 0, tilt: 0}
  left:    {pan: 70, tilt: 15}
  right:   {pan: -70, tilt: 15}
  high:    {quat: [0.8660, 0.0, -0.5, 0.0]}       # pitched up 60 deg, straight ahead
  door:    {look_at: [2.0, 1.0, 0.5]}             # a point 2 m ahead, 1 m left, 0.5 m up

steps:
  - move: ahead
    name: start ahead            # the approach from wherever the head is (capped speed)
  - move: left
    name: sweep left
  - move: right
    name: sweep right
    speed: 90
  - move: high
    name: look up
  - move: {by: {pan: 60}}
    name: turn along the ceiling
    speed: 40
  - move: door
    name: find the door
  - wait: 0.8
  - repeat: 2
    steps:
      - move: {by: {tilt: -8}}
        name: nod
        speed: 80
      - move: {by: {tilt: 8}}
        name: nod back
        speed: 80
  - move: ahead
    name: home
    duration: 2.0
