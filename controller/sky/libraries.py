"""The sky's libraries (the `pantilt[sky]` extra: PyEphem and sgp4), asked for before anything else
so a missing one is one line, not a traceback."""
from __future__ import annotations

from .elements import SkyError


def require_sky_libraries() -> None:
    try:
        import ephem  # noqa: F401
        import sgp4.api  # noqa: F401
    except ImportError as err:
        raise SkyError(f"the sky targets need PyEphem and sgp4 ({err.name} is missing): "
                       "pip install 'pantilt[sky]'") from None
