"""Reading and validating YAML motion-sequence files (the format is documented in docs/sequences.md).

The file is read by `yaml_reader` (the reader every pantilt file shares: size, nesting and alias
expansion limits, YAML 1.2 core-schema scalars) into nodes rather than Python objects, so that every
value keeps its position: each mistake is reported as a `SequenceError` saying
`file:line:column: what is wrong` (1-based line and column). Names from the file (`name:`, pose
names) are kept with their control characters escaped (`safe_text`), so they can be shown anywhere. This module
checks everything that does not depend on a head (the result: model.py's types): keys, types, ranges,
pose names, quaternion norms.
The joint limits, relative moves and reachability are checked by `sequence.py` when it plans the
timeline against a `HeadConfig`, still before anything moves.

Angles are degrees, times seconds, speeds deg/s, accelerations deg/s^2, jerks deg/s^3, rates Hz.
"""
from __future__ import annotations

import difflib
import math
import os
from typing import Any

from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from ..errors import SequenceError, UsageError
from ..motion.targets import (  # noqa: F401 - QUAT_NORM_TOLERANCE: re-exported, the reader's name for it
    GREAT_CIRCLE,
    PATH_KINDS,
    QUAT_NORM_TOLERANCE,
    JointTarget,
    LookAtTarget,
    QuatTarget,
    RelativeTarget,
)
from ..safe_text import brief_repr, printable
from ..settings import numbers, yaml_reader
from ..settings.model import (  # noqa: F401 - MAX_DURATION_S: the reader's name for the one cap
    MAX_ACCEL_DPS2,
    MAX_DURATION_S,
    MAX_JERK_DPS3,
    MAX_RATE_HZ,
    MIN_ACCEL_DPS2,
    MIN_JERK_DPS3,
    MIN_RATE_HZ,
    MIN_SPEED_DPS,
)
from .model import MoveStep, Pose, RepeatStep, SequenceFile, Step, WaitStep, Where, check_speed_limits  # noqa: F401 - re-exported
from .track_step import read_track_step

TOP_KEYS = ("name", "description", "config", "speed", "accel", "jerk", "path", "rate", "loop", "poses", "steps")
MOVE_KEYS = ("move", "name", "speed", "accel", "jerk", "path", "duration")
THROUGH_KEYS = ("through", "name", "speed", "accel", "jerk", "duration")
WAIT_KEYS = ("wait", "name")
REPEAT_KEYS = ("repeat", "steps", "name")
TARGET_KEYS = ("pan", "tilt", "quat", "look_at", "by")
RELATIVE_KEYS = ("pan", "tilt")
STEP_KINDS = ("move", "through", "wait", "repeat", "track")
TRACK_KEYS = ("track", "for", "name")

# A sequence of MAX_EXPANDED_STEPS (sequence.py) moves written out is ~3 MB and ~700,000 values.
LIMITS = yaml_reader.Limits(max_bytes=8 * yaml_reader.MIB, max_depth=64, max_nodes=1_000_000)


def load_sequence(path: str) -> SequenceFile:
    """Read and validate the sequence file at `path`; SequenceError (file:line:column) on any mistake."""
    try:
        data = yaml_reader.read_file(path, LIMITS, "sequence file")
    except yaml_reader.YamlError as err:
        raise SequenceError(err.message, path) from None
    except OSError as err:
        raise SequenceError(f"cannot read the sequence file: {err.strerror or err}", path) from err
    return load_sequence_text(data, path)


def load_sequence_text(text: str | bytes, path: str = "<sequence>") -> SequenceFile:
    """Validate a sequence given as text; `path` names it in errors and anchors `config:`."""
    try:
        root = yaml_reader.compose(text, LIMITS)
    except yaml_reader.YamlError as err:
        raise SequenceError(err.message, path, err.line, err.column) from None
    if root is None:
        raise SequenceError("the file is empty; a sequence needs at least `steps:`", path, 1, 1)
    return _Reader(path).sequence(root)


def _where(path: str, node: Node) -> Where:
    return Where(path, node.start_mark.line + 1, node.start_mark.column + 1)


_quote = yaml_reader.quote


def _unknown_key_message(key: str, allowed: tuple[str, ...], what: str) -> str:
    close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
    hint = f"; did you mean `{close[0]}`?" if close else f"; expected one of {', '.join(allowed)}"
    return f"unknown key {_quote(key)} in {what}{hint}"


def _describe(value) -> str:
    if value is None:
        return "nothing (null)"
    if isinstance(value, bool):
        return f"a boolean ({str(value).lower()})"
    if isinstance(value, str):
        return f"the text {brief_repr(value)}"
    if isinstance(value, (int, float)):
        return f"the number {value!r}"
    return f"a {type(value).__name__} ({value!s})"


class _Reader:
    """Walks the node tree of one file. Keeps the path of mappings being read to refuse recursive
    aliases (`&a [*a]`), which would otherwise never end."""

    def __init__(self, path: str):
        self.path = path
        self.poses: dict[str, Pose] = {}
        self.pose_nodes: dict[str, Node] = {}
        self._active: set[int] = set()

    def where(self, node: Node) -> Where:
        return _where(self.path, node)

    def fail(self, node: Node, message: str) -> SequenceError:
        return self.where(node).error(message)

    # --- generic node readers -------------------------------------------------------------------
    def mapping(self, node: Node, what: str, allowed: tuple[str, ...]) -> dict[str, tuple[Node, Node]]:
        """key -> (key node, value node); refuses non-mappings, non-text keys, duplicates, unknown keys.
        YAML merge keys (`<<: *defaults`) are honoured; the mapping's own keys win over merged ones."""
        if not isinstance(node, MappingNode):
            raise self.fail(node, f"{what} must be a mapping (key: value), got {self.kind(node)}")
        if id(node) in self._active:
            raise self.fail(node, f"{what} refers to itself through an alias")
        try:
            entries = yaml_reader.merged_entries(node, what)
        except yaml_reader.YamlError as err:
            raise SequenceError(err.message, self.path, err.line, err.column) from None
        for key, (key_node, _) in entries.items():
            if key not in allowed:
                raise self.fail(key_node, _unknown_key_message(key, allowed, what))
        return entries

    def key(self, key_node: Node, what: str) -> str:
        value = self.scalar(key_node) if isinstance(key_node, ScalarNode) else None
        if not isinstance(value, str):
            raise self.fail(key_node, f"keys in {what} must be names, got {self.kind(key_node)}")
        return value

    def kind(self, node: Node) -> str:
        if isinstance(node, MappingNode):
            return "a mapping"
        if isinstance(node, SequenceNode):
            return "a list"
        try:
            return _describe(self.scalar(node))
        except SequenceError:
            return "an unreadable value"

    def scalar(self, node: Node):
        if not isinstance(node, ScalarNode):
            raise self.fail(node, f"expected a single value, got {self.kind(node)}")
        try:
            return yaml_reader.scalar_value(node)
        except yaml_reader.YamlError as err:
            raise self.fail(node, f"cannot read this value: {err.message}") from None

    def number(self, node: Node, what: str, *, allow_inf: bool = False) -> float:
        value = self.scalar(node) if isinstance(node, ScalarNode) else None
        if isinstance(value, str) and allow_inf and value.strip().lower() in ("inf", "infinity", "+inf"):
            return math.inf   # as written before .inf was required (docs/sequences.md)
        if isinstance(value, str) and isinstance(node, ScalarNode) and not yaml_reader.is_quoted(node):
            problem = yaml_reader.number_form_problem(value)
            if problem:
                raise self.fail(node, f"{what} must be a decimal number: {problem}")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(node, f"{what} must be a number, got {self.kind(node)}")
        try:
            number = float(value)
        except OverflowError:
            raise self.fail(node, f"{what} is too large a number") from None
        return self.checked(node, what, number, numbers.ANY_NUMBER if allow_inf else numbers.FINITE)

    def checked(self, node: Node, what: str, number: float, rule: numbers.Rule) -> float:
        """`number` when it keeps `rule` (settings/numbers.py), else the error at `node`."""
        problem = rule.problem(number)
        if problem is not None:
            raise self.fail(node, numbers.sequence_words(problem, rule, what, number))
        return number

    def positive(self, node: Node, what: str, unit: str, *, allow_inf: bool = False,
                 minimum: float = 0.0, maximum: float = math.inf) -> float:
        """A number > 0; with `minimum`/`maximum`, within them (absurd values would plan for days)."""
        value = self.number(node, what, allow_inf=allow_inf)
        return self.checked(node, what, value, numbers.positive_within(minimum, maximum, unit, allow_inf=allow_inf))

    def text(self, node: Node, what: str) -> str:
        value = self.scalar(node) if isinstance(node, ScalarNode) else None
        if not isinstance(value, str):
            raise self.fail(node, f"{what} must be text, got {self.kind(node)}")
        return value

    def name(self, keys: dict[str, tuple[Node, Node]]) -> str | None:
        if "name" not in keys:
            return None
        value_node = keys["name"][1]
        value = self.scalar(value_node)
        if isinstance(value, bool) or value is None or not isinstance(value, (str, int, float)):
            raise self.fail(value_node, f"a step name must be text, got {self.kind(value_node)}")
        return printable(str(value))

    def vector(self, node: Node, what: str, length: int) -> tuple[float, ...]:
        if not isinstance(node, SequenceNode):
            raise self.fail(node, f"{what} must be a list of {length} numbers, got {self.kind(node)}")
        if len(node.value) != length:
            raise self.fail(node, f"{what} must have {length} numbers, got {len(node.value)}")
        return tuple(self.number(item, f"{what}[{i}]") for i, item in enumerate(node.value))

    # --- the document -------------------------------------------------------------------------
    def sequence(self, root: Node) -> SequenceFile:
        if not isinstance(root, MappingNode):
            raise self.fail(root, f"a sequence file must be a mapping with `steps:`, got {self.kind(root)}")
        keys = self.mapping(root, "the sequence file", TOP_KEYS)
        settings = self.motion_settings(keys, "")
        rate_hz = None
        if "rate" in keys:
            node = keys["rate"][1]
            rate_hz = self.positive(node, "rate", "Hz", minimum=MIN_RATE_HZ)
            if rate_hz > MAX_RATE_HZ:
                raise self.fail(node, f"rate {rate_hz:g} Hz is above {MAX_RATE_HZ:g} Hz")
        loop_forever, loop_count = self.loop(keys.get("loop"))
        config_path = None
        if "config" in keys:
            node = keys["config"][1]
            config_path = self.text(node, "config")
            if not config_path:
                raise self.fail(node, "config must name a head configuration file")
            base = os.path.dirname(self.path) if self.path and not self.path.startswith("<") else "."
            config_path = os.path.normpath(os.path.join(base, os.path.expanduser(config_path)))
            if os.path.isdir(config_path):
                raise self.fail(node, f"config {config_path} is a directory; name a head configuration file")
            if not os.path.isfile(config_path):
                raise self.fail(node, f"config file {config_path} does not exist")
        if "poses" in keys:
            self.read_poses(keys["poses"][1])
        if "steps" not in keys:
            raise self.fail(root, "a sequence needs `steps:` (a list of move / wait / repeat)")
        steps = self.steps(keys["steps"][1], "steps")
        return SequenceFile(
            path=self.path, steps=steps, poses=dict(self.poses),
            name=printable(self.text(keys["name"][1], "name")) if "name" in keys else None,
            description=(printable(self.text(keys["description"][1], "description").strip())
                         if "description" in keys else None),
            config_path=config_path, rate_hz=rate_hz, loop_forever=loop_forever, loop_count=loop_count,
            where=self.where(root), loop_where=self.where(keys["loop"][1]) if "loop" in keys else None,
            **settings)

    def loop(self, pair) -> tuple[bool, int]:
        if pair is None:
            return False, 1
        node = pair[1]
        value = self.scalar(node) if isinstance(node, ScalarNode) else None
        if value is True or (isinstance(value, str) and value.strip().lower() == "forever"):
            return True, 1
        if value is False or (isinstance(value, str) and value.strip().lower() == "once"):
            return False, 1
        if isinstance(value, int) and not isinstance(value, bool):
            if value < 1:
                raise self.fail(node, f"loop count must be >= 1, got {value}")
            return False, value
        raise self.fail(node, f"loop must be `forever`, `once` or a count >= 1, got {self.kind(node)}")

    def motion_settings(self, keys, what: str) -> dict[str, Any]:
        """speed / accel / jerk (top level or one step), checked > 0, accel may be .inf; and path."""
        # the keyword arguments of SequenceFile / MoveStep of the same names (floats, a name, a Where)
        settings: dict[str, Any] = {"speed_dps": None, "accel_dps2": None, "jerk_dps3": None,
                                    "path_kind": None, "speed_where": None}
        prefix = f"{what} " if what else ""
        if "speed" in keys:
            # the maximum is the slowest joint's max_velocity_dps: check_speed_limits, with the head
            settings["speed_dps"] = self.positive(keys["speed"][1], f"{prefix}speed", "deg/s",
                                                  minimum=MIN_SPEED_DPS)
            settings["speed_where"] = self.where(keys["speed"][1])
        if "accel" in keys:
            settings["accel_dps2"] = self.positive(keys["accel"][1], f"{prefix}accel", "deg/s^2", allow_inf=True,
                                                   minimum=MIN_ACCEL_DPS2, maximum=MAX_ACCEL_DPS2)
        if "jerk" in keys:
            settings["jerk_dps3"] = self.positive(keys["jerk"][1], f"{prefix}jerk", "deg/s^3",
                                                  minimum=MIN_JERK_DPS3, maximum=MAX_JERK_DPS3)
        if "path" in keys:
            settings["path_kind"] = self.path_kind(keys["path"][1], f"{prefix}path")
        return settings

    def path_kind(self, node: Node, what: str) -> str:
        value = self.scalar(node) if isinstance(node, ScalarNode) else None
        if value not in PATH_KINDS:
            close = difflib.get_close_matches(value, PATH_KINDS, n=1, cutoff=0.6) if isinstance(value, str) else []
            hint = f"; did you mean `{close[0]}`?" if close else ""
            raise self.fail(node, f"{what} must be {' or '.join(f'`{k}`' for k in PATH_KINDS)}, "
                                  f"got {self.kind(node)}{hint}")
        return value

    def read_poses(self, node: Node) -> None:
        if isinstance(node, ScalarNode) and self.scalar(node) is None:
            return  # `poses:` with nothing under it
        if not isinstance(node, MappingNode):
            raise self.fail(node, f"poses must be a mapping of name: target, got {self.kind(node)}")
        seen: dict[str, Node] = {}
        for key_node, value_node in node.value:
            if key_node.tag == yaml_reader.MERGE:
                raise self.fail(key_node, "a merge key `<<` cannot stand for poses; give each pose by name")
            name = self.key(key_node, "poses")
            if name in seen:
                raise self.fail(key_node, f"duplicate pose {_quote(name)} "
                                          f"(first given at line {self.where(seen[name]).line})")
            seen[name] = key_node
            pose = self.target(value_node, f"pose {_quote(name)}")
            self.poses[name] = Pose(pose.target, pose.where, pose.field_where, printable(name))
            self.pose_nodes[name] = key_node

    def target(self, node: Node, what: str) -> Pose:
        """An inline target mapping: {pan, tilt} | {quat} | {look_at} | {by: {pan, tilt}}."""
        keys = self.mapping(node, what, TARGET_KEYS)
        forms: list[str] = [k for k in ("quat", "look_at", "by") if k in keys]
        if "pan" in keys or "tilt" in keys:
            forms.insert(0, "pan/tilt")
        if not forms:
            raise self.fail(node, f"{what} needs a target: pan and tilt, quat, look_at or by")
        if len(forms) > 1:
            raise self.fail(node, f"{what} gives more than one target form ({' and '.join(forms)}); give one")
        where = self.where(node)
        if forms[0] == "pan/tilt":
            missing = [k for k in ("pan", "tilt") if k not in keys]
            if missing:
                raise self.fail(node, f"{what} needs both pan and tilt (missing {missing[0]}); "
                                      "for a move of one joint use by: "
                                      f"{{{'pan' if missing[0] == 'tilt' else 'tilt'}: ...}}")
            pan_deg = self.number(keys["pan"][1], "pan")
            tilt_deg = self.number(keys["tilt"][1], "tilt")
            return Pose(self.build(node, JointTarget, pan_deg, tilt_deg), where,
                        {k: self.where(keys[k][1]) for k in ("pan", "tilt")})
        if forms[0] == "quat":
            value_node = keys["quat"][1]
            wxyz = self.vector(value_node, "quat [w, x, y, z]", 4)
            norm = math.sqrt(sum(c * c for c in wxyz))
            if norm == 0:
                raise self.fail(value_node, "quat is zero; a rotation needs a unit quaternion [w, x, y, z]")
            if abs(norm - 1.0) > QUAT_NORM_TOLERANCE:
                raise self.fail(value_node, f"quat has norm {norm:.4g}, not 1 (within {QUAT_NORM_TOLERANCE:g}); "
                                            "give a unit quaternion [w, x, y, z]")
            return Pose(self.build(value_node, QuatTarget, tuple(c / norm for c in wxyz)), where,
                        {"quat": self.where(value_node)})
        if forms[0] == "look_at":
            value_node = keys["look_at"][1]
            xyz_m = self.vector(value_node, "look_at [x, y, z]", 3)
            if not any(xyz_m):
                raise self.fail(value_node, f"look_at {list(xyz_m)} is the head itself; "
                                            "give a point away from it")
            return Pose(self.build(value_node, LookAtTarget, xyz_m), where, {"look_at": self.where(value_node)})
        by_node = keys["by"][1]
        by = self.mapping(by_node, "by", RELATIVE_KEYS)
        if not by:
            raise self.fail(by_node, "by needs pan and/or tilt (degrees to add)")
        deltas = {k: self.number(by[k][1], f"by {k}") for k in by}
        return Pose(self.build(by_node, RelativeTarget, deltas.get("pan", 0.0), deltas.get("tilt", 0.0)), where,
                    {k: self.where(by[k][1]) for k in by} | {"by": self.where(by_node)})

    def build(self, node: Node, cls, *values):
        """A planner target; its own checks (InputValueError) become errors at `node`."""
        try:
            return cls(*values)
        except UsageError as err:
            raise self.fail(node, str(err)) from err

    def steps(self, node: Node, what: str) -> tuple[Step, ...]:
        if isinstance(node, ScalarNode) and self.scalar(node) is None or (
                isinstance(node, SequenceNode) and not node.value):
            raise self.fail(node, f"{what} is empty; give at least one move, through, wait or repeat")
        if not isinstance(node, SequenceNode):
            raise self.fail(node, f"{what} must be a list (lines starting with `- `), got {self.kind(node)}")
        if id(node) in self._active:
            raise self.fail(node, f"{what} contains itself through an alias")
        self._active.add(id(node))
        try:
            return tuple(self.step(item) for item in node.value)
        finally:
            self._active.discard(id(node))

    def step(self, node: Node) -> Step:
        if isinstance(node, ScalarNode):
            value = self.scalar(node)
            hint = f"; did you mean `- move: {value}`?" if isinstance(value, str) and value in self.poses else ""
            raise self.fail(node, f"a step must be a mapping with move, through, wait or repeat, "
                                  f"got {self.kind(node)}{hint}")
        if not isinstance(node, MappingNode):
            raise self.fail(node, f"a step must be a mapping with move, through, wait or repeat, got {self.kind(node)}")
        keys = self.mapping(node, "a step", tuple(dict.fromkeys(MOVE_KEYS + THROUGH_KEYS + WAIT_KEYS + REPEAT_KEYS
                                                                 + TRACK_KEYS)))
        kinds = [k for k in keys if k in STEP_KINDS]   # in the order written
        if not kinds:
            raise self.fail(node, "a step needs one of move, through, wait or repeat")
        if len(kinds) > 1:
            raise self.fail(keys[kinds[1]][0], f"a step is one of move, through, wait or repeat, not {kinds[0]} and "
                                               f"{kinds[1]}; split it into two steps")
        kind = kinds[0]
        allowed = {"move": MOVE_KEYS, "through": THROUGH_KEYS, "wait": WAIT_KEYS, "repeat": REPEAT_KEYS,
                   "track": TRACK_KEYS}[kind]
        for key, (key_node, _) in keys.items():
            if key not in allowed:
                raise self.fail(key_node, f"`{key}` does not belong in a {kind} step "
                                          f"(a {kind} step takes {', '.join(allowed)})")
        name = self.name(keys)
        value_node = keys[kind][1]
        if kind == "wait":
            seconds = self.number(value_node, "wait")
            if seconds < 0:
                raise self.fail(value_node, f"wait must be >= 0 s, got {seconds:g}")
            if seconds > MAX_DURATION_S:
                raise self.fail(value_node, f"wait must be at most {MAX_DURATION_S:g} s (4 h), got {seconds:g}")
            return WaitStep(seconds, self.where(value_node), name)
        if kind == "track":
            return read_track_step(self, keys, value_node, name)
        if kind == "repeat":
            count = self.scalar(value_node) if isinstance(value_node, ScalarNode) else None
            if isinstance(count, bool) or not isinstance(count, int):
                raise self.fail(value_node, f"repeat count must be a whole number >= 1, got {self.kind(value_node)}")
            if count < 1:
                raise self.fail(value_node, f"repeat count must be >= 1, got {count}")
            if "steps" not in keys:
                raise self.fail(node, "a repeat step needs `steps:` (the list to repeat)")
            if id(keys["steps"][1]) in self._active:
                raise self.fail(keys["steps"][0], "repeat steps contain the list they are in (through an alias)")
            return RepeatStep(count, self.steps(keys["steps"][1], "repeat steps"), self.where(value_node), name)
        settings = self.motion_settings(keys, "step")
        duration_s = None
        if "duration" in keys:
            if "speed" in keys:
                raise self.fail(keys["duration"][0], "a move takes either speed or duration, not both")
            duration_s = self.positive(keys["duration"][1], "duration", "s", maximum=MAX_DURATION_S)
        if kind == "through":
            poses = self.waypoints(value_node)
            settings["path_kind"] = GREAT_CIRCLE     # along its curve, whatever the sequence's `path:`
            return MoveStep(poses[-1], self.where(value_node), name, duration_s=duration_s,
                            through=poses[:-1], **settings)
        return MoveStep(self.move_target(value_node), self.where(value_node), name,
                        duration_s=duration_s, **settings)

    def waypoints(self, node: Node) -> tuple[Pose, ...]:
        """`through: [pose, ...]`: pose names or inline absolute targets, at least one."""
        if not isinstance(node, SequenceNode):
            raise self.fail(node, f"through must be a list of poses (names or targets), got {self.kind(node)}")
        if not node.value:
            raise self.fail(node, "through is empty; give the poses to pass, the last one the end")
        poses = []
        for item in node.value:
            pose = self.move_target(item)
            if isinstance(pose.target, RelativeTarget):
                raise self.fail(item, "a waypoint of through must be an absolute pose (pan/tilt, quat or look_at), "
                                      "not a relative `by:`")
            poses.append(pose)
        return tuple(poses)

    def move_target(self, node: Node) -> Pose:
        if isinstance(node, ScalarNode):
            value = self.scalar(node)
            if not isinstance(value, str):
                raise self.fail(node, f"move needs a pose name or a target mapping, got {self.kind(node)}")
            if value not in self.poses:
                known = (", ".join(n if n.isprintable() else repr(n) for n in sorted(self.poses))
                         or "none (no `poses:` given)")
                close = difflib.get_close_matches(value, list(self.poses), n=1, cutoff=0.6)
                hint = f"did you mean {_quote(close[0])}? " if close else ""
                raise self.fail(node, f"unknown pose {_quote(value)}; {hint}known poses: {known}")
            return self.poses[value]
        return self.target(node, "move")
