"""The one strict reader of commands from outside (issue 22): bounded size and depth before
decoding, numbers a float holds, strict booleans, unknown keys refused; follow's reader survives
any line and summarises a flood of bad ones. Pure: no bus, no clock but a fake one.

Independent references: the standard library's json (what a valid message decodes to), a
recursive depth count over the decoded value, and Python's own float range.
"""
from __future__ import annotations

import json
import os
import random
import sys

import pytest

from pantilt.controller import Head
from pantilt.controller.cli.bad_lines import FIRST_WARNINGS, SUMMARY_PERIOD_S, BadLines
from pantilt.controller.cli.commands.follow import LineReader
from pantilt.controller.errors import UsageError
from pantilt.controller.live.commands import CommandError, JogCommand, TargetCommand, parse_command, parse_command_text
from pantilt.controller.live.wire_json import MAX_DEPTH, MessageError, boolean, loads, nesting_depth, number
from pantilt.controller.settings.model import DEFAULT_HEAD

BIG = "9" * 400              # a 400-digit integer: valid JSON, beyond any float
DEEP = "[" * 30000 + "]" * 30000


# ---------------------------------------------------------------------- the reader's bounds
@pytest.mark.parametrize("raw, words", [
    ('{"pan": ' + BIG + ', "tilt": 0}', "pan: a 400-digit integer is beyond the range of a float"),
    ('{"by": {"pan": -' + BIG + '}}', "by.pan: a 400-digit integer is beyond the range of a float"),
    ('{"quat": [1, 0, 1e400, 0]}', "quat[2]: 1e400 is beyond the range of a float"),
    ('{"pan": NaN, "tilt": 0}', "pan: NaN is not a number"),
    ('{"jog": {"tilt": -Infinity}}', "jog.tilt: -Infinity is not a number"),
    (DEEP, f"nested deeper than {MAX_DEPTH} levels"),
    ('{"pan": ' + DEEP + '}', f"nested deeper than {MAX_DEPTH} levels"),
    (b'{"pan": "\xff"}', "not UTF-8 text"),
    ('{"pan": 10, ', "not JSON"),
])
def test_a_message_outside_the_bounds_is_a_message_error_naming_the_field(raw, words):
    with pytest.raises(MessageError) as refused:
        parse_command_text(raw)
    assert words in str(refused.value)
    assert isinstance(refused.value, UsageError)     # exit 2, a 400, an error reply


def test_the_size_bound_is_checked_before_decoding():
    with pytest.raises(MessageError, match="message of 70000 bytes is over the 65536-byte limit"):
        loads(b" " * 70000)
    with pytest.raises(MessageError, match="over the 100-byte limit"):
        loads('{"pan": 1}' + " " * 100, max_bytes=100)


def test_brackets_inside_strings_do_not_count_as_nesting():
    text = json.dumps({"look_at": [1, 2, 3], "note": "[[[[[[[[[[{{{{{{\\\"[[[[[["})
    assert loads(text) == json.loads(text)
    assert nesting_depth(b'"\\"[[[[[[[[[[[[[["', 8) <= 8


def _random_value(rng: random.Random, depth: int):
    kind = rng.choice(("int", "float", "str", "bool", "null", "list", "dict") if depth > 0 else
                      ("int", "float", "str", "bool", "null"))
    if kind == "int":
        return rng.randint(-10 ** 18, 10 ** 18)
    if kind == "float":
        return rng.uniform(-1e300, 1e300)
    if kind == "str":
        return "".join(rng.choice('ab"[]{}\\\u00e9 ') for _ in range(rng.randint(0, 8)))
    if kind == "bool":
        return rng.random() < 0.5
    if kind == "null":
        return None
    if kind == "list":
        return [_random_value(rng, depth - 1) for _ in range(rng.randint(0, 3))]
    return {f"k{i}": _random_value(rng, depth - 1) for i in range(rng.randint(0, 3))}


def _depth(value) -> int:
    if isinstance(value, list):
        return 1 + max((_depth(v) for v in value), default=0)
    if isinstance(value, dict):
        return 1 + max((_depth(v) for v in value.values()), default=0)
    return 0


def test_valid_messages_decode_as_the_standard_library_decodes_them_and_depth_is_counted_right():
    rng = random.Random(22)
    for trial in range(2000):
        value = _random_value(rng, rng.randint(0, MAX_DEPTH + 3))
        text = json.dumps(value)
        depth = _depth(value)
        if depth <= MAX_DEPTH:
            assert loads(text) == json.loads(text), text
        else:
            with pytest.raises(MessageError, match="nested deeper"):
                loads(text)
        assert (nesting_depth(text.encode(), MAX_DEPTH) > MAX_DEPTH) == (depth > MAX_DEPTH), text


def test_the_largest_float_is_a_number_and_one_more_digit_is_not():
    largest = int(sys.float_info.max)
    assert loads(f"[{largest}]") == [largest]
    with pytest.raises(MessageError, match=r"\[0\]: a 310-digit integer"):
        loads(f"[{largest * 10}]")


# ---------------------------------------------------------------------- the field readers
@pytest.mark.parametrize("value", [True, False, "10", None, [1], {"x": 1}])
def test_number_refuses_what_is_not_a_number(value):
    with pytest.raises(CommandError, match="speed: expected a number"):
        number("speed", value)


def test_number_refuses_an_integer_no_float_holds_without_overflowing():
    with pytest.raises(CommandError, match="pan: a 401-digit integer is beyond the range of a float"):
        number("pan", 10 ** 400)
    with pytest.raises(CommandError, match=r"tilt 200: beyond \+-90"):
        number("tilt", 200, low=-90, high=90)
    with pytest.raises(CommandError, match="timeout 90: must be 0 to 60"):
        number("timeout", 90, low=0, high=60)


@pytest.mark.parametrize("value", [1, 0, "yes", "true", "no", "false", None, [True]])
def test_boolean_takes_only_true_and_false(value):
    with pytest.raises(CommandError, match="dry_run: expected true or false"):
        boolean("dry_run", value)
    assert boolean("dry_run", True) is True and boolean("dry_run", False) is False


# ---------------------------------------------------------------------- the live commands as Python objects
def _nested(levels: int):
    outer = inner = []
    for _ in range(levels):
        inner.append([])
        inner = inner[0]
    return outer


@pytest.mark.parametrize("obj, words", [
    ({"pan": 10 ** 400, "tilt": 0}, "pan: a 401-digit integer"),
    ({"by": {"pan": _nested(30000)}}, "by.pan: expected a number"),
    ({"look_at": _nested(30000)}, "look_at: expected a list of 3 numbers"),
    ({"jog": _nested(30000)}, "jog: expected an object"),
    ({"stop": _nested(30000)}, "stop: expected true"),
    ({"jog": {"pan": True}}, "jog.pan: expected a number"),
    (["not", "a", "command"], "expected a JSON object"),
])
def test_a_python_object_that_is_no_command_is_a_command_error_never_overflow_or_recursion(obj, words):
    with pytest.raises(CommandError, match=words.replace("[", r"\[")):
        parse_command(obj)


def test_good_commands_still_parse():
    assert parse_command_text('{"jog": {"pan": 5}, "timeout": 1.0}') == JogCommand(5.0, 0.0, 1.0)
    command = parse_command_text(b'{"pan": 10, "tilt": -5, "pan_rate": 2}')
    assert isinstance(command, TargetCommand) and command.pan_rate_dps == 2.0


def test_the_api_refuses_an_integer_beyond_a_float_as_a_pantilt_error():
    head = Head(DEFAULT_HEAD)       # plan_move plans without the bus
    for call in (lambda: head.plan_move(pan_deg=10 ** 400, tilt_deg=0),
                 lambda: head.plan_move(pan_deg=10, tilt_deg=0, speed_dps=10 ** 400)):
        with pytest.raises(UsageError, match="401-digit integer is beyond the range of a float"):
            call()


# ---------------------------------------------------------------------- follow's reader
class _Live:
    """A live session that only records what it is sent."""

    def __init__(self):
        self.commands = []

    def command(self, command):
        self.commands.append(command)


def _read_lines(lines: list[bytes]):
    read_fd, write_fd = os.pipe()
    warnings: list[str] = []
    live = _Live()
    reader = LineReader(live, warnings.append, read_fd)
    try:
        reader.start()         # reading before the writer fills the pipe's buffer
        with os.fdopen(write_fd, "wb") as writer:
            writer.write(b"".join(line + b"\n" for line in lines))
        assert reader.ended.wait(60)
    finally:
        reader.close()
        os.close(read_fd)
    return reader, live, warnings


def test_follows_reader_survives_a_huge_integer_and_deep_nesting_and_takes_later_lines():
    reader, live, warnings = _read_lines([b'{"pan": 1, "tilt": 2}', b'{"pan": ' + BIG.encode() + b', "tilt": 0}',
                                          DEEP.encode(), b'{"by": {"pan": ' + DEEP.encode() + b'}}',
                                          b'{"jog": {"pan": 5}}'])
    assert (reader.good, reader.bad) == (2, 3)
    assert [type(c) for c in live.commands] == [TargetCommand, JogCommand]
    assert warnings[0].startswith("stdin:2: pan: a 400-digit integer") and warnings[0].endswith("line skipped")
    assert warnings[1].startswith("stdin:3: nested deeper than") and warnings[2].startswith("stdin:4: ")


def test_a_flood_of_bad_lines_is_summarised_not_one_warning_each():
    now = [0.0]
    warnings: list[str] = []
    bad_lines = BadLines(warnings.append, clock=lambda: now[0])
    for number_ in range(1, 38501):          # the flood: 38,500 bad lines in 10 s
        now[0] = number_ * 10.0 / 38500
        bad_lines.bad(number_, "not JSON (Expecting value at column 1)")
    bad_lines.finish()
    assert bad_lines.count == 38500
    assert len(warnings) <= FIRST_WARNINGS + 10.0 / SUMMARY_PERIOD_S + 1
    assert [w.split(":")[1] for w in warnings[:FIRST_WARNINGS]] == [str(n) for n in range(1, FIRST_WARNINGS + 1)]
    summaries = warnings[FIRST_WARNINGS:]
    counted = sum(int(w.split(": ")[1].split(" ")[0]) for w in summaries)
    assert counted == 38500 - FIRST_WARNINGS       # every bad line said, one by one or in a summary
    assert all("more bad lines since line" in w for w in summaries)


def test_a_few_bad_lines_each_get_their_own_warning():
    warnings: list[str] = []
    bad_lines = BadLines(warnings.append, clock=lambda: 0.0)
    for n in (3, 7):
        bad_lines.bad(n, "unknown key 'x'")
    bad_lines.finish()
    assert warnings == ["stdin:3: unknown key 'x'; line skipped", "stdin:7: unknown key 'x'; line skipped"]
