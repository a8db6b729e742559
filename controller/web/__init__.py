"""The web console (`pantilt web`): a page, an HTTP/WebSocket API, and the core behind them
(`console.py`, an adapter over the head's `HeadService`; `folder.py` the sequences, `readings.py`)."""
