"""One served head: `HeadService` owns its live session and decides who steers it (an owner, the
latest command wins, STOP always wins, the dead-man), publishes one state snapshot and events, and
runs planned moves and sequences inside the session. The web console, Zenoh and rotctld are
adapters over it (see head_service.py)."""
from .arbiter import Arbiter, Busy
from .head_service import HeadService
from .planned_run import MoveRequest, MoveResult
from .state import MoveProgress, ServiceState

__all__ = ["Arbiter", "Busy", "HeadService", "MoveProgress", "MoveRequest", "MoveResult", "ServiceState"]
