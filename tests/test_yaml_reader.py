"""The one located-YAML reader (controller/yaml_reader.py) and the two file readers built on it.

Hostile documents are refused cheaply and in one located line by BOTH readers (head configurations
and sequence files): alias bombs, deep nesting, huge files, devices; scalars follow the YAML 1.2
core schema (the spec's own examples are the reference), and the YAML 1.1 number forms that read
as something else than what a person reads are refused with the reason.
"""
from __future__ import annotations

import math
import os
import time

import pytest
import yaml

from pantilt.controller.errors import ConfigError, SequenceError
from pantilt.controller.sequence import reader as sequence_reader
from pantilt.controller.sequence.reader import load_sequence
from pantilt.controller.settings import head_file, yaml_reader
from pantilt.controller.settings.head_file import load_config

GENEROUS_S = 10.0   # a refusal that should take milliseconds; generous for a loaded machine


def value_of(text: str):
    """The value the reader gives one plain scalar `text` (as the value of a mapping key)."""
    root = yaml_reader.compose(f"key: {text}\n", head_file.LIMITS)
    return yaml_reader.scalar_value(root.value[0][1])


# --------------------------------------------------------------------------- YAML 1.2 core schema
# The examples of YAML 1.2.2 section 10.3 (core schema), written out here as the spec states them,
# except hexadecimal and octal integers, which pantilt refuses (below).
CORE_EXAMPLES = [
    ("null", None), ("Null", None), ("NULL", None), ("~", None), ("", None),
    ("true", True), ("True", True), ("TRUE", True), ("false", False), ("False", False), ("FALSE", False),
    ("0", 0), ("-19", -19), ("+12", 12), ("45", 45),
    ("0.", 0.0), ("-0.0", -0.0), (".5", 0.5), ("+12e03", 12000.0), ("-2E+05", -200000.0), ("1e3", 1000.0),
    (".inf", math.inf), ("-.Inf", -math.inf), ("+.INF", math.inf),
    # YAML 1.1 booleans, timestamps and the like are text in 1.2
    ("yes", "yes"), ("No", "No"), ("on", "on"), ("OFF", "OFF"), ("y", "y"), ("2001-12-14", "2001-12-14"),
    ("=", "="),
]


@pytest.mark.parametrize("text, expected", CORE_EXAMPLES, ids=[repr(t) for t, _ in CORE_EXAMPLES])
def test_plain_scalars_follow_the_core_schema(text, expected):
    value = value_of(text)
    assert value == expected and type(value) is type(expected)


def test_nan_is_a_float_nan():
    assert math.isnan(value_of(".nan")) and math.isnan(value_of(".NaN"))


def test_quoted_scalars_are_text_whatever_they_look_like():
    for text in ("45", "true", "null", "1e3", ".inf"):
        root = yaml_reader.compose(f"key: '{text}'\n", head_file.LIMITS)
        assert yaml_reader.scalar_value(root.value[0][1]) == text


# Forms YAML 1.1 tools (and PyYAML's own loader) read as a number other than the one written in
# decimal; the expected value is what PyYAML's YAML 1.1 loader makes of it (the surprise).
SURPRISES = [
    ("045", 37, "leading zero", "write 45"),
    ("-045", -37, "leading zero", "write -45"),
    ("1:30", 90, "base 60", "decimal"),
    ("0x1e", 30, "hexadecimal", "(30)"),
    ("1_000", 1000, "separators", "write 1000"),
    ("0o17", None, "octal", "(15)"),      # YAML 1.2 core: 15; PyYAML (1.1): text
    ("0b101", 5, "binary", "(5)"),
]


@pytest.mark.parametrize("text, yaml11, reason, fix", SURPRISES, ids=[s[0] for s in SURPRISES])
def test_yaml11_number_forms_are_refused_with_the_reason_in_both_readers(tmp_path, text, yaml11, reason, fix):
    if yaml11 is not None:   # the reference: what a YAML 1.1 reader makes of it
        assert yaml.safe_load(f"v: {text}")["v"] == yaml11
    assert isinstance(value_of(text), str)   # never silently a number
    problem = yaml_reader.number_form_problem(text)
    assert reason in problem and fix in problem
    seq = tmp_path / "seq.yaml"
    seq.write_text(f"steps:\n  - move: {{pan: {text}, tilt: 0}}\n")
    with pytest.raises(SequenceError) as info:
        load_sequence(str(seq))
    assert (info.value.line, info.value.column) == (2, 17) and reason in str(info.value)
    head = tmp_path / "head.yaml"
    head.write_text(f"motion:\n  speed_dps: {text}\n")
    with pytest.raises(ConfigError) as info:
        load_config(str(head))
    assert info.value.line == 2 and reason in str(info.value) and "motion.speed_dps" in str(info.value)


@pytest.mark.parametrize("tag", ["!!python/object:os.system", "!!binary", "!!timestamp", "!custom", "!!set"])
def test_tags_beyond_the_core_ones_are_refused(tag):
    with pytest.raises(yaml_reader.YamlError, match="not supported") as info:
        yaml_reader.compose(f"key: {tag} 1\n" if tag != "!!set" else "key: !!set {a}\n", head_file.LIMITS)
    assert (info.value.line, info.value.column) == (1, 6)


# ------------------------------------------------------------------------------ hostile documents
def alias_bomb(levels: int, fan_out: int, indent: str = "") -> str:
    """`a0: &a0 [x]`, `a1: &a1 [*a0, *a0, ...]`, ...: fan_out ** levels values in a few hundred bytes."""
    lines = [f"{indent}a0: &a0 [x]"]
    lines += [f"{indent}a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * fan_out) + "]" for i in range(1, levels + 1)]
    return "\n".join(lines) + "\n"


def refuse_in_time(load, path):
    start = time.perf_counter()
    with pytest.raises((ConfigError, SequenceError)) as info:
        load(path)
    assert time.perf_counter() - start < GENEROUS_S
    message = str(info.value)
    assert "\n" not in message
    return info.value


def sequence_bomb(levels: int, fan_out: int) -> str:
    """A sequence whose steps nest aliases of repeat steps (the issue's 736-byte 1.7 GB file)."""
    text = "steps:\n  - repeat: 1\n    steps: &s0 [{wait: 0.001}]\n"
    for i in range(1, levels + 1):
        text += f"  - repeat: 1\n    steps: &s{i} [" + ", ".join([f"{{repeat: 1, steps: *s{i - 1}}}"] * fan_out) + "]\n"
    return text


@pytest.mark.parametrize("levels, fan_out", [(9, 10), (6, 10), (30, 2), (3, 200)])
def test_alias_bombs_are_refused_before_anything_is_built(tmp_path, levels, fan_out):
    seq = tmp_path / "seq.yaml"
    seq.write_text(sequence_bomb(levels, fan_out))
    err = refuse_in_time(load_sequence, str(seq))
    assert "expands through aliases" in err.reason and err.line is not None
    head = tmp_path / "head.yaml"
    head.write_text("bus:\n" + alias_bomb(levels, fan_out, indent="  "))
    err = refuse_in_time(load_config, str(head))
    assert "expands through aliases" in err.reason and err.line is not None


def test_expansion_is_counted_once_per_node_however_the_aliases_nest():
    # 400 levels of two aliases each: 2^400 values, 1,200 nodes; the count is linear in the nodes.
    text = alias_bomb(400, 2)
    start = time.perf_counter()
    with pytest.raises(yaml_reader.YamlError, match="expands through aliases"):
        yaml_reader.compose(text, yaml_reader.Limits(max_bytes=yaml_reader.MIB))
    assert time.perf_counter() - start < GENEROUS_S


def test_aliases_within_the_limit_are_read(tmp_path):
    head = tmp_path / "head.yaml"
    head.write_text("joints:\n  pan: &servo\n    model: XL430-W250\n    max_velocity_dps: 100\n"
                    + "  tilt:\n    <<: *servo\n    servo_id: 5\n")
    config = load_config(str(head))
    assert (config.tilt.model, config.tilt.max_velocity_dps, config.tilt.servo_id) == ("XL430-W250", 100, 5)
    assert config.pan.max_velocity_dps == 100


@pytest.mark.parametrize("depth", [65, 500, 999, 1001, 5000])
@pytest.mark.parametrize("style", ["flow", "block"])
def test_deep_nesting_is_one_located_line_in_both_readers(tmp_path, depth, style):
    if style == "flow":
        body = "[" * depth + "]" * depth
    else:
        body = "\n" + "".join("  " * (i + 1) + "-\n" for i in range(min(depth, 400)))
    seq, head = tmp_path / "seq.yaml", tmp_path / "head.yaml"
    seq.write_text(f"steps: {body}\n")
    head.write_text(f"bus: {body}\n")
    for load, path in ((load_sequence, seq), (load_config, head)):
        err = refuse_in_time(load, str(path))
        assert err.line is not None and ("nest" in err.reason), err


@pytest.mark.parametrize("load, limits, what", [(load_config, head_file.LIMITS, "configuration file"),
                                                (load_sequence, sequence_reader.LIMITS, "sequence file")])
def test_files_above_the_size_limit_are_refused_and_below_it_read(tmp_path, load, limits, what):
    good = "steps:\n  - wait: 1\n" if load is load_sequence else "motion:\n  speed_dps: 40\n"
    path = tmp_path / "f.yaml"
    path.write_text(good + "#" * (limits.max_bytes - len(good) - 1) + "\n")
    assert os.path.getsize(path) == limits.max_bytes
    load(str(path))                              # exactly at the limit: read
    with open(path, "a") as handle:
        handle.write("#")
    err = refuse_in_time(load, str(path))
    assert "larger than" in err.reason and limits.describe_size() in err.reason


@pytest.mark.parametrize("device", ["/dev/zero", "/dev/null", "/dev/urandom"])
@pytest.mark.parametrize("load, what", [(load_config, "configuration file"), (load_sequence, "sequence file")])
def test_devices_are_not_read(device, load, what):
    if not os.path.exists(device):
        pytest.skip(f"no {device}")
    err = refuse_in_time(load, device)
    assert err.reason == f"is a device, not a {what}" and err.path == device


def test_read_file_never_reads_more_than_the_limit_plus_one(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    import threading

    def endless_writer():
        try:
            with open(fifo, "wb") as out:
                while True:
                    out.write(b"#" * 65536)
        except (BrokenPipeError, OSError):
            pass
    writer = threading.Thread(target=endless_writer, daemon=True)
    writer.start()
    with pytest.raises(yaml_reader.YamlError, match="larger than 1 MiB"):
        yaml_reader.read_file(str(fifo), head_file.LIMITS, "configuration file")
    writer.join(GENEROUS_S)
    assert not writer.is_alive()


# The same hostile YAML refused by both readers, each at the line it is on.
BOTH = [
    ("a second document", "---\nx: 1\n---\ny: 2\n", 3, "more than one YAML document"),
    ("unknown alias", "x: *nowhere\n", 1, "unknown alias"),
    ("bad tag", "x: !!python/name:os.system 1\n", 1, "not supported"),
    ("merge of a list of text", "x: 1\n<<: [a, b]\n", 2, "merge"),
    ("duplicate key", "bus: {}\nbus: {}\n", 2, "duplicate key"),
]


@pytest.mark.parametrize("text, line, fragment", [b[1:] for b in BOTH], ids=[b[0] for b in BOTH])
def test_both_readers_are_equally_strict(tmp_path, text, line, fragment):
    path = tmp_path / "f.yaml"
    path.write_text(text)
    for load in (load_config, load_sequence):
        err = refuse_in_time(load, str(path))
        assert err.line == line and fragment in err.reason, (load.__name__, str(err))


def test_a_merge_key_merges_in_the_config_as_in_sequence_files(tmp_path):
    path = tmp_path / "head.yaml"
    path.write_text("motion:\n  <<: {speed_dps: 20, accel_dps2: 90}\n  accel_dps2: 60\n")
    head = load_config(str(path))
    assert (head.motion.speed_dps, head.motion.accel_dps2) == (20, 60)   # own keys win
    assert head.where("motion.speed_dps") == f"{path}:2"
