"""The one vocabulary of number checks, for every entry point that takes a number from a user.

A `Rule` says what a number may be (finite or also infinite, > 0, at least / at most a bound, in a
unit); `Rule.problem(value)` says which part of the rule a value breaks. Each entry point says it in
its own voice, and those voices are here too, so the same rule reads the same wherever it is given:

- `flag_words`: a command-line flag (argparse types: "expected at least 0.1 deg/s, got '0.01'");
- `file_words`: a key of the head configuration ("motion.speed_dps must be at least 0.1 deg/s, got 0.01");
- `sequence_words`: a value in a sequence file ("speed must be at least 0.1 deg/s, got 0.01");
- `argument_words`: an argument of the Python API ("speed must be a number > 0 deg/s, got -1").

The bounds themselves (MIN_SPEED_DPS, ...) are settings.model's, shared by all of them.
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from ..errors import InputValueError


class Problem(enum.Enum):
    NAN = "not a number"
    INFINITE = "infinite"
    NOT_POSITIVE = "not > 0"
    BELOW = "below the lower bound"
    ABOVE = "above the upper bound"


@dataclass(frozen=True)
class Rule:
    """What a number may be: finite (or also +inf with `allow_inf`), > 0 when `positive`, within
    `low`..`high` (`unit` names their unit in messages)."""

    unit: str = ""
    positive: bool = False
    allow_inf: bool = False
    low: float = -math.inf
    high: float = math.inf

    def problem(self, value: float) -> Problem | None:
        """The first part of the rule `value` breaks, or None when it keeps it."""
        if math.isnan(value):
            return Problem.NAN
        if math.isinf(value) and not self.allow_inf:
            return Problem.INFINITE
        if self.positive and not value > 0:
            return Problem.NOT_POSITIVE
        if value < self.low:
            return Problem.BELOW
        if value > self.high and not (self.allow_inf and math.isinf(value)):
            return Problem.ABOVE
        return None


FINITE = Rule()
ANY_NUMBER = Rule(allow_inf=True)       # NaN excluded
POSITIVE = Rule(positive=True)
POSITIVE_OR_INF = Rule(positive=True, allow_inf=True)


def positive_within(low: float, high: float, unit: str, *, allow_inf: bool = False) -> Rule:
    """A number > 0 within low..high (a setting with settings.model's bounds)."""
    return Rule(unit=unit, positive=True, allow_inf=allow_inf, low=low, high=high)


# ----------------------------------------------------------------------------- the voices


def flag_words(problem: Problem, rule: Rule, text: str) -> str:
    """A command-line flag's value `text` breaking `rule`."""
    inf = " or 'inf'" if rule.allow_inf else ""
    if problem is Problem.NOT_POSITIVE or (problem is Problem.NAN and rule.allow_inf and rule.positive):
        return f"expected a number > 0{inf}, got {text!r}"
    if problem in (Problem.NAN, Problem.INFINITE):
        return f"expected a finite number, got {text!r}"
    if problem is Problem.BELOW:
        return f"expected at least {rule.low:g} {rule.unit}{inf}, got {text!r}"
    return f"expected at most {rule.high:g} {rule.unit}{inf}, got {text!r}"


def file_words(problem: Problem, rule: Rule, key: str, shown: str) -> str:
    """A configuration key's value (`shown` as written) breaking `rule`."""
    inf = " (or .inf)" if rule.allow_inf else ""
    if problem is Problem.NAN:
        return f"{key} must be a number, got NaN"
    if rule.positive and problem in (Problem.INFINITE, Problem.NOT_POSITIVE):
        return (f"{key} must be > 0 (or .inf), got {shown}" if rule.allow_inf
                else f"{key} must be a finite number > 0, got {shown}")
    if problem is Problem.INFINITE:
        return f"{key} must be a finite number, got {shown}"
    if not rule.positive:     # a range both ways (a joint limit)
        return f"{key} must be within {rule.low:g}..{rule.high:g} {rule.unit}, got {shown}"
    if problem is Problem.BELOW:
        return f"{key} must be at least {rule.low:g} {rule.unit}{inf}, got {shown}"
    return f"{key} must be at most {rule.high:g} {rule.unit}{inf}, got {shown}"


def sequence_words(problem: Problem, rule: Rule, what: str, value: float) -> str:
    """A sequence file's value breaking `rule` (the file:line comes from the reader)."""
    if problem is Problem.NAN:
        return f"{what} must be a number, got NaN"
    if problem is Problem.INFINITE:
        return f"{what} must be finite, got {value}"
    if problem is Problem.NOT_POSITIVE:
        return f"{what} must be > 0 {rule.unit}, got {value:g}"
    if problem is Problem.BELOW:
        return f"{what} must be at least {rule.low:g} {rule.unit}, got {value:g}"
    inf = " (or .inf)" if rule.allow_inf else ""
    return f"{what} must be at most {rule.high:g} {rule.unit}{inf}, got {value:g}"


def argument_words(problem: Problem, rule: Rule, name: str, value: float) -> str:
    """A Python API argument breaking `rule` (the planner's and the targets' checks)."""
    if problem is Problem.ABOVE:
        return f"{name} must be at most {rule.high:g} {rule.unit}, got {value:g}"
    if rule.positive:
        allowed = "a number > 0" + (" or inf" if rule.allow_inf else "")
        return f"{name} must be {allowed} {rule.unit}, got {value:g}"
    return f"{name} must be a finite number, got {value}"


# ----------------------------------------------------------------------------- the API's checks


def check_argument(name: str, value, rule: Rule) -> float:
    """`value` as a float when it keeps `rule`; InputValueError naming `name` otherwise."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InputValueError(f"{name} must be a number, got {value!r}") from None
    problem = rule.problem(number)
    if problem is not None:
        raise InputValueError(argument_words(problem, rule, name, number))
    return number


def check_positive(name: str, value, unit: str, allow_inf: bool = False) -> float:
    """`value` as a float if > 0 (and finite unless `allow_inf`); InputValueError naming it otherwise."""
    return check_argument(name, value, Rule(unit=unit, positive=True, allow_inf=allow_inf))


def check_finite(name: str, value) -> float:
    """`value` as a finite float; InputValueError naming it otherwise."""
    return check_argument(name, value, FINITE)
