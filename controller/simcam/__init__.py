"""The simulated camera: what a camera on the emulated head would see, served as an MJPEG stream
over HTTP with its ground truth (`pantilt sim --camera HOST:PORT`; docs/camera.md).

- `camera_model.CameraModel`: resolution, intrinsics, distortion, mounting (the `camera:` keys).
- `scene`: the target and its path (`--scene FILE.yaml`).
- `render.Renderer`: a frame from a head pose (numpy and OpenCV, per-pixel rays).
- `frames.FrameClock`: frames at a rate, each served a latency after its capture, with its truth.
- `server.CameraServer`: the HTTP endpoints (`/stream.mjpg`, `/frame.jpg`, `/truth`, `/truth.ndjson`).
- `head_pose.servo_pose_source`: the pose from the emulated servos' present positions.
- `on_bus.camera_on_bus`: all of it on an emulated bus in one call (what `pantilt sim --camera` serves).

Needs OpenCV (`pip install 'pantilt[camera]'`); nothing here is imported by the rest of pantilt
except `pantilt sim --camera`.
"""
