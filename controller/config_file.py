"""Read a head configuration YAML file into a validated `HeadConfig`.

The file is composed (not loaded) with PyYAML's SafeLoader, so every value keeps its line and each
problem is reported as `ConfigError("file:line: message")`: unknown keys (with the closest known
key), duplicate keys, wrong types, impossible values (min > max, an ID used twice, a default speed
above a joint's limit, limits outside the servo's position range), unknown servo models (listing
the known ones) and port strings that are no port. Omitted keys take the defaults of
`config.DEFAULT_HEAD`; the packaged `config/pantilt.yaml` documents each key.
"""
from __future__ import annotations

import dataclasses
import difflib
import math
import re
from importlib.resources import files
from typing import Any, Callable

import yaml

from ..drivers.control_table import supported_models
from ..drivers.units import JointUnits
from .config import (DEFAULT_HEAD, MAX_RATE_HZ, MIN_ACCEL_DPS2, MIN_JERK_DPS3, MIN_RATE_HZ, MIN_SPEED_DPS,
                     BusConfig, HeadConfig, JointConfig, MotionConfig)
from .errors import ConfigError

BAUD_RATES = (9600, 57600, 115200, 1_000_000, 2_000_000, 3_000_000, 4_000_000)
WATCHDOG_UNIT_MS = 20         # Bus Watchdog register unit (e-Manual)
WATCHDOG_MAX_MS = 127 * WATCHDOG_UNIT_MS
MAX_SERVO_ID = 252            # 253.. are reserved, 254 is broadcast
PORT_GRAMMAR = "`sim`, a device path such as /dev/ttyUSB0 or /dev/serial/by-id/..., a pty path, or COM3"
_PORT_RE = re.compile(r"^(sim|/[^\s\x00]+|COM[1-9][0-9]*)$")


def load_default_config() -> HeadConfig:
    """The packaged default head (`pantilt.config/pantilt.yaml`)."""
    resource = files("pantilt.config") / "pantilt.yaml"
    return _parse(resource.read_text(encoding="utf-8"), str(resource))


def load_config(path: str) -> HeadConfig:
    """Read and validate the head configuration at `path` (ConfigError naming the file on failure)."""
    try:
        with open(path, encoding="utf-8") as handle:
            text = handle.read()
    except FileNotFoundError:
        raise ConfigError("configuration file not found", str(path)) from None
    except IsADirectoryError:
        raise ConfigError("is a directory, not a configuration file", str(path)) from None
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"cannot read configuration file: {err}", str(path)) from err
    return _parse(text, str(path))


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
        return f"str {str(value)!r}"
    return f"{type(value).__name__} {value!r}"


def _number(value: Any, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise _Bad(f"{key} must be a number, got {_describe(value)}")
    if isinstance(value, _QuotedText):
        raise _Bad(f"{key} must be a number, got the quoted text {str(value)!r}; write it without quotes")
    if isinstance(value, str):  # 1e3 and inf are strings to YAML 1.1 but clearly numbers
        try:
            value = float(value)
        except ValueError:
            raise _Bad(f"{key} must be a number, got {value!r}") from None
    if math.isnan(value):
        raise _Bad(f"{key} must be a number, got NaN")
    return float(value)


def _plain(value: Any) -> Any:
    return str(value) if isinstance(value, _QuotedText) else value


def _positive(value: Any, key: str) -> float:
    number = _number(value, key)
    if not (math.isfinite(number) and number > 0):
        raise _Bad(f"{key} must be a finite number > 0, got {value!r}")
    return number


def _positive_or_inf(value: Any, key: str) -> float:
    number = _number(value, key)
    if not number > 0:
        raise _Bad(f"{key} must be > 0 (or .inf), got {value!r}")
    return number


def _within(low: float, high: float, unit: str, *, allow_inf: bool = False) -> Callable[[Any, str], float]:
    """A number > 0 in low..high (or .inf with `allow_inf`): config.py's bounds, the same as for
    the command-line flags and the sequence files."""
    def check(value: Any, key: str) -> float:
        number = _positive_or_inf(value, key) if allow_inf else _positive(value, key)
        if number < low:
            raise _Bad(f"{key} must be at least {low:g} {unit}" + (" (or .inf)" if allow_inf else "")
                       + f", got {value!r}")
        if number > high:
            raise _Bad(f"{key} must be at most {high:g} {unit}, got {value!r}")
        return number
    return check


def _or_null(check: Callable[[Any, str], float]) -> Callable[[Any, str], float | None]:
    return lambda value, key: None if value is None else check(value, key)


def _finite(value: Any, key: str) -> float:
    number = _number(value, key)
    if not math.isfinite(number):
        raise _Bad(f"{key} must be a finite number, got {value!r}")
    return number


def _integer(low: int, high: int) -> Callable[[Any, str], int]:
    def check(value: Any, key: str) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise _Bad(f"{key} must be an integer, got {_describe(value)}")
        if not low <= value <= high:
            raise _Bad(f"{key} must be within {low}..{high}, got {value}")
        return value
    return check


def _choice(*allowed: Any) -> Callable[[Any, str], Any]:
    def check(value: Any, key: str) -> Any:
        if isinstance(value, bool) or value not in allowed:
            close = difflib.get_close_matches(str(value), [str(a) for a in allowed], n=1)
            hint = f" (did you mean {close[0]}?)" if close and isinstance(value, str) else ""
            raise _Bad(f"{key} must be one of {', '.join(str(a) for a in allowed)}; got {value!r}{hint}")
        return value
    return check


def _port(value: Any, key: str) -> str:
    if not isinstance(value, str) or not _PORT_RE.match(value):
        hint = " (did you mean sim?)" if isinstance(value, str) and value.strip().lower() == "sim" else ""
        raise _Bad(f"{key} {value!r} is not a port{hint}: expected {PORT_GRAMMAR}")
    return value


def _protocol(value: Any, key: str) -> float:
    number = _number(value, key)
    if number != 2.0:
        raise _Bad(f"{key} must be 2.0 (only Dynamixel Protocol 2.0 is supported), got {value!r}")
    return number


def _watchdog(value: Any, key: str) -> int:
    ms = _integer(0, WATCHDOG_MAX_MS)(value, key)
    if ms % WATCHDOG_UNIT_MS:
        raise _Bad(f"{key} must be 0 or a multiple of {WATCHDOG_UNIT_MS} ms (the register's unit), got {ms}")
    return ms


def _model(value: Any, key: str) -> str:
    known = supported_models()
    if not isinstance(value, str) or value not in known:
        close = difflib.get_close_matches(str(value).upper(), known, n=1)
        hint = f" (did you mean {close[0]}?)" if close else ""
        raise _Bad(f"{key}: unknown servo model {value!r}{hint}; known models: {', '.join(known)}")
    return value


_SCHEMA: dict[str, dict[str, Callable[[Any, str], Any]]] = {
    "bus": {
        "port": _port,
        "baud_rate": _choice(*BAUD_RATES),
        "protocol": _protocol,
        "watchdog_ms": _watchdog,
        "retries": _integer(0, 10),
        "max_consecutive_failures": _integer(1, 1000),
    },
    "motion": {
        "control_rate_hz": _within(MIN_RATE_HZ, MAX_RATE_HZ, "Hz"),
        "speed_dps": _within(MIN_SPEED_DPS, math.inf, "deg/s"),
        "accel_dps2": _within(MIN_ACCEL_DPS2, math.inf, "deg/s^2", allow_inf=True),
        "jerk_dps3": _or_null(_within(MIN_JERK_DPS3, math.inf, "deg/s^3")),
        "approach_speed_dps": _within(MIN_SPEED_DPS, math.inf, "deg/s"),
        "settle_tolerance_deg": _positive,
        "settle_timeout_s": _positive,
        "following_tolerance_deg": _within(0.5, 360.0, "deg"),
        "following_timeout_s": _within(0.01, 10.0, "s"),
    },
    "joint": {
        "servo_id": _integer(0, MAX_SERVO_ID),
        "model": _model,
        "zero_offset_ticks": _integer(-(1 << 31), (1 << 31) - 1),
        "direction": _choice(1, -1),
        "min_deg": _finite,
        "max_deg": _finite,
        "max_velocity_dps": _positive,
        "max_accel_dps2": _positive,
        "on_exit": _choice("hold", "torque_off"),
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
        self._constructor = yaml.SafeLoader("")

    def error(self, message: str, line: int | None) -> ConfigError:
        return ConfigError(message, self.path, line)

    def mapping(self, node: yaml.Node, where: str, allowed: tuple[str, ...]) -> _Located:
        """A mapping node -> _Located of raw child nodes; unknown / duplicate keys rejected."""
        line = node.start_mark.line + 1
        if not isinstance(node, yaml.MappingNode):
            raise self.error(f"{where} must be a mapping of keys to values, got {self._kind(node)}", line)
        result = _Located(line)
        for key_node, value_node in node.value:
            key_line = key_node.start_mark.line + 1
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else None
            if not isinstance(key, str):
                raise self.error(f"{where}: keys must be plain names", key_line)
            name = f"{where}.{key}" if where != "file" else key
            if key in result:
                raise self.error(f"duplicate key {name} (first given at line {result.lines[key]})", key_line)
            if key not in allowed:
                close = difflib.get_close_matches(key, allowed, n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                raise self.error(f"unknown key {name!r}{hint} (known keys: {', '.join(allowed)})", key_line)
            result[key] = value_node
            result.lines[key] = key_line
        return result

    def scalar(self, node: yaml.Node, name: str) -> Any:
        if not isinstance(node, yaml.ScalarNode):
            raise self.error(f"{name} must be a single value, got {self._kind(node)}",
                             node.start_mark.line + 1)
        value = self._constructor.construct_object(node)
        return _QuotedText(value) if node.style in ("'", '"') and isinstance(value, str) else value

    @staticmethod
    def is_empty(node: yaml.Node | None) -> bool:
        """A section with nothing under it (every key commented out) or `null`: all defaults."""
        return node is None or (isinstance(node, yaml.ScalarNode) and node.tag == "tag:yaml.org,2002:null")

    @staticmethod
    def _kind(node: yaml.Node) -> str:
        if isinstance(node, yaml.MappingNode):
            return "a mapping"
        if isinstance(node, yaml.SequenceNode):
            return "a list"
        return f"{node.value!r}" if node.value != "" else "nothing"


def _parse(text: str, path: str) -> HeadConfig:
    reader = _Reader(path)
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None) or getattr(err, "context_mark", None)
        problem = getattr(err, "problem", None) or str(err)
        raise ConfigError(f"not valid YAML: {problem}", path, mark.line + 1 if mark else None) from None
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
