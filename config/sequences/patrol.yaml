# Camera patrol: look at three places in turn, dwell on each, forever (Ctrl-C stops the head
# safely: it decelerates, then the joints' on_exit policy applies).
#   pantilt run config/sequences/patrol.yaml --sim
#   pantilt run config/sequences/patrol.yaml --dry-run     # plans one pass and says so
name: patrol
loop: forever
speed: 30            # slow, smooth pans suit a camera
accel: 60
jerk: 240            # S-curve ramps: no jolt at the start and end of a pan

poses:
  gate:     {look_at: [6.0, 3.0, 0.0]}     # ground level, 6 m ahead, 3 m left (the head is the origin)
  driveway: {look_at: [8.0, -2.0, -1.0]}   # 1 m below the head
  porch:    {pan: -75, tilt: -10}

steps:
  - move: gate
    name: gate
  - wait: 4
  - move: driveway
    name: driveway
  - wait: 4
  - move: porch
    name: porch
    duration: 4.0      # take exactly 4 s whatever the distance
  - wait: 6
