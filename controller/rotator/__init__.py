"""The head as a Hamlib rotctld-compatible az/el rotator (`pantilt rotctld`): the wire protocol
(`protocol.py`), azimuth/elevation <-> pan/tilt (`conventions.py`), smooth tracking of sparse
steps (`tracker.py`), the commands over the head's `HeadService` (`service.py`; controller/service/)
and the TCP server (`server.py`)."""
