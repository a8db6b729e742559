"""Live motion: the online generator (`generator.py`), the live commands and their JSON form
(`commands.py`) and how a target command becomes a joint setpoint (`resolve.py`). Pure: the live
session that runs them on a bus is `runtime/live_session.py`."""
