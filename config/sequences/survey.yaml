# Survey sweep: a raster of five great-circle sweeps over a 120 deg wide field, for stitching
# panoramas or mapping. Relative moves (`by`) keep the pattern independent of where it starts.
# A `by:` move is a great-circle move like any other (it is not a pan-only move): each row runs
# along the great circle through its two ends, so a row that starts and ends at tilt t rises
# (or, below the horizon, sinks) away from t towards the middle of the row. The rows end at tilt
# -10, 0, 10, 20 and 30 deg and pass pan 0 at tilt -19.4, 0, 19.4, 36.1 and 49.1 deg: every row
# is a straight line through the camera's centre of projection, which is what a stitcher models;
# the field covered is wider in tilt mid-row than at its edges.
#   pantilt run config/sequences/survey.yaml --dry-run --plot survey.png
name: survey sweep
speed: 20             # slow rows: constant angular speed while the camera records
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
