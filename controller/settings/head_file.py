"""Read a head configuration YAML file into a validated `HeadConfig`.

The file is read by `yaml_reader` (shared with the sequence files: size, nesting and alias limits,
YAML 1.2 core-schema scalars, anchors and merge keys) into nodes, so every value keeps its line and
each problem is reported as `ConfigError("file:line: message")`: unknown keys (with the closest known
key), duplicate keys, wrong types, numbers outside their bounds (model.py; the keys and their checks are
head_keys.py's), impossible values
(min > max, an ID used twice, a default speed above a joint's limit, limits outside the servo's
position range, a settle tolerance finer than one encoder tick), unknown servo models (listing the
known ones) and port strings that are no port. Omitted keys take the defaults of
`config.DEFAULT_HEAD`; the packaged `config/pantilt.yaml` documents each key.
"""
from __future__ import annotations

import dataclasses
import difflib
import math
from importlib.resources import files
from typing import Any

from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from pantilt.drivers.units import JointUnits

from ..errors import ConfigError
from ..safe_text import brief_repr
from . import yaml_reader
from .head_keys import (  # noqa: F401 - re-exported
    BAUD_RATES,
    JOINTS,
    MOUNT,
    PORT_GRAMMAR,
    SCHEMA,
    TOP,
    WATCHDOG_UNIT_MS,
    BadValue,
    QuotedText,
    head_name,
    mount_angle,
    mount_coordinate,
    plain,
)
from .model import DEFAULT_HEAD, BusConfig, HeadConfig, JointConfig, MotionConfig, MountConfig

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
        return QuotedText(value) if yaml_reader.is_quoted(node) and isinstance(value, str) else value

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
    top = reader.mapping(root, "file", TOP)
    bus, bus_lines = _section(reader, top.get("bus"), "bus", SCHEMA["bus"], DEFAULT_HEAD.bus)
    motion, motion_lines = _section(reader, top.get("motion"), "motion", SCHEMA["motion"], DEFAULT_HEAD.motion)
    joint_nodes = {} if reader.is_empty(top.get("joints")) else reader.mapping(top["joints"], "joints", JOINTS)
    joints, joint_lines = {}, {}
    for name in JOINTS:
        joints[name], joint_lines[name] = _section(reader, joint_nodes.get(name), f"joints.{name}",
                                                   SCHEMA["joint"], getattr(DEFAULT_HEAD, name))
    lines = _JointLines(joint_lines, top.lines.get("joints", 1))
    # Cross-field checks, each at the line most likely to be the mistake.
    for name in JOINTS:
        _check_joint(reader, name, joints[name], motion, motion_lines, lines)
    _check_across(reader, joints, motion, motion_lines, lines)
    network_name: str | None = None
    if not reader.is_empty(top.get("name")):
        try:
            network_name = head_name(reader.scalar(top["name"], "name"), "name")
        except BadValue as bad:
            raise reader.error(str(bad), top.lines["name"]) from None
    mount = _mount(reader, top.get("mount"))
    return HeadConfig(
        name=network_name,
        mount=mount,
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


def _mount(reader: _Reader, node) -> MountConfig:
    """`mount: {position_m: [x, y, z], yaw_deg, pitch_deg, roll_deg}`; omitted: the origin, level."""
    if reader.is_empty(node):
        return MountConfig()
    located = reader.mapping(node, "mount", MOUNT)
    values: dict[str, Any] = {}
    for key, value_node in located.items():
        line = located.lines[key]
        try:
            if key == "position_m":
                if not isinstance(value_node, SequenceNode) or len(value_node.value) != 3:
                    raise BadValue("mount.position_m must be a list of three numbers [x, y, z] in metres, got "
                                   + (f"{len(value_node.value)} items" if isinstance(value_node, SequenceNode)
                                      else reader._kind(value_node)))
                values[key] = tuple(mount_coordinate(reader.scalar(item, f"mount.position_m[{i}]"),
                                                     f"mount.position_m[{i}]")
                                    for i, item in enumerate(value_node.value))
            else:
                values[key] = mount_angle(reader.scalar(value_node, f"mount.{key}"), f"mount.{key}")
        except BadValue as bad:
            raise reader.error(str(bad), line) from None
    return MountConfig(**values)


def _section(reader: _Reader, node, where: str, schema, defaults) -> tuple[dict, dict]:
    """(values: the defaults with the section's keys applied, lines: each given key's line; "_" the
    section's own)."""
    values, lines = {}, {}
    if not reader.is_empty(node):
        located = reader.mapping(node, where, tuple(schema))
        for key, value_node in located.items():
            raw = reader.scalar(value_node, f"{where}.{key}")
            try:
                values[key] = plain(schema[key](raw, f"{where}.{key}"))
            except BadValue as bad:
                raise reader.error(str(bad), located.lines[key]) from None
            lines[key] = located.lines[key]
        lines["_"] = located.line
    merged = {f.name: getattr(defaults, f.name) for f in dataclasses.fields(defaults)}
    merged.update(values)
    return merged, lines


class _JointLines:
    """The line of a joint's key: the first of `keys` given, else the joint's section, else `joints:`."""

    def __init__(self, joint_lines: dict[str, dict], top_line: int):
        self.joint_lines, self.top_line = joint_lines, top_line

    def __call__(self, joint: str, *keys: str) -> int:
        for key in keys:
            if key in self.joint_lines[joint]:
                return self.joint_lines[joint][key]
        return self.joint_lines[joint].get("_", self.top_line)

    def given(self, joint: str, key: str) -> int | None:
        return self.joint_lines[joint].get(key)


def _check_joint(reader: _Reader, name: str, j: dict, motion: dict, motion_lines: dict,
                 line_of: _JointLines) -> None:
    """One joint's limits against its servo model's position range and encoder resolution."""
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


def _check_across(reader: _Reader, joints: dict, motion: dict, motion_lines: dict, line_of: _JointLines) -> None:
    """Checks across sections: one servo ID per joint, a jerk with a finite accel, default speeds
    within the slowest joint's limit."""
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
    slowest = min(JOINTS, key=lambda n: joints[n]["max_velocity_dps"])
    for key in ("speed_dps", "approach_speed_dps"):
        limit = joints[slowest]["max_velocity_dps"]
        if motion[key] > limit:
            line = motion_lines.get(key) or line_of(slowest, "max_velocity_dps")
            given = line_of.given(slowest, "max_velocity_dps")
            origin = f"line {given}" if given else "its default"
            raise reader.error(f"motion.{key} {motion[key]:g} deg/s is above the {slowest} joint's "
                               f"max_velocity_dps {limit:g} ({origin})", line)
