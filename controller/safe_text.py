r"""Text from files and flags, made safe to show on a terminal, in a table, a trace or a plot.

A name from a sequence file can hold anything a double-quoted YAML string can escape: `"\e[2J"`
clears the terminal, `"\n"` breaks a table row, control characters have no glyph in a plot.
`printable` shows every control character (C0, DEL, C1) and the Unicode line and paragraph
separators the way Python's repr does (\x1b, \n, \u2028) and leaves all other text as it is.
"""
from __future__ import annotations

import re

_NAMED = {"\n": "\\n", "\r": "\\r", "\t": "\\t"}
_CONTROL_RE = re.compile("[\x00-\x1f\x7f-\x9f\u2028\u2029]")


def _escape(match: re.Match) -> str:
    char = match.group()
    if char in _NAMED:
        return _NAMED[char]
    return f"\\x{ord(char):02x}" if ord(char) < 0x100 else f"\\u{ord(char):04x}"


def printable(text: str) -> str:
    """`text` with each control character written as its escape (`\\x1b`, `\\n`); else unchanged."""
    return _CONTROL_RE.sub(_escape, text)


def brief_repr(value, limit: int = 60) -> str:
    """repr(value), cut to about `limit` characters ('aaaa...' + ` (12345 characters)`), so a
    message quoting a long value from a file stays a readable line."""
    text = repr(value)
    if len(text) <= limit:
        return text
    length = f" ({len(value)} characters)" if isinstance(value, str) else ""
    return text[:limit] + "..." + length
