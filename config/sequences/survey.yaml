# Survey sweep: a raster of five rows over a 120 deg wide field, for stitching panoramas or mapping.
# `path: joint` (set once, below) turns the joints straight to each target instead of following
# the great circle, so every row is pan alone at a constant tilt (-10, 0, 10, 20 and 30 deg) and
# every step up is tilt alone: the rows are circles of constant elevation, the layout of a
# spherical panorama, and the field is the band pan -60..60 deg, tilt -10..30 deg.
# Relative moves (`by`) keep the pattern independent of where it starts.
# On a joint-space move `speed` is the faster joint's: pan sweeps each row at 20 deg/s, so the
# boresight crosses the scene at 20 cos(tilt) deg/s (20 on the horizon, 17.3 on the top row).
#   pantilt run config/sequences/survey.yaml --dry-run --plot survey.png
name: survey sweep
path: joint           # rows at constant tilt (the default, great-circle, would bow towards the zenith)
speed: 20             # slow rows: pan at a constant 20 deg/s while the camera records
accel: 80
rate: 50              # 50 Hz is plenty at this speed

poses:
  corner: {pan: 60, tilt: -10}   # where the raster starts: left edge, lowest row

steps:
  - move: corner
    name: to the first row
  - repeat: 2
    steps:
      - move: {by: {pan: -120}}
        name: row left to right
      - move: {by: {tilt: 10}}
        name: step up
        speed: 10
      - move: {by: {pan: 120}}
        name: row right to left
      - move: {by: {tilt: 10}}
        name: step up
        speed: 10
  - move: {by: {pan: -120}}
    name: last row
  - move: {pan: 0, tilt: 0}
    name: home
    speed: 45
