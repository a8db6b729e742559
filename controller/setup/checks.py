"""The checks of the wizard's answers: text -> value, or ValueError saying what was expected."""
from __future__ import annotations

from pantilt.drivers.x_series import BAUD_RATES

from ..safe_text import brief_repr

MAX_SERVO_ID = 252          # 253..255 are the protocol's (0xFD header byte, broadcast 0xFE)
YES, NO = ("y", "yes"), ("n", "no")


def enter(text: str) -> None:
    """Enter (an empty line): the user did what was asked."""
    if text:
        raise ValueError(f"press Enter (an empty line) once done, got {brief_repr(text)}")


def yes_no(text: str) -> bool:
    word = text.lower()
    if word in YES:
        return True
    if word in NO:
        return False
    raise ValueError(f"expected y or n, got {brief_repr(text)}")


def baud_rate(text: str, rates: tuple[int, ...] = BAUD_RATES) -> int:
    """One of `rates` (X-series' by default; a Protocol 1.0 bus has fewer)."""
    try:
        value = int(text)
    except ValueError:
        value = None
    if value not in rates:
        raise ValueError(f"expected one of {', '.join(map(str, rates))}, got {brief_repr(text)}")
    return value


def servo_id(text: str, *, not_: int | None = None) -> int:
    try:
        value = int(text)
    except ValueError:
        raise ValueError(f"expected a servo ID 0..{MAX_SERVO_ID}, got {brief_repr(text)}") from None
    if not 0 <= value <= MAX_SERVO_ID:
        raise ValueError(f"expected a servo ID 0..{MAX_SERVO_ID}, got {value}")
    if value == not_:
        raise ValueError(f"ID {value} is the pan servo's already; the tilt servo needs another one")
    return value
