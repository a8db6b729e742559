"""The camera in the loop: its model (pixels <-> base-frame directions, `model.py`), the pixel
tracker (`tracker.py`), and the vision side on OpenCV (frame sources `frames.py`, detectors
`detect.py`, a detector program `external.py`, the overlay `overlay.py`)."""
