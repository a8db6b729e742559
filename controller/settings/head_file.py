"""Read a head configuration YAML file into a validated `HeadConfig`.

The file is read by `yaml_reader` (shared with the sequence files: size, nesting and alias limits,
YAML 1.2 core-schema scalars, anchors and merge keys) into nodes, so every value keeps its line and
each problem is reported as `ConfigError("file:line: message")`: unknown keys (with the closest known
key), duplicate keys, wrong types, numbers outside their bounds (config.py), impossible values
(min > max, an ID used twice, a default speed above a joint's limit, limits outside the servo's
position range, a settle tolerance finer than one encoder tick), unknown servo models (listing the
known ones) and port strings that are no port. Omitted keys take the defaults of
`config.DEFAULT_HEAD`; the packaged `config/pantilt.yaml` documents each key.
"""
from __future__ import annotations

import dataclasses
import difflib
import math
import re
from importlib.resources import files
from typing import Any, Callable

from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from pantilt.drivers.control_table import supported_models
from pantilt.drivers.units import JointUnits
from . import numbers, yaml_reader
from .model import (DEFAULT_HEAD, MAX_ACCEL_DPS2, MAX_JERK_DPS3, MAX_RATE_HZ, MAX_SETTLE_TIMEOUT_S,
                     MAX_SETTLE_TOLERANCE_DEG, MAX_SPEED_DPS, MIN_ACCEL_DPS2, MIN_JERK_DPS3, MIN_RATE_HZ,
                     MIN_SETTLE_TIMEOUT_S, MIN_SPEED_DPS, BusConfig, HeadConfig, JointConfig, MotionConfig)
from ..errors import ConfigError
from ..safe_text import brief_repr

BAUD_RATES = (9600, 57600, 115200, 1_000_000, 2_000_000, 3_000_000, 4_000_000)
WATCHDOG_UNIT_MS = 20         # Bus Watchdog register unit (e-Manual)
WATCHDOG_MAX_MS = 127 * WATCHDOG_UNIT_MS
MAX_SERVO_ID = 252            # 253.. are reserved, 254 is broadcast
MAX_LIMIT_DEG = 3600.0        # ten turns: beyond any servo's position range
PORT_GRAMMAR = "`sim`, a device path such as /dev/ttyUSB0 or /dev/serial/by-id/..., a pty path, or COM3"
_PORT_RE = re.compile(r"^(sim|/[^\s\x00-\x1f\x7f-\x9f]+|COM[1-9][0-9]*)$")
# A head configuration is a few kB of ~40 values.
LIMITS = yaml_reader.Limits(max_bytes=yaml_reader.MIB, max_depth=32, max_nodes=10_000)


def load_default_config() -> HeadConfig:
    """The packaged default head (`pantilt.config/pantilt.yaml`)."""
    resource = files("pantilt.config") / "pantilt.yaml"
    return _parse(resource.read_text(encoding="utf-8"), str(resource))


def load_config(path: str) -> HeadConfig:
    """Read and validate the head configuration at `path` (ConfigError naming the file on failure)."""
    try:
        data = yaml_reader.read_file(path, LIMITS, "configuration file")
    except yaml_reader.YamlError as err:
        raise ConfigError(err.message, str(path)) from None
    except FileNotFoundError:
        raise ConfigError("configuration file not found", str(path)) from None
    except IsADirectoryError:
        raise ConfigError("is a directory, not a configuration file", str(path)) from None
    except OSError as err:
        raise ConfigError(f"cannot read configuration file: {err}", str(path)) from err
    return _parse(data, str(path))


# ----------------------------------------------------------------------------- value checkers
# Each takes (value, key) and returns the accepted value or raises _Bad(message).

class _Bad(Exception):
    pass


class _QuotedText(str):
    """A scalar written in quotes: text, even when it reads like a number (as in sequence files)."""


def _describe(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, str):   # _QuotedText included
        return f"str {brief_repr(str(value))}"
    return f"{type(value).__name__} {brief_repr(value)}"


def _number(value: Any, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise _Bad(f"{key} must be a number, got {_describe(value)}")
    if isinstance(value, _QuotedText):
        raise _Bad(f"{key} must be a number, got the quoted text {brief_repr(str(value))}; write it without quotes")
    if isinstance(value, str):
        problem = yaml_reader.number_form_problem(value)
        if problem:
            raise _Bad(f"{key} must be a decimal number: {problem}")
        if value.strip().lower() not in ("inf", "+inf", "infinity"):   # as written before .inf was required
            raise _Bad(f"{key} must be a number, got {brief_repr(value)}")
        value = math.inf
    if math.isnan(value):
        raise _Bad(f"{key} must be a number, got NaN")
    return float(value)


def _shown(value: Any) -> str:
    """A value given in the file, for a message: numbers as %g (never 309 digits), text cut short."""
    if isinstance(value, float) or (isinstance(value, int) and not isinstance(value, bool)):
        return f"{value:g}"
    return brief_repr(value)


def _plain(value: Any) -> Any:
    return str(value) if isinstance(value, _QuotedText) else value


def _checked(value: Any, key: str, rule: numbers.Rule) -> float:
    """A number keeping `rule` (settings/numbers.py), in the configuration's words."""
    number = _number(value, key)
    problem = rule.problem(number)
    if problem is not None:
        raise _Bad(numbers.file_words(problem, rule, key, _shown(value)))
    return number


class _Within:
    """A number > 0 in low..high (or .inf with `allow_inf`): config.py's bounds, the same as for
    the command-line flags and the sequence files."""

    def __init__(self, low: float, high: float, unit: str, *, allow_inf: bool = False):
        self.rule = numbers.positive_within(low, high, unit, allow_inf=allow_inf)

    def __call__(self, value: Any, key: str) -> float:
        return _checked(value, key, self.rule)


class _OrNull:
    """`check`, or None for a null."""

    def __init__(self, check: Callable[[Any, str], float]):
        self.check = check

    def __call__(self, value: Any, key: str) -> float | None:
        return None if value is None else self.check(value, key)


# A joint limit: finite and within +-MAX_LIMIT_DEG (the servo's own range is checked later, with its
# zero offset; this only keeps 1e308 from overflowing the tick conversion).
_ANGLE = numbers.Rule(unit="deg", low=-MAX_LIMIT_DEG, high=MAX_LIMIT_DEG)


def _angle(value: Any, key: str) -> float:
    return _checked(value, key, _ANGLE)


class _Integer:
    """An integer within low..high."""

    def __init__(self, low: int, high: int):
        self.low, self.high = low, high

    def __call__(self, value: Any, key: str) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise _Bad(f"{key} must be an integer, got {_describe(value)}")
        if not self.low <= value <= self.high:
            raise _Bad(f"{key} must be within {self.low}..{self.high}, got {brief_repr(value)}")
        return value


class _Choice:
    """One of the allowed values (the closest named in the message)."""

    def __init__(self, *allowed: Any):
        self.allowed = allowed

    def __call__(self, value: Any, key: str) -> Any:
        allowed = self.allowed
        if isinstance(value, bool) or value not in allowed:
            close = difflib.get_close_matches(str(value), [str(a) for a in allowed], n=1)
            hint = f" (did you mean {close[0]}?)" if close and isinstance(value, str) else ""
            raise _Bad(f"{key} must be one of {', '.join(str(a) for a in allowed)}; got {brief_repr(value)}{hint}")
        return allowed[allowed.index(value)]   # 1e6 is the baud rate 1000000, an int


def _port(value: Any, key: str) -> str:
    if not isinstance(value, str) or not _PORT_RE.match(value):
        hint = " (did you mean sim?)" if isinstance(value, str) and value.strip().lower() == "sim" else ""
        raise _Bad(f"{key} {brief_repr(value)} is not a port{hint}: expected {PORT_GRAMMAR}")
    return value


def _protocol(value: Any, key: str) -> float:
    number = _number(value, key)
    if number != 2.0:
        raise _Bad(f"{key} must be 2.0 (only Dynamixel Protocol 2.0 is supported), got {_shown(value)}")
    return number


def _watchdog(value: Any, key: str) -> int:
    ms = _Integer(0, WATCHDOG_MAX_MS)(value, key)
    if ms % WATCHDOG_UNIT_MS:
        raise _Bad(f"{key} must be 0 or a multiple of {WATCHDOG_UNIT_MS} ms (the register's unit), got {ms}")
    return ms


def _model(value: Any, key: str) -> str:
    known = supported_models()
    if not isinstance(value, str) or value not in known:
        close = difflib.get_close_matches(str(value).upper(), known, n=1)
        hint = f" (did you mean {close[0]}?)" if close else ""
        raise _Bad(f"{key}: unknown servo model {brief_repr(value)}{hint}; known models: {', '.join(known)}")
    return value


_SCHEMA: dict[str, dict[str, Callable[[Any, str], Any]]] = {
    "bus": {
        "port": _port,
        "baud_rate": _Choice(*BAUD_RATES),
        "protocol": _protocol,
        "watchdog_ms": _watchdog,
        "retries": _Integer(0, 10),
        "max_consecutive_failures": _Integer(1, 1000),
    },
    "motion": {
        "control_rate_hz": _Within(MIN_RATE_HZ, MAX_RATE_HZ, "Hz"),
        "speed_dps": _Within(MIN_SPEED_DPS, math.inf, "deg/s"),          # <= the slowest joint's limit: below
        "accel_dps2": _Within(MIN_ACCEL_DPS2, MAX_ACCEL_DPS2, "deg/s^2", allow_inf=True),
        "jerk_dps3": _OrNull(_Within(MIN_JERK_DPS3, MAX_JERK_DPS3, "deg/s^3")),
        "approach_speed_dps": _Within(MIN_SPEED_DPS, math.inf, "deg/s"),
        "settle_tolerance_deg": _Within(0.0, MAX_SETTLE_TOLERANCE_DEG, "deg"),   # and >= a tick: below
        "settle_timeout_s": _Within(MIN_SETTLE_TIMEOUT_S, MAX_SETTLE_TIMEOUT_S, "s"),
        "following_tolerance_deg": _Within(0.5, 360.0, "deg"),
        "following_timeout_s": _Within(0.01, 10.0, "s"),
    },
    "joint": {
        "servo_id": _Integer(0, MAX_SERVO_ID),
        "model": _model,
        "zero_offset_ticks": _Integer(-(1 << 31), (1 << 31) - 1),
        "direction": _Choice(1, -1),
        "min_deg": _angle,
        "max_deg": _angle,
        "max_velocity_dps": _Within(MIN_SPEED_DPS, MAX_SPEED_DPS, "deg/s"),
        "max_accel_dps2": _Within(MIN_ACCEL_DPS2, MAX_ACCEL_DPS2, "deg/s^2"),
        "on_exit": _Choice("hold", "torque_off"),
    },
}
_JOINTS = ("pan", "tilt")
_TOP = ("bus", "motion", "joints")

# ----------------------------------------------------------------------------- YAML walking


class _Located(dict):
    """A mapping's values by key, with the line (1-based) of each key and of the mapping."""

    def __init__(self, line: int):
        super().__init__()
        self.line = line
        self.lines: dict[str, int] = {}


class _Reader:
    def __init__(self, path: str):
        self.path = path

    def error(self, message: str, line: int | None) -> ConfigError:
        return ConfigError(message, self.path, line)

    def mapping(self, node: Node, where: str, allowed: tuple[str, ...]) -> _Located:
        """A mapping node -> _Located of raw child nodes; merge keys applied, unknown / duplicate keys
        rejected."""
        line = node.start_mark.line + 1
        if not isinstance(node, MappingNode):
            raise self.error(f"{where} must be a mapping of keys to values, got {self._kind(node)}", line)
        try:
            entries = yaml_reader.merged_entries(node, "the file" if where == "file" else where)
        except yaml_reader.DuplicateKeyError as err:
            name = f"{where}.{err.key}" if where != "file" else err.key
            raise self.error(f"duplicate key {name} (first given at line {err.first_line})", err.line) from None
        except yaml_reader.YamlError as err:
            raise self.error(err.message, err.line) from None
        result = _Located(line)
        for key, (key_node, value_node) in entries.items():
            key_line = key_node.start_mark.line + 1
            if key not in allowed:
                name = f"{where}.{key}" if where != "file" else key
                close = difflib.get_close_matches(key, allowed, n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                raise self.error(f"unknown key {brief_repr(name)}{hint} (known keys: {', '.join(allowed)})", key_line)
            result[key] = value_node
            result.lines[key] = key_line
        return result

    def scalar(self, node: Node, name: str) -> Any:
        if not isinstance(node, ScalarNode):
            raise self.error(f"{name} must be a single value, got {self._kind(node)}",
                             node.start_mark.line + 1)
        try:
            value = yaml_reader.scalar_value(node)
        except yaml_reader.YamlError as err:
            raise self.error(f"{name}: {err.message}", err.line) from None
        return _QuotedText(value) if yaml_reader.is_quoted(node) and isinstance(value, str) else value

    @staticmethod
    def is_empty(node: Node | None) -> bool:
        """A section with nothing under it (every key commented out) or `null`: all defaults."""
        return node is None or (isinstance(node, ScalarNode) and node.tag == yaml_reader.NULL)

    @staticmethod
    def _kind(node: Node) -> str:
        if isinstance(node, MappingNode):
            return "a mapping"
        if isinstance(node, SequenceNode):
            return "a list"
        return brief_repr(node.value) if node.value != "" else "nothing"


def _parse(text: str | bytes, path: str) -> HeadConfig:
    reader = _Reader(path)
    try:
        root = yaml_reader.compose(text, LIMITS)
    except yaml_reader.YamlError as err:
        raise ConfigError(err.message, path, err.line) from None
    if root is None:  # an empty file: every key takes its default
        return dataclasses.replace(DEFAULT_HEAD, source=path)
    top = reader.mapping(root, "file", _TOP)

    def section(node, where, schema, defaults):
        values, lines = {}, {}
        if not reader.is_empty(node):
            located = reader.mapping(node, where, tuple(schema))
            for key, value_node in located.items():
                raw = reader.scalar(value_node, f"{where}.{key}")
                try:
                    values[key] = _plain(schema[key](raw, f"{where}.{key}"))
                except _Bad as bad:
                    raise reader.error(str(bad), located.lines[key]) from None
                lines[key] = located.lines[key]
            lines["_"] = located.line
        merged = {f.name: getattr(defaults, f.name) for f in dataclasses.fields(defaults)}
        merged.update(values)
        return merged, lines

    bus, bus_lines = section(top.get("bus"), "bus", _SCHEMA["bus"], DEFAULT_HEAD.bus)
    motion, motion_lines = section(top.get("motion"), "motion", _SCHEMA["motion"], DEFAULT_HEAD.motion)
    joint_nodes = {} if reader.is_empty(top.get("joints")) else reader.mapping(top["joints"], "joints", _JOINTS)
    joints, joint_lines = {}, {}
    for name in _JOINTS:
        joints[name], joint_lines[name] = section(joint_nodes.get(name), f"joints.{name}",
                                                  _SCHEMA["joint"], getattr(DEFAULT_HEAD, name))
    top_line = top.lines.get("joints", 1)

    def line_of(joint: str, *keys: str) -> int:
        for key in keys:
            if key in joint_lines[joint]:
                return joint_lines[joint][key]
        return joint_lines[joint].get("_", top_line)

    # Cross-field checks, each at the line most likely to be the mistake.
    for name in _JOINTS:
        j = joints[name]
        if j["min_deg"] > j["max_deg"]:
            raise reader.error(f"joints.{name}: min_deg {j['min_deg']:g} is above max_deg {j['max_deg']:g}",
                               line_of(name, "min_deg", "max_deg"))
        units = JointUnits(j["model"], j["zero_offset_ticks"], j["direction"], j["min_deg"], j["max_deg"])
        model = units.model
        if not model.min_ticks <= j["zero_offset_ticks"] <= model.max_ticks:
            raise reader.error(f"joints.{name}.zero_offset_ticks {j['zero_offset_ticks']} is outside the "
                               f"{model.model_name} position range {model.min_ticks}..{model.max_ticks}",
                               line_of(name, "zero_offset_ticks"))
        for key in ("min_deg", "max_deg"):
            problem = units.range_error(j[key])
            if problem:
                raise reader.error(f"joints.{name}.{key}: {problem}", line_of(name, key, "zero_offset_ticks"))
        tick_deg = 1.0 / model.ticks_per_deg
        if motion["settle_tolerance_deg"] < tick_deg:
            raise reader.error(f"motion.settle_tolerance_deg {motion['settle_tolerance_deg']:g} deg is finer than "
                               f"one encoder tick of the {name} servo ({model.model_name}: {tick_deg:.3f} deg); "
                               "no move could ever settle", motion_lines.get("settle_tolerance_deg")
                               or line_of(name, "model"))
    pan_id, tilt_id = joints["pan"]["servo_id"], joints["tilt"]["servo_id"]
    if pan_id == tilt_id:
        raise reader.error(f"joints.tilt.servo_id {tilt_id} is already used by pan (line "
                           f"{line_of('pan', 'servo_id')}); each joint needs its own servo ID",
                           line_of("tilt", "servo_id"))
    if motion["jerk_dps3"] is not None and math.isinf(motion["accel_dps2"]):
        # S-curve ramps shape the acceleration up to a finite limit: every move would be refused
        accel_line = motion_lines.get("accel_dps2")
        raise reader.error(f"motion.jerk_dps3 {motion['jerk_dps3']:g} needs a finite motion.accel_dps2 "
                           f"(line {accel_line} gives .inf); give an acceleration or remove the jerk",
                           motion_lines.get("jerk_dps3"))
    slowest = min(_JOINTS, key=lambda n: joints[n]["max_velocity_dps"])
    for key in ("speed_dps", "approach_speed_dps"):
        limit = joints[slowest]["max_velocity_dps"]
        if motion[key] > limit:
            line = motion_lines.get(key) or line_of(slowest, "max_velocity_dps")
            given = joint_lines[slowest].get("max_velocity_dps")
            origin = f"line {given}" if given else "its default"
            raise reader.error(f"motion.{key} {motion[key]:g} deg/s is above the {slowest} joint's "
                               f"max_velocity_dps {limit:g} ({origin})", line)

    return HeadConfig(
        bus=BusConfig(**bus),
        motion=MotionConfig(**motion),
        pan=JointConfig(name="pan", **{k: v for k, v in joints["pan"].items() if k != "name"}),
        tilt=JointConfig(name="tilt", **{k: v for k, v in joints["tilt"].items() if k != "name"}),
        source=path,
        key_lines=tuple((f"{section}.{key}", line)
                        for section, lines in (("bus", bus_lines), ("motion", motion_lines),
                                               ("joints.pan", joint_lines["pan"]),
                                               ("joints.tilt", joint_lines["tilt"]))
                        for key, line in lines.items() if key != "_"),
    )
