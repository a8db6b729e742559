"""Reading YAML nodes that keep their position (sequence/reader.py's base): `NodeReader` turns a
node into a mapping, a name, a number, a text or a vector, or a `SequenceError` at the node's
`file:line:column` naming what was expected and what was given.
"""
from __future__ import annotations

import difflib
import math

from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from ..errors import SequenceError
from ..safe_text import brief_repr, printable
from ..settings import numbers, yaml_reader
from .model import Where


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


class NodeReader:
    """Reads the nodes of one file. Keeps the path of mappings being read to refuse recursive
    aliases (`&a [*a]`), which would otherwise never end."""

    def __init__(self, path: str):
        self.path = path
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
