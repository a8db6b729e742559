"""UTC moments as the sky commands take and show them: ISO 8601 (`2026-12-23T19:00:00Z`) <-> Unix
seconds (`utc_s`)."""
from __future__ import annotations

import math
from datetime import datetime, timezone

from .elements import SkyError

EARLIEST_S = -2208988800.0    # 1900-01-01: PyEphem's theories and TLE epochs stay sane within
LATEST_S = 7258118400.0       # 2200-01-01


def parse_utc(flag: str, text: str) -> float:
    """`text` (ISO 8601; `Z`, an offset or none: UTC) as Unix seconds; SkyError naming `flag`."""
    raw = str(text).strip()
    candidate = raw[:-1] + "+00:00" if raw.endswith(("Z", "z")) else raw
    try:
        moment = datetime.fromisoformat(candidate)
    except ValueError:
        raise SkyError(f"{flag} {raw[:40]!r}: expected an ISO 8601 UTC time such as 2026-12-23T19:00:00Z") from None
    if moment.tzinfo is None:
        moment = moment.replace(tzinfo=timezone.utc)
    utc_s = moment.timestamp()
    if not EARLIEST_S <= utc_s <= LATEST_S:
        raise SkyError(f"{flag} {raw!r}: outside 1900..2200, where the built-in theories hold")
    return utc_s


def iso(utc_s: float) -> str:
    if not math.isfinite(utc_s):
        return "-"
    return datetime.fromtimestamp(utc_s, timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
