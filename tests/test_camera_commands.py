"""Image targets in the live vocabulary (live/commands.py): the forms accepted, and every bad field
refused with one message naming it (through the strict reader, as every entry point reads them)."""
from __future__ import annotations

import pytest

from pantilt.controller.live.commands import LostCommand, PixelCommand, parse_command_text
from pantilt.controller.live.wire_json import CommandError


@pytest.mark.parametrize("text, expected", [
    ('{"pixel": [412.5, 230], "age_s": 0.08}', PixelCommand(412.5, 230.0, age_s=0.08)),
    ('{"pixel": [1, 2], "t_capture_s": 1234.5, "distance_m": 3}', PixelCommand(1.0, 2.0, t_capture_s=1234.5,
                                                                               distance_m=3.0)),
    ('{"pixel": [0, 0]}', PixelCommand(0.0, 0.0)),
    ('{"pixel": [0, 0], "distance_m": null}', PixelCommand(0.0, 0.0)),
    ('{"lost": true}', LostCommand()),
])
def test_image_targets_are_read(text, expected):
    assert parse_command_text(text) == expected


@pytest.mark.parametrize("text, message", [
    ('{"pixel": [1]}', "pixel: expected a list of 2 numbers, got [1]"),
    ('{"pixel": "1,2"}', "pixel: expected a list of 2 numbers"),
    ('{"pixel": [1, true]}', "pixel[1]: expected a number, got True"),
    ('{"pixel": [1e7, 2]}', "pixel[0] 1e+07: beyond +-1e+06"),
    ('{"pixel": [1, 2], "age_s": -0.1}', "age_s -0.1: must be 0 to 10"),
    ('{"pixel": [1, 2], "age_s": "0.1"}', "age_s: expected a number, got '0.1'"),
    ('{"pixel": [1, 2], "age_s": 0.1, "t_capture_s": 5}', "give the picture's age_s or its t_capture_s, not both"),
    ('{"pixel": [1, 2], "t_capture_s": 1e400}', "t_capture_s: 1e400 is beyond the range of a float"),
    ('{"pixel": [1, 2], "distance_m": 0}', "distance_m 0: must be more than 0 m"),
    ('{"pixel": [1, 2], "distance_m": -3}', "distance_m -3: must be 0 to 1e+06"),
    ('{"pixel": [1, 2], "pan_rate": 3}', "a pixel target: unknown key 'pan_rate'"),
    ('{"pixel": [1, 2], "lost": true}', "lost goes alone, not with pixel"),
    ('{"lost": false}', "lost: expected true, got False"),
    ('{"lost": true, "age_s": 1}', "lost goes alone, not with age_s"),
])
def test_each_bad_field_is_named(text, message):
    with pytest.raises(CommandError) as info:
        parse_command_text(text)
    assert str(info.value).startswith(message), str(info.value)


def test_the_joint_vocabulary_names_the_image_keys_among_the_known_ones():
    with pytest.raises(CommandError, match=r"unknown key 'pixl' \(known: .*lost.*pixel"):
        parse_command_text('{"pixl": [1, 2]}')
