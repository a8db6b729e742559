"""Numbers are bounded wherever they enter, text from files is shown safely, outputs never land on
an input, another output, a device or the bus (issue 10, items 8-10). Each test covers a class:
every configuration key, every control character, every way of naming the same file."""
from __future__ import annotations

import math
import os
import re
import unicodedata

import pytest

from pantilt.controller.cli import app as cli
from pantilt.controller.errors import ConfigError
from pantilt.controller.motion.targets import LookAtTarget
from pantilt.controller.safe_text import printable
from pantilt.controller.sequence.reader import load_sequence_text
from pantilt.controller.sequence.timeline import plan_sequence
from pantilt.controller.settings import head_keys
from pantilt.controller.settings.head_file import load_config
from pantilt.controller.settings.model import DEFAULT_HEAD


def run(argv, capsys):
    try:
        code = cli.main(list(argv))
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    return code, out, err


# ------------------------------------------------------------------ every configuration number
NUMBER_KEYS = [(section, key) for section, schema in (("bus", head_keys.SCHEMA["bus"]),
                                                      ("motion", head_keys.SCHEMA["motion"]),
                                                      ("joints.pan", head_keys.SCHEMA["joint"]))
               for key in schema if key not in ("port", "model", "on_exit")]


def config_text(section: str, key: str, value: str) -> str:
    if section == "joints.pan":
        return f"joints:\n  pan:\n    {key}: {value}\n"
    return f"{section}:\n  {key}: {value}\n"


ANGLES = ("min_deg", "max_deg")          # 0 and tiny angles are fine limits
ABSURD = [(section, key, value) for section, key in NUMBER_KEYS
          for value in ("1e308", "-1e308", "1e9", "-1e9") + (() if key in ANGLES else ("1e-300",))]


@pytest.mark.parametrize("section, key, value", ABSURD, ids=[f"{s}.{k}={v}" for s, k, v in ABSURD])
def test_every_configuration_number_has_bounds(tmp_path, section, key, value):
    path = tmp_path / "head.yaml"
    path.write_text(config_text(section, key, value))
    with pytest.raises(ConfigError) as info:
        load_config(str(path))
    assert info.value.line == 3 if section == "joints.pan" else info.value.line == 2
    assert len(str(info.value)) < 400, str(info.value)


def test_the_default_values_are_within_their_bounds(tmp_path):
    for section, key in NUMBER_KEYS:
        owner = {"bus": DEFAULT_HEAD.bus, "motion": DEFAULT_HEAD.motion, "joints.pan": DEFAULT_HEAD.pan}[section]
        default = getattr(owner, key)
        if default is None:
            continue
        path = tmp_path / "head.yaml"
        path.write_text(config_text(section, key, repr(default) if not math.isinf(default) else ".inf"))
        load_config(str(path))


# ------------------------------------------------------ one speed rule at the three entry points
SPEED_ENTRIES = [
    ("flag", ["move-to", "--pan", "10", "--tilt", "5", "--dry-run", "--speed", "500"], {}),
    ("config", ["move-to", "--pan", "10", "--tilt", "5", "--dry-run", "--config", "head.yaml"],
     {"head.yaml": "motion:\n  speed_dps: 500\n"}),
    ("sequence", ["run", "seq.yaml", "--dry-run"], {"seq.yaml": "speed: 500\nsteps:\n  - wait: 1\n"}),
    ("sequence step", ["run", "seq.yaml", "--dry-run"],
     {"seq.yaml": "steps:\n  - move: {pan: 1, tilt: 0}\n    speed: 500\n"}),
]


@pytest.mark.parametrize("argv, files", [e[1:] for e in SPEED_ENTRIES], ids=[e[0] for e in SPEED_ENTRIES])
def test_a_speed_above_the_slowest_joint_is_refused_in_the_same_words_everywhere(tmp_path, monkeypatch, capsys,
                                                                                 argv, files):
    monkeypatch.chdir(tmp_path)
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    code, out, err = run(argv, capsys)
    assert code == 2 and out == ""
    assert re.search(r"speed(_dps)? 500 deg/s is above the pan joint's max_velocity_dps 180\b", err), err


# ---------------------------------------------------------------------------- look-at, any scale
@pytest.mark.parametrize("scale", [1e-300, 1e-200, 1e-9, 1.0, 1e155, 1e300])
def test_a_look_at_point_means_its_direction_at_any_scale(scale):
    expected = (1 / math.sqrt(14), 2 / math.sqrt(14), 3 / math.sqrt(14))
    direction = LookAtTarget((1 * scale, 2 * scale, 3 * scale)).direction
    assert direction == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("scale", ["1e-200", "1e155"])
def test_look_at_flags_far_and_near_plan_the_move_to_their_direction(capsys, scale):
    code, out, err = run(["move-to", "--look-at", scale, scale, scale, "--dry-run"], capsys)
    assert code == 0 and err == ""
    tilt_deg = math.degrees(math.atan(1 / math.sqrt(2)))     # (1, 1, 1): 45 deg round, 35.26 up
    assert f"to pan 45.00 deg, tilt {tilt_deg:.2f} deg" in out, out


# --------------------------------------------------------------- control characters, everywhere
CONTROL = [chr(c) for c in [*range(0x00, 0x20), 0x7F, *range(0x80, 0xA0)]] + ["\u2028", "\u2029"]


def yaml_escape(char: str) -> str:
    return f"\\x{ord(char):02x}" if ord(char) < 0x100 else f"\\u{ord(char):04x}"


def has_control(text: str) -> bool:
    return any(unicodedata.category(c) in ("Cc", "Zl", "Zp") for c in text)


@pytest.mark.parametrize("char", CONTROL, ids=[f"U+{ord(c):04X}" for c in CONTROL])
def test_printable_escapes_every_control_character_and_nothing_else(char):
    shown = printable(f"a{char}b")
    assert not has_control(shown) and shown.startswith("a") and shown.endswith("b")
    assert shown[1:-1] == repr(char)[1:-1] or shown[1:-1] == yaml_escape(char)
    assert printable("héllo wörld ✓ \\n") == "héllo wörld ✓ \\n"


@pytest.mark.slow   # about a second or more of emulator time or examples
@pytest.mark.parametrize("char", CONTROL, ids=[f"U+{ord(c):04X}" for c in CONTROL])
def test_names_from_a_sequence_file_reach_no_output_raw(tmp_path, monkeypatch, capsys, char):
    monkeypatch.chdir(tmp_path)
    e = yaml_escape(char)
    text = (f'name: "seq{e}name"\nposes:\n  "p{e}": {{pan: 10, tilt: 5}}\nsteps:\n'
            f'  - move: "p{e}"\n  - move: {{pan: 0, tilt: 0}}\n    name: "step{e}name"\n')
    (tmp_path / "seq.yaml").write_text(text)
    code, out, err = run(["run", "seq.yaml", "--dry-run", "--trace", "t.csv"], capsys)
    assert code == 0, err
    assert not has_control(out.replace("\n", "")), repr(out)
    assert out.count("\n") == 4, out                  # the header, the speeds, one row per step
    assert f"seq{printable(char)}name" in out and f"step{printable(char)}name" in out
    trace = (tmp_path / "t.csv").read_text()
    assert not has_control(trace.replace("\n", ""))
    seq = load_sequence_text(text, "seq.yaml")
    names = plan_sequence(seq, DEFAULT_HEAD, 0.0, 0.0).step_names    # what the plot and progress show
    assert names and not any(has_control(name) for name in names)


def test_an_error_quoting_a_path_with_control_characters_is_one_escaped_line(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(["run", "no\x1b[2Jsuch\nfile.yaml", "--dry-run"], capsys)
    assert code == 2 and err.count("\n") == 1 and not has_control(err[:-1])
    assert "no\\x1b[2Jsuch\\nfile.yaml" in err


# ------------------------------------------------------------------------------- output paths
def make_links(tmp_path):
    (tmp_path / "seq.yaml").write_text("steps:\n  - move: {pan: 10, tilt: 5}\n")
    os.symlink("seq.yaml", tmp_path / "seq-link.csv")
    os.symlink("t.csv", tmp_path / "plot-to-trace.png")       # dangling until the trace is written
    os.symlink("/dev/null", tmp_path / "null-link.csv")
    os.mkdir(tmp_path / "sub")


SAME_FILE = [
    ("plot-is-a-link-to-the-trace", ["--trace", "t.csv", "--plot", "plot-to-trace.png"], r"--trace and --plot"),
    ("trace-is-a-link-to-the-sequence", ["--trace", "seq-link.csv"], r"sequence file"),
    ("trace-is-the-sequence-by-another-path", ["--trace", "sub/../seq.yaml"], r"sequence file"),
    ("trace-is-a-link-to-a-device", ["--trace", "null-link.csv"], r"is a device"),
    ("trace-and-plot-by-two-paths", ["--trace", "x.png", "--plot", "sub/../x.png"], r"--trace and --plot"),
    ("trace-is-the-port", ["--port", "sub/../bus", "--trace", "bus"], r"is the bus port"),
    ("trace-is-a-link-to-the-port", ["--port", "/dev/null", "--trace", "null-link.csv"], r"is the bus port"),
]


@pytest.mark.parametrize("mode", ["--dry-run", "--sim"])
@pytest.mark.parametrize("flags, expected", [c[1:] for c in SAME_FILE], ids=[c[0] for c in SAME_FILE])
def test_no_output_is_an_input_another_output_a_device_or_the_port(tmp_path, monkeypatch, capsys, mode, flags,
                                                                     expected):
    monkeypatch.chdir(tmp_path)
    make_links(tmp_path)
    argv = ["run", "seq.yaml", *flags] + ([mode] if "--port" not in flags or mode == "--dry-run" else [])
    before = {name: (tmp_path / name).read_bytes() for name in ("seq.yaml",)}
    code, out, err = run(argv, capsys)
    assert code == 2 and re.search(expected, err), err
    assert err.count("\n") == 1
    assert {name: (tmp_path / name).read_bytes() for name in before} == before
    assert not os.path.exists(tmp_path / "t.csv") and not os.path.exists(tmp_path / "bus")
