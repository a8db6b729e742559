"""The rotctld wire protocol (Hamlib's `rotctld`, protocol version 1), pure: text in, bytes out.

One command a line, by its short name (`P 10 20`) or its long one (`\\set_pos 10 20`). Setters are
answered `RPRT 0` (or a negative Hamlib error code), getters with one value a line (`p` ->
`12.50\\n30.00\\n`), or `RPRT n` alone on an error. A leading punctuation character asks for the
Extended Response Protocol: `+` gives the long command name and its arguments as a header, each
value as `Key: value`, then `RPRT n`, a record a line; `;`, `|`, `,` (any punctuation but `\\`, `?`,
`_`, `#`) put the records on one line, separated by that character.

Checked against Hamlib 4.5.4's own `rotctld -m 1` where it matters (value format `%.2f`, the
`dump_state` and `dump_caps` layouts, the ERP headers). Deliberate differences, for a server a
head's safety depends on: an unknown command, a missing argument, NaN or inf, garbage and a line
over MAX_LINE_BYTES all get `RPRT -1` (rotctld stays silent on some of them, waits for more
arguments on the next line, or accepts `P nan nan`); a known Hamlib command pantilt does not do
(`set_conf`, the locator helpers, ...) gets `RPRT -4` (not implemented).
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Sequence

# Hamlib's error codes (include/hamlib/rig.h, enum rig_errcode_e), sent negated: `RPRT -1`.
RIG_OK = 0
RIG_EINVAL = 1       # invalid parameter (also what rotctld answers for a position beyond the limits)
RIG_ENIMPL = 4       # function not implemented
RIG_EIO = 6          # I/O error: the head stopped on a fault
RIG_EDOM = 17        # argument out of domain

MAX_LINE_BYTES = 1024
PROTOCOL_VERSION = 1
_ERP_RESERVED = "\\?_#"     # punctuation that does not start the Extended Response Protocol


@dataclass(frozen=True)
class Spec:
    """One command: its long name, short name, argument names and the keys of what it returns."""

    name: str
    short: str | None
    args: tuple[str, ...] = ()
    returns: tuple[str, ...] = ()


COMMANDS = (
    Spec("set_pos", "P", ("Azimuth", "Elevation")),
    Spec("get_pos", "p", returns=("Azimuth", "Elevation")),
    Spec("stop", "S"),
    Spec("park", "K"),
    Spec("move", "M", ("Direction", "Speed")),
    Spec("reset", "R", ("Reset",)),
    Spec("get_info", "_", returns=("Info",)),
    Spec("get_status", "s", returns=("Status flags",)),
    Spec("dump_state", None),
    Spec("dump_caps", "1"),
    Spec("quit", "q"),
)
_BY_SHORT = {spec.short: spec for spec in COMMANDS if spec.short} | {"Q": COMMANDS[-1]}
_BY_NAME = {spec.name: spec for spec in COMMANDS}
# Hamlib rotator commands pantilt does not do: answered RPRT -4 (rotctl_parse.c's table).
NOT_IMPLEMENTED_SHORT = frozenset("CwLlDdEeBAaVvUuXx")
NOT_IMPLEMENTED_NAMES = frozenset((
    "set_conf", "get_conf", "send_cmd", "lonlat2loc", "loc2lonlat", "dms2dec", "dec2dms", "dmmm2dec",
    "dec2dmmm", "qrb", "a_sp2a_lp", "d_sp2d_lp", "pause", "set_level", "get_level", "set_func", "get_func",
    "set_parm", "get_parm", "dump_conf"))


@dataclass(frozen=True)
class Request:
    """A parsed line: the command, its arguments as written, and the ERP separator (None: plain)."""

    spec: Spec
    args: tuple[str, ...]
    separator: str | None = None


class ProtocolError(Exception):
    """A line that is no command: `reply` is what to send back (`RPRT -n`, in the line's protocol)."""

    def __init__(self, message: str, code: int = RIG_EINVAL, separator: str | None = None,
                 spec: Spec | None = None, args: tuple[str, ...] = ()):
        super().__init__(message)
        self.code, self.separator, self.spec, self.command_args = code, separator, spec, args

    @property
    def reply(self) -> bytes:
        if self.spec is not None:
            return format_reply(Request(self.spec, self.command_args, self.separator), (), -self.code)
        return rprt(-self.code)


def parse_line(raw: bytes) -> Request | None:
    """The request on one line (without its newline); None for a line that wants no reply (empty,
    or a `#` comment); ProtocolError for anything else that is not a command."""
    if len(raw) > MAX_LINE_BYTES:
        raise ProtocolError(f"line longer than {MAX_LINE_BYTES} bytes")
    try:
        text = raw.decode("ascii")
    except UnicodeDecodeError:
        raise ProtocolError("not ASCII text") from None
    text = text.rstrip("\r")
    if any(c < " " and c != "\t" or c == "\x7f" for c in text):
        raise ProtocolError("control characters in the line")
    text = text.strip()
    if not text or text.startswith("#"):
        return None
    separator = None
    if _is_punct(text[0]) and text[0] not in _ERP_RESERVED:
        separator = "\n" if text[0] == "+" else text[0]
        text = text[1:].lstrip()
        if not text:
            raise ProtocolError("an Extended Response Protocol prefix without a command", separator=separator)
    words = text.split()
    head, args = words[0], tuple(words[1:])
    if head.startswith("\\"):
        name = head[1:]
        spec = _BY_NAME.get(name)
        if spec is None:
            code = RIG_ENIMPL if name in NOT_IMPLEMENTED_NAMES else RIG_EINVAL
            raise ProtocolError(f"unknown command {head!r}", code, separator)
    else:
        spec = _BY_SHORT.get(head)
        if spec is None:
            code = RIG_ENIMPL if head in NOT_IMPLEMENTED_SHORT else RIG_EINVAL
            raise ProtocolError(f"unknown command {head[:20]!r}", code, separator)
    if len(args) != len(spec.args):
        raise ProtocolError(f"{spec.name} takes {len(spec.args)} argument(s) ({', '.join(spec.args) or 'none'}), "
                            f"got {len(args)}", RIG_EINVAL, separator, spec, args)
    return Request(spec, args, separator)


def _is_punct(c: str) -> bool:
    """C's ispunct() in the C locale: printable, not alphanumeric, not a space."""
    return "!" <= c <= "~" and not c.isalnum()


_DECIMAL = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")
_INTEGER = re.compile(r"^[+-]?\d{1,9}$")


def number(text: str, what: str) -> float:
    """A decimal number as a client writes one; ProtocolError (RPRT -1) for NaN, inf, `1_0`, `0x1`..."""
    if not _DECIMAL.match(text):
        raise ProtocolError(f"{what}: expected a decimal number, got {text[:20]!r}")
    return float(text)


def integer(text: str, what: str) -> int:
    if not _INTEGER.match(text):
        raise ProtocolError(f"{what}: expected an integer, got {text[:20]!r}")
    return int(text)


# ----------------------------------------------------------------------------- replies


def rprt(code: int) -> bytes:
    return f"RPRT {code}\n".encode("ascii")


def format_reply(request: Request, values: Sequence[tuple[str, str]], code: int = RIG_OK) -> bytes:
    """The reply to `request`: `values` are (ERP record, plain line) pairs (a getter's results),
    `code` 0 or a negative Hamlib error code."""
    spec, separator = request.spec, request.separator
    if separator is None:
        if code != RIG_OK or not values:
            return rprt(code)
        lines = [plain for _, plain in values]
        if spec.name == "dump_caps":   # rotctld ends its caps dump with RPRT 0 even without ERP
            lines.append(f"RPRT {code}")
        return ("".join(line + "\n" for line in lines)).encode("ascii")
    header = f"{spec.name}:" + (" " + " ".join(request.args) if request.args else "")
    records = [header, *(record for record, _ in (values if code == RIG_OK else ())), f"RPRT {code}"]
    return (separator.join(records) + "\n").encode("ascii")


def keyed(spec: Spec, *texts: str) -> list[tuple[str, str]]:
    """A getter's values as (ERP record `Key: value`, plain value) pairs, keys from `spec.returns`."""
    return [(f"{key}: {text}", text) for key, text in zip(spec.returns, texts)]


def angle_text(value_deg: float) -> str:
    """A position value as rotctld prints it (Hamlib 4.5: two decimals)."""
    return f"{value_deg:.2f}"


def dump_state(model: int, min_az: float, max_az: float, min_el: float, max_el: float) -> list[tuple[str, str]]:
    """`\\dump_state` (protocol v1, as `rotctl -m 2` reads it on connecting): its records and lines."""
    return [(f"rotctld Protocol Ver: {PROTOCOL_VERSION}", f"{PROTOCOL_VERSION}"),
            (f"Rotor Model: {model}", f"{model}"),
            (f"Minimum Azimuth: {min_az:f}", f"min_az={min_az:f}"),
            (f"Maximum Azimuth: {max_az:f}", f"max_az={max_az:f}"),
            (f"Minimum Elevation: {min_el:f}", f"min_el={min_el:f}"),
            (f"Maximum Elevation: {max_el:f}", f"max_el={max_el:f}"),
            ("South Zero: 0", "south_zero=0"),
            ("rot_type=AzEl", "rot_type=AzEl"),
            ("done", "done")]
