"""settings/numbers.py: one rule per setting, the same answer from every entry point.

The command-line flag, the configuration key and the sequence-file key of one setting must accept
and refuse the same numbers (each in its own words); the table below is written from the bounds the
docs (docs/cli.md, docs/configuration.md) document, not from the code.
"""
import math

import pytest

from pantilt.controller.cli.app import build_command_parser
from pantilt.controller.errors import ConfigError, InputValueError, SequenceError
from pantilt.controller.sequence.reader import load_sequence_text
from pantilt.controller.settings import numbers
from pantilt.controller.settings.head_file import load_config

# value, accepted as an acceleration (> 0, 0.1..1e6 deg/s^2, or inf)?
ACCELS = [("0", False), ("-5", False), ("0.05", False), ("0.1", True), ("360", True), ("1000000", True),
          ("2e6", False), ("inf", True), ("nan", False)]


def _flag_accepts(text: str, capsys) -> bool:
    parser, _ = build_command_parser("move-to")
    try:
        parser.parse_args(["--pan", "0", "--tilt", "0", "--accel", text])
    except SystemExit:
        assert "--accel" in capsys.readouterr().err
        return False
    return True


def _config_accepts(text: str, tmp_path) -> bool:
    yaml_value = {"inf": ".inf", "nan": ".nan"}.get(text, text)
    path = tmp_path / "head.yaml"
    path.write_text(f"motion:\n  accel_dps2: {yaml_value}\n")
    try:
        load_config(str(path))
    except ConfigError as err:
        assert "motion.accel_dps2" in str(err) and ":2" in str(err)
        return False
    return True


def _sequence_accepts(text: str) -> bool:
    yaml_value = {"inf": ".inf", "nan": ".nan"}.get(text, text)
    try:
        load_sequence_text(f"accel: {yaml_value}\nsteps: [{{wait: 1}}]\n")
    except SequenceError as err:
        assert "accel" in str(err) and "<sequence>:1:" in str(err)
        return False
    return True


@pytest.mark.parametrize("text, accepted", ACCELS)
def test_every_entry_point_keeps_the_same_acceleration_rule(text, accepted, tmp_path, capsys):
    assert _flag_accepts(text, capsys) is accepted
    assert _config_accepts(text, tmp_path) is accepted
    assert _sequence_accepts(text) is accepted


def test_the_voices_name_the_same_bound():
    """Below the minimum: each entry point says 'at least 0.1 deg/s^2', the value as given."""
    rule = numbers.positive_within(0.1, 1e6, "deg/s^2", allow_inf=True)
    problem = rule.problem(0.05)
    assert problem is numbers.Problem.BELOW
    assert numbers.flag_words(problem, rule, "0.05") == "expected at least 0.1 deg/s^2 or 'inf', got '0.05'"
    assert numbers.file_words(problem, rule, "motion.accel_dps2", "0.05") == \
        "motion.accel_dps2 must be at least 0.1 deg/s^2 (or .inf), got 0.05"
    assert numbers.sequence_words(problem, rule, "accel", 0.05) == "accel must be at least 0.1 deg/s^2, got 0.05"


@pytest.mark.parametrize("value, problem", [
    (math.nan, numbers.Problem.NAN), (math.inf, numbers.Problem.INFINITE), (-math.inf, numbers.Problem.INFINITE),
    (0.0, numbers.Problem.NOT_POSITIVE), (-1.0, numbers.Problem.NOT_POSITIVE), (0.5, numbers.Problem.BELOW),
    (11.0, numbers.Problem.ABOVE), (1.0, None), (10.0, None)])
def test_a_rule_names_the_first_part_a_value_breaks(value, problem):
    assert numbers.Rule(unit="s", positive=True, low=1.0, high=10.0).problem(value) is problem


def test_infinity_allowed_is_above_no_upper_bound_but_minus_infinity_is_refused():
    rule = numbers.positive_within(1.0, 10.0, "deg/s^2", allow_inf=True)
    assert rule.problem(math.inf) is None
    assert rule.problem(-math.inf) is numbers.Problem.NOT_POSITIVE


def test_python_api_checks_name_the_argument():
    with pytest.raises(InputValueError, match=r"^speed must be a number > 0 deg/s, got -1$"):
        numbers.check_positive("speed", -1.0, "deg/s")
    with pytest.raises(InputValueError, match=r"^pan must be a number, got 'x'$"):
        numbers.check_finite("pan", "x")
    with pytest.raises(InputValueError, match=r"^pan must be a finite number, got nan$"):
        numbers.check_finite("pan", math.nan)
    assert numbers.check_positive("accel", math.inf, "deg/s^2", allow_inf=True) == math.inf
