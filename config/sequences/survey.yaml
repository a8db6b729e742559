# Survey sweep: a raster over a 120 x 40 deg field, pan rows stepped up in tilt, for stitching
# panoramas or mapping. Relative moves (`by`) keep the pattern independent of where it starts.
#   pantilt run config/sequences/survey.yaml --dry-run --plot survey.png
name: survey sweep
speed: 20             # slow rows: constant angular speed while the camera records
accel: 80
rate: 50              # 50 Hz is plenty at this speed

poses:
  corner: {pan: 60, tilt: -10}   # top-left is where the raster starts: left edge, lowest row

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
