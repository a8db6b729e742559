"""The head as a Hamlib rotctld-compatible az/el rotator (`pantilt rotctld`): the wire protocol
(`protocol.py`), azimuth/elevation <-> pan/tilt (`conventions.py`), smooth tracking of sparse
steps (`tracker.py`), the commands over a live session (`service.py`) and the TCP server
(`server.py`)."""
