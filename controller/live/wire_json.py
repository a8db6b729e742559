"""The one strict reader of JSON from outside: `pantilt follow`'s stdin, the web console's HTTP
bodies and WebSocket messages, Zenoh's `target` puts and `cmd` queries, `LiveSession.command(dict)`.

    obj = loads(raw)                        # bytes or str -> plain JSON values, or MessageError
    pan_deg = number("pan", obj["pan"], low=-1e6, high=1e6)
    dry_run = boolean("dry_run", obj.get("dry_run", False))

Bounds, checked before a Python object is built where that is possible:
- size: at most `max_bytes` (MAX_MESSAGE_BYTES unless the entry point has its own cap);
- nesting: at most `max_depth` levels of arrays and objects (MAX_DEPTH), counted on the raw text
  first, so 30,000 levels never reach the (recursive) decoder;
- numbers: every number in the message is a finite float; a 400-digit integer, 1e400, NaN or
  Infinity is refused naming the field (`by.pan`, `quat[2]`), never an OverflowError later.
The readers then check types strictly (a bool is not a number, 1 or "yes" is not a boolean) and
ranges. Every refusal is a `CommandError` (a `UsageError`: exit 2, a 400, an error reply); one that
is not a JSON message at all is its subclass `MessageError` (Zenoh counts those as malformed).
"""
from __future__ import annotations

import json
import math
import re
import reprlib
import sys
from typing import Any

from ..errors import UsageError

MAX_MESSAGE_BYTES = 65536   # one command, one query; far above any real one (a few hundred bytes)
MAX_DEPTH = 8               # arrays and objects inside each other; a command needs 3 at most
MAX_FLOAT = sys.float_info.max

_SPECIAL = re.compile(rb'[\[\]{}"\\]')
_SHORT = reprlib.Repr()
_SHORT.maxlevel, _SHORT.maxstring, _SHORT.maxother, _SHORT.maxlist, _SHORT.maxdict = 2, 30, 30, 4, 4


class CommandError(UsageError):
    """A command from outside that is not one: its text names the key at fault."""


class MessageError(CommandError):
    """Not one bounded JSON message: too big, too deep, not UTF-8, not JSON, a number no float holds."""


def loads(raw: bytes | str, *, max_bytes: int = MAX_MESSAGE_BYTES, max_depth: int = MAX_DEPTH) -> Any:
    """The JSON value of `raw` within the bounds above; MessageError saying which one it broke."""
    data = _bounded_bytes(raw, max_bytes)
    depth = nesting_depth(data, max_depth)
    if depth > max_depth:
        raise MessageError(f"nested deeper than {max_depth} levels (a command needs at most 3)")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise MessageError("not UTF-8 text") from None
    try:
        value = json.loads(text, parse_int=_int, parse_float=_float, parse_constant=_constant)
    except json.JSONDecodeError as err:
        raise MessageError(f"not JSON ({err.msg} at column {err.colno})") from None
    except (ValueError, RecursionError) as err:   # defence in depth: the bounds above keep these out
        raise MessageError(f"not JSON ({err})") from None
    _refuse_bad_numbers(value, "")
    return value


def nesting_depth(data: bytes, give_up_above: int) -> int:
    """How deep arrays and objects nest in `data` (strings skipped), counted no further than
    `give_up_above` + 1 (and reported as `give_up_above` when it cannot nest deeper): one pass over
    the special bytes, no recursion, no objects built."""
    if data.count(b"[") + data.count(b"{") <= give_up_above:   # the usual case: too few to nest deeper
        return give_up_above
    depth = deepest = 0
    in_string, escaped_at = False, -1
    for match in _SPECIAL.finditer(data):
        at = match.start()
        if at == escaped_at:
            continue
        byte = data[at]
        if in_string:
            if byte == 0x5C:              # a backslash: the next byte is escaped
                escaped_at = at + 1
            elif byte == 0x22:
                in_string = False
        elif byte == 0x22:
            in_string = True
        elif byte in (0x5B, 0x7B):        # [ {
            depth += 1
            deepest = max(deepest, depth)
            if deepest > give_up_above:
                break
        elif byte in (0x5D, 0x7D):        # ] }
            depth -= 1
    return deepest


def number(name: str, value: Any, *, low: float = -math.inf, high: float = math.inf) -> float:
    """`value` as a finite float within low..high; CommandError naming `name` otherwise. A bool is
    not a number; an integer too big for a float is refused before it is converted."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise CommandError(f"{name}: expected a number, got {describe(value)}")
    if isinstance(value, int) and not -MAX_FLOAT <= value <= MAX_FLOAT:   # exact: no float() overflow
        raise CommandError(f"{name}: {_digits(value)} is beyond the range of a float (give a finite number)")
    value = float(value)
    if not math.isfinite(value):
        raise CommandError(f"{name}: expected a finite number, got {value}")
    if not low <= value <= high:
        raise CommandError(f"{name} {value:g}: {_range_words(low, high)}")
    return value


def boolean(name: str, value: Any) -> bool:
    """`value` if it is true or false (JSON booleans only: 1, "yes", "true" are not)."""
    if not isinstance(value, bool):
        raise CommandError(f"{name}: expected true or false, got {describe(value)}")
    return value


def known_keys(obj: Any, known: set[str] | frozenset[str], where: str = "") -> dict:
    """`obj` if it is a JSON object whose keys are all in `known`; CommandError naming the first
    unknown key otherwise."""
    prefix = f"{where}: " if where else ""
    if not isinstance(obj, dict):
        raise CommandError(f"{prefix}expected a JSON object, got {describe(obj)}")
    unknown = sorted(str(k) for k in obj if k not in known)
    if unknown:
        raise CommandError(f"{prefix}unknown key {unknown[0]!r} (known: {', '.join(sorted(known)) or 'none'})")
    return obj


def describe(value: Any) -> str:
    """A short repr of any value, however big or deep (for messages)."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10 ** 30:
        return _digits(value)
    return _SHORT.repr(value)


# ---------------------------------------------------------------------- the decoder's hooks
class _BadNumber:
    """A number literal no finite float holds, kept until the walk names its field."""

    def __init__(self, problem: str):
        self.problem = problem


def _int(literal: str):
    digits = len(literal.lstrip("-"))
    if digits > 309:    # more digits than any finite float: refused before int() (its own cap is 4300)
        return _BadNumber(f"a {digits}-digit integer is beyond the range of a float (give a finite number)")
    value = int(literal)
    if not -MAX_FLOAT <= value <= MAX_FLOAT:
        return _BadNumber(f"{_digits(value)} is beyond the range of a float (give a finite number)")
    return value


def _float(literal: str):
    value = float(literal)
    if not math.isfinite(value):
        shown = literal if len(literal) <= 24 else literal[:21] + "..."
        return _BadNumber(f"{shown} is beyond the range of a float (give a finite number)")
    return value


def _constant(name: str):
    return _BadNumber(f"{name} is not a number (give finite numbers)")


def _refuse_bad_numbers(value: Any, path: str) -> None:
    """MessageError naming the first bad number's field (depth is bounded: the recursion is)."""
    if isinstance(value, _BadNumber):
        raise MessageError(f"{path or 'the message'}: {value.problem}")
    if isinstance(value, dict):
        for key, item in value.items():
            _refuse_bad_numbers(item, f"{path}.{key}" if path else str(key))
    elif isinstance(value, list):
        for index, item in enumerate(value):
            _refuse_bad_numbers(item, f"{path}[{index}]")


def _bounded_bytes(raw: bytes | str, max_bytes: int) -> bytes:
    if isinstance(raw, str):
        if len(raw) > max_bytes:   # at least that many bytes: refused before encoding a copy
            raise MessageError(f"message of {len(raw)} characters is over the {max_bytes}-byte limit")
        data = raw.encode("utf-8", "surrogatepass")
    elif isinstance(raw, (bytes, bytearray, memoryview)):
        data = bytes(raw)
    else:
        raise MessageError(f"expected JSON text, got {type(raw).__name__}")
    if len(data) > max_bytes:
        raise MessageError(f"message of {len(data)} bytes is over the {max_bytes}-byte limit")
    return data


def _digits(value: int) -> str:
    """"a 400-digit integer" (str() of an int is capped at 4300 digits: beyond, counted from its bits)."""
    if value.bit_length() < 14000:
        return f"a {len(str(abs(value)))}-digit integer"
    return f"an integer of about {int(abs(value).bit_length() * 0.30102999566398120) + 1} digits"


def _range_words(low: float, high: float) -> str:
    if math.isinf(low) and low < 0 and high == -low:
        return "beyond the range of a float"
    if low == -high:
        return f"beyond +-{high:g}"
    return f"must be {low:g} to {high:g}"
