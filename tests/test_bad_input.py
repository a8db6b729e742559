"""Bad input from every entry point: CLI flags, configuration files, sequence files.

One table; each case is the argv a user types (plus files written to a temporary directory), the exit
code, and the patterns the one line on stderr must contain: the flag, the `file:line` or
`file:line:column` of the mistake, the value given and the limit or the accepted form. The expected
locations are computed from the file text here (`at()`), not taken from the reader. No case may print
a traceback. The table runs in this process through `cli.main(argv)`; a few cases also run as real
processes to prove that the exit code reaches the shell.
"""
from __future__ import annotations

import re
import signal
import subprocess
import sys
import textwrap
from dataclasses import dataclass, field
from importlib.resources import files as package_files

import pytest

from pantilt.controller.cli import app as cli

DRY_MOVE = ["move-to", "--pan", "10", "--tilt", "5", "--dry-run"]
BUS_MOVE = ["move-to", "--pan", "10", "--tilt", "5", "--sim"]   # a real move on the embedded emulator
GOOD_SEQ = "steps:\n  - move: {pan: 10, tilt: 5}\n"
DEFAULT_CONFIG = str(package_files("pantilt.config") / "pantilt.yaml")


def at(text: str, fragment: str, occurrence: int = 1, offset: int = 0) -> str:
    """`line:column` (1-based) where the n-th `fragment` starts in `text`, plus `offset` columns."""
    index = -1
    for _ in range(occurrence):
        index = text.index(fragment, index + 1)
    line = text.count("\n", 0, index) + 1
    column = index - (text.rfind("\n", 0, index) + 1) + 1 + offset
    return f"{line}:{column}"


def line(text: str, fragment: str, occurrence: int = 1) -> str:
    return at(text, fragment, occurrence).split(":")[0]


def loc(path: str, position: str) -> str:
    """Regex for `path:position:` at a word boundary (so `head.yaml:3:` never matches `:13:`)."""
    return rf"(?<![\w/.-]){re.escape(path)}:{re.escape(position)}:"


@dataclass(frozen=True)
class Case:
    id: str
    argv: list[str]
    code: int
    expect: list[str]                          # regexes, all must match stderr
    files: dict[str, str] = field(default_factory=dict)


def cfg(case_id: str, text: str, *expect: str, argv=None) -> Case:
    """A head configuration file `head.yaml` given to a dry-run move."""
    text = textwrap.dedent(text)
    return Case(case_id, (argv or DRY_MOVE) + ["--config", "head.yaml"], 2, list(expect), {"head.yaml": text})


def seq(case_id: str, text: str, *expect: str, extra=()) -> Case:
    """A sequence file `seq.yaml` given to `pantilt run --dry-run`."""
    text = textwrap.dedent(text)
    return Case(case_id, ["run", "seq.yaml", "--dry-run", *extra], 2, list(expect), {"seq.yaml": text})


# ------------------------------------------------------------------------------------ CLI flags
CLI_CASES = [
    Case("no-command", [], 2, [r"COMMAND", r"--help"]),
    Case("unknown-command", ["bogus"], 2, [r"'bogus'", r"move-to"]),
    Case("move-nan-pan", ["move-to", "--pan", "nan", "--tilt", "0", "--dry-run"], 2,
         [r"--pan", r"finite", r"'nan'"]),
    Case("move-inf-speed", DRY_MOVE + ["--speed", "inf"], 2, [r"--speed", r"'inf'"]),
    Case("move-negative-speed", DRY_MOVE + ["--speed", "-5"], 2, [r"--speed", r"> 0", r"'-5'"]),
    Case("move-zero-speed", DRY_MOVE + ["--speed", "0"], 2, [r"--speed", r"> 0", r"'0'"]),
    Case("move-negative-accel", DRY_MOVE + ["--accel", "-1"], 2, [r"--accel", r"> 0", r"inf", r"'-1'"]),
    Case("move-zero-rate", DRY_MOVE + ["--rate", "0"], 2, [r"--rate", r"> 0", r"'0'"]),
    Case("move-text-rate", DRY_MOVE + ["--rate", "fast"], 2, [r"--rate", r"number", r"'fast'"]),
    Case("move-zero-quat", ["move-to", "--quat", "0", "0", "0", "0", "--dry-run"], 2,
         [r"(?i)quat", r"zero"]),
    Case("move-nan-quat", ["move-to", "--quat", "nan", "0", "0", "1", "--dry-run"], 2, [r"--quat", r"'nan'"]),
    Case("move-short-quat", ["move-to", "--quat", "1", "0", "0", "--dry-run"], 2, [r"--quat", r"4"]),
    Case("move-look-at-origin", ["move-to", "--look-at", "0", "0", "0", "--dry-run"], 2,
         [r"(?i)look-at", r"origin|head itself"]),
    Case("move-missing-target", ["move-to", "--dry-run"], 2, [r"target", r"--pan", r"--quat", r"--look-at"]),
    Case("move-pan-without-tilt", ["move-to", "--pan", "10", "--dry-run"], 2, [r"--tilt"]),
    Case("move-two-targets", ["move-to", "--pan", "10", "--tilt", "0", "--quat", "1", "0", "0", "0",
                              "--dry-run"], 2, [r"one target", r"--pan", r"--quat"]),
    Case("move-pan-above-limit", ["move-to", "--pan", "200", "--tilt", "0", "--dry-run"], 2,
         [r"pan 200(\.0)? deg", r"above", r"180(\.0)? deg", re.escape(DEFAULT_CONFIG)]),
    Case("move-tilt-above-limit", ["move-to", "--pan", "0", "--tilt", "95", "--dry-run"], 2,
         [r"tilt 95(\.0)? deg", r"above", r"90(\.0)? deg"]),
    Case("move-tilt-below-limit", ["move-to", "--pan", "0", "--tilt", "-91", "--dry-run"], 2,
         [r"tilt -91(\.0)? deg", r"below", r"-90(\.0)? deg"]),
    Case("move-unknown-flag", DRY_MOVE + ["--frobnicate"], 2, [r"--frobnicate"]),
    Case("move-port-and-sim", DRY_MOVE + ["--port", "/dev/ttyUSB0", "--sim"], 2, [r"--sim", r"--port"]),
    # JSON has no infinity: refused before any network is opened (no head needs to answer)
    Case("move-remote-accel-inf", ["move-to", "--pan", "1", "--tilt", "1", "--accel", "inf", "--remote", "cam",
                                   "--connect", "tcp/127.0.0.1:9"], 2, [r"--accel inf", r"--remote"]),
    Case("sim-bogus-fault", ["sim", "--fault", "bogus"], 2, [r"--fault", r"'bogus'", r"KIND:ID@SECONDS"]),
    Case("sim-fault-unknown-kind", ["sim", "--fault", "explode:1@2"], 2, [r"--fault", r"explode", r"unplug"]),
    Case("sim-fault-unknown-servo", ["sim", "--fault", "unplug:9@1"], 2, [r"--fault", r"\b9\b", r"\b1\b.*\b2\b"]),
    Case("sim-drop-rate-2", ["sim", "--drop-rate", "2"], 2, [r"--drop-rate", r"0\.\.1", r"'2'"]),
    Case("sim-corrupt-rate-negative", ["sim", "--corrupt-rate", "-0.1"], 2, [r"--corrupt-rate", r"0\.\.1"]),
    Case("sim-latency-negative", ["sim", "--latency-ms", "-5"], 2, [r"--latency-ms", r">= 0", r"'-5'"]),
    Case("reboot-text-id", ["reboot", "abc"], 2, [r"\bID\b", r"0\.\.252", r"'abc'"]),
    Case("reboot-id-too-big", ["reboot", "300"], 2, [r"\bID\b", r"0\.\.252", r"'300'"]),
    Case("torque-sideways", ["torque", "sideways"], 2, [r"'sideways'", r"\bon\b", r"\boff\b"]),
    Case("run-from-pan-without-dry-run", ["run", "seq.yaml", "--from-pan", "10", "--port", "/dev/null"], 2,
         [r"--from-pan", r"--dry-run"], {"seq.yaml": GOOD_SEQ}),
    Case("move-from-pan-without-dry-run", ["move-to", "--pan", "1", "--tilt", "1", "--from-pan", "3",
                                           "--port", "/dev/null"], 2, [r"--from-pan", r"--dry-run"]),
    Case("move-negative-jerk", DRY_MOVE + ["--jerk", "-1"], 2, [r"--jerk", r"> 0", r"'-1'"]),
    Case("move-unknown-path", DRY_MOVE + ["--path", "straight"], 2,
         [r"--path", r"'straight'", r"great-circle", r"\bjoint\b"]),
    # below the sequence files' typo guards: a MemoryError, a 21 h plan, a 1000 s tick
    Case("move-tiny-speed", DRY_MOVE + ["--speed", "1e-9"], 2, [r"--speed", r"at least 0\.1 deg/s", r"'1e-9'"]),
    Case("move-tiny-accel", DRY_MOVE + ["--accel", "1e-9"], 2, [r"--accel", r"at least 0\.1 deg/s\^2", r"inf"]),
    Case("move-tiny-jerk", DRY_MOVE + ["--jerk", "1e-9"], 2, [r"--jerk", r"at least 1 deg/s\^3", r"'1e-9'"]),
    Case("move-tiny-rate", DRY_MOVE + ["--rate", "0.001"], 2, [r"--rate", r"at least 1 Hz", r"'0\.001'"]),
    Case("move-trace-in-missing-directory", DRY_MOVE + ["--trace", "no/such/dir/t.csv"], 2,
         [r"--trace", r"no/such/dir/t\.csv", r"(?i)no such file|does not exist"]),
    Case("run-plot-in-missing-directory", ["run", "seq.yaml", "--dry-run", "--plot", "no/such/p.png"], 2,
         [r"--plot", r"no/such", r"does not exist"], {"seq.yaml": GOOD_SEQ}),
    Case("sim-link-over-a-regular-file", ["sim", "--link", "regular"], 2, [r"--link", r"regular", r"symlink"],
         {"regular": "not a link\n"}),
    Case("scan-bad-baud", ["scan", "--baud", "12345"], 2, [r"--baud", r"12345", r"1000000"]),
    Case("status-port-and-sim", ["status", "--sim", "--port", "/dev/ttyUSB0"], 2, [r"--port", r"--sim"]),
    Case("status-port-missing", ["status", "--port", "/dev/pantilt-no-such-port"], 1,
         [r"/dev/pantilt-no-such-port", r"(?i)cannot open|not found|no such"]),
    # absurd numbers: bounded, and shown as %g (never 309 digits)
    Case("move-huge-speed", DRY_MOVE + ["--speed", "1e308"], 2,
         [r"--speed 1e\+308 deg/s is above the pan joint's max_velocity_dps 180\b", re.escape(DEFAULT_CONFIG)]),
    Case("move-huge-accel", DRY_MOVE + ["--accel", "1e308"], 2, [r"--accel", r"at most 1e\+06 deg/s\^2", r"inf"]),
    Case("move-huge-jerk", DRY_MOVE + ["--jerk", "1e308"], 2, [r"--jerk", r"at most 1e\+08 deg/s\^3"]),
    Case("move-huge-pan", ["move-to", "--pan", "1e308", "--tilt", "0", "--dry-run"], 2,
         [r"pan 1e\+308 deg is above the pan limit 180(\.0)? deg"]),
    Case("sim-huge-latency", ["sim", "--latency-ms", "1e308"], 2, [r"--latency-ms", r"at most 10000 ms", r"'1e308'"]),
    Case("run-dev-zero", ["run", "/dev/zero", "--dry-run"], 2, [r"/dev/zero: is a device, not a sequence file"]),
    Case("config-dev-zero", DRY_MOVE + ["--config", "/dev/zero"], 2,
         [r"/dev/zero: is a device, not a configuration file"]),
]

# ------------------------------------------------------------------------------- config files
_UNKNOWN = "joints:\n  pan:\n    max_speed: 100\n"
_TYPE = "motion:\n  speed_dps: fast\n"
_MINMAX = "joints:\n  pan:\n    min_deg: 10\n    max_deg: -10\n"
_DUP_ID = "joints:\n  pan:\n    servo_id: 3\n  tilt:\n    servo_id: 3\n"
_FAST = "motion:\n  speed_dps: 200\n"
_SLOW_TILT = "joints:\n  tilt:\n    max_velocity_dps: 30\n"
_YAML = "bus:\n  port: [sim\n"
_BAUD = "bus:\n  baud_rate: 12345\n"
_WATCHDOG = "bus:\n  watchdog_ms: 30\n"
_MODEL = "joints:\n  pan:\n    model: XM999\n"
_DUP_KEY = "motion:\n  speed_dps: 10\n  speed_dps: 20\n"
_DIRECTION = "joints:\n  tilt:\n    direction: 2\n"
_RANGE = "joints:\n  tilt:\n    min_deg: -400\n"
_ACCEL0 = "motion:\n  accel_dps2: 0\n"
_LIST = "- just\n- a list\n"
_ON_EXIT = "joints:\n  pan:\n    on_exit: limp\n"
_PORT = "bus:\n  port: SIM\n"
_QUOTED = 'motion:\n  speed_dps: "45"\n'
_TINY_SPEED = "motion:\n  speed_dps: 1e-9\n"
_FAST_RATE = "motion:\n  control_rate_hz: 100000\n"
_JERK_INF = "motion:\n  accel_dps2: .inf\n  jerk_dps3: 900\n"
_TINY_JOINT_ACCEL = "joints:\n  pan:\n    max_accel_dps2: 1e-9\n"
_FINE_SETTLE = "motion:\n  settle_tolerance_deg: 0.05\n"
_OCTAL = "motion:\n  speed_dps: 045\n"
_DEEP = "bus: " + "[" * 5000 + "]" * 5000 + "\n"
_BOMB = "bus:\n  a0: &a0 [x]\n" + "".join(f"  a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]\n"
                                          for i in range(1, 10))

CONFIG_CASES = [
    cfg("config-unknown-key", _UNKNOWN, loc("head.yaml", line(_UNKNOWN, "max_speed")), r"max_speed",
        r"max_velocity_dps"),
    cfg("config-wrong-type", _TYPE, loc("head.yaml", line(_TYPE, "fast")), r"speed_dps", r"number", r"fast"),
    cfg("config-min-above-max", _MINMAX, loc("head.yaml", line(_MINMAX, "min_deg")), r"min_deg", r"max_deg",
        r"\b10\b", r"-10\b"),
    cfg("config-duplicate-id", _DUP_ID, loc("head.yaml", line(_DUP_ID, "servo_id", 2)), r"servo_id",
        r"\b3\b", r"pan"),
    cfg("config-speed-above-joint-limit", _FAST, loc("head.yaml", line(_FAST, "200")), r"speed_dps",
        r"\b200\b", r"\b180\b"),
    cfg("config-default-speed-above-slow-joint", _SLOW_TILT, loc("head.yaml", line(_SLOW_TILT, "30")),
        r"tilt", r"\b45\b", r"\b30\b"),
    cfg("config-invalid-yaml", _YAML, r"head\.yaml:\d+:", r"YAML"),
    cfg("config-bad-baud", _BAUD, loc("head.yaml", line(_BAUD, "12345")), r"baud_rate", r"12345", r"1000000"),
    cfg("config-watchdog-unit", _WATCHDOG, loc("head.yaml", line(_WATCHDOG, "30")), r"watchdog_ms",
        r"\b30\b", r"\b20\b"),
    cfg("config-unknown-model", _MODEL, loc("head.yaml", line(_MODEL, "XM999")), r"XM999", r"XM430-W350"),
    cfg("config-duplicate-key", _DUP_KEY, loc("head.yaml", line(_DUP_KEY, "speed_dps", 2)), r"speed_dps",
        r"(?i)duplicate", r"line 2\b"),
    cfg("config-bad-direction", _DIRECTION, loc("head.yaml", line(_DIRECTION, "direction")), r"direction",
        r"\b2\b", r"-1"),
    cfg("config-limit-outside-servo-range", _RANGE, loc("head.yaml", line(_RANGE, "-400")), r"min_deg",
        r"-400", r"XM430-W350"),
    cfg("config-zero-accel", _ACCEL0, loc("head.yaml", line(_ACCEL0, "accel_dps2")), r"accel_dps2", r"> 0"),
    cfg("config-root-is-a-list", _LIST, r"head\.yaml:1:", r"(?i)mapping"),
    cfg("config-bad-on-exit", _ON_EXIT, loc("head.yaml", line(_ON_EXIT, "limp")), r"limp", r"hold",
        r"torque_off"),
    cfg("config-port-typo", _PORT, loc("head.yaml", line(_PORT, "SIM")), r"'SIM'", r"\bsim\b"),
    cfg("config-quoted-number", _QUOTED, loc("head.yaml", line(_QUOTED, "speed_dps")), r"speed_dps",
        r"number", r"quoted", r"'45'"),
    cfg("config-tiny-speed", _TINY_SPEED, loc("head.yaml", line(_TINY_SPEED, "1e-9")), r"speed_dps",
        r"at least 0\.1 deg/s"),
    cfg("config-rate-above-bus-maximum", _FAST_RATE, loc("head.yaml", line(_FAST_RATE, "100000")),
        r"control_rate_hz", r"at most 1000 Hz", argv=BUS_MOVE),
    cfg("config-jerk-with-infinite-accel", _JERK_INF, loc("head.yaml", line(_JERK_INF, "jerk_dps3")),
        r"jerk_dps3 900", r"finite", rf"line {line(_JERK_INF, 'accel_dps2')}\b"),
    cfg("config-tiny-joint-accel", _TINY_JOINT_ACCEL, loc("head.yaml", line(_TINY_JOINT_ACCEL, "1e-9")),
        r"joints\.pan\.max_accel_dps2", r"at least 0\.1 deg/s\^2", r"1e-09"),
    cfg("config-settle-below-one-tick", _FINE_SETTLE, loc("head.yaml", line(_FINE_SETTLE, "0.05")),
        r"settle_tolerance_deg 0\.05", r"encoder tick", r"0\.088 deg"),
    cfg("config-leading-zero", _OCTAL, loc("head.yaml", line(_OCTAL, "045")), r"speed_dps", r"leading zero",
        r"octal 37", r"write 45"),
    cfg("config-nested-5000-deep", _DEEP, r"head\.yaml:1:", r"(?i)nest"),
    cfg("config-alias-bomb", _BOMB, r"head\.yaml:\d+:", r"expands through aliases", r"refusing"),
    Case("config-missing-file", DRY_MOVE + ["--config", "nowhere.yaml"], 2,
         [r"nowhere\.yaml", r"(?i)not found|no such file"]),
    Case("config-is-a-directory", DRY_MOVE + ["--config", "."], 2, [r"\.: ", r"directory"]),
    Case("config-missing-through-home", ["home", "--config", "nowhere.yaml"], 2,
         [r"nowhere\.yaml", r"(?i)not found|no such file"]),
    cfg("config-through-run", _MINMAX, loc("head.yaml", line(_MINMAX, "min_deg")), r"min_deg",
        argv=["run", "seq.yaml", "--dry-run"]),
    cfg("config-through-sim", _DUP_ID, loc("head.yaml", line(_DUP_ID, "servo_id", 2)), r"servo_id",
        argv=["sim"]),
]
CONFIG_CASES[-2].files["seq.yaml"] = GOOD_SEQ

# ----------------------------------------------------------------------------- sequence files
_S_KEY = "steps:\n  - move: {pan: 0, tilt: 0}\n    speeed: 10\n"
_S_POSE = "poses:\n  home: {pan: 0, tilt: 0}\nsteps:\n  - move: hom\n"
_S_WAIT = "poses:\n  home: {pan: 0, tilt: 0}\nsteps:\n  - move: home\n  - wait: -1\n"
_S_QUAT = "steps:\n  - move: {quat: [0, 0, 0, 0]}\n"
_S_NORM = "steps:\n  - move: {quat: [1, 1, 0, 0]}\n"
_S_REPEAT = "steps:\n  - repeat: 0\n    steps:\n      - wait: 1\n"
_S_REL = "steps:\n  - move: {pan: 170, tilt: 0}\n  - move: {by: {pan: 20}}\n"
_S_REL_TILT = "steps:\n  - move: {pan: 0, tilt: 80}\n  - repeat: 3\n    steps:\n      - move: {by: {tilt: 5}}\n"
_S_PAN = "steps:\n  - move: {pan: 200, tilt: 0}\n"
_S_POSE_TILT = "poses:\n  sky: {pan: 0, tilt: 120}\nsteps:\n  - move: sky\n"
_S_YAML = "steps:\n  - move: {pan: 10, tilt: 5\n"
_S_TWO = "steps:\n  - move: {pan: 10, tilt: 5, quat: [1, 0, 0, 0]}\n"
_S_SPEED = "steps:\n  - move: {pan: 10, tilt: 5}\n    speed: -5\n"
_S_RATE = "rate: 0\nsteps:\n  - move: {pan: 10, tilt: 5}\n"
_S_LOOK = "steps:\n  - move: {look_at: [0, 0, 0]}\n"
_S_NOSTEPS = "poses:\n  home: {pan: 0, tilt: 0}\n"
_S_DURATION = "steps:\n  - move: {pan: 10, tilt: 5}\n  - move: {pan: 100, tilt: 5}\n    duration: 0.1\n"
_S_TILT_ONLY = "steps:\n  - move: {tilt: 5}\n"
_S_CONFIG = "config: nothere.yaml\nsteps:\n  - wait: 1\n"
_S_LOOP = "loop: 0\nsteps:\n  - wait: 1\n"
_S_CONFIG_DIR = "config: .\nsteps:\n  - wait: 1\n"
_S_SPIN_WAIT = "loop: forever\nsteps:\n  - wait: 0\n"
_S_SPIN_MOVE = "name: fixed\nloop: true\nsteps:\n  - move: {pan: 10, tilt: 5}\n  - wait: 0\n"
_S_SLOW_RATE = "rate: 0.01\nsteps:\n  - move: {pan: 10, tilt: 5}\n"
_S_PATH = "steps:\n  - move: {pan: 10, tilt: 5}\n    path: jiont\n"
_S_TOP_PATH = "path: [joint]\nsteps:\n  - move: {pan: 10, tilt: 5}\n"
_S_WAIT_PATH = "steps:\n  - wait: 1\n    path: joint\n"
_S_SEXAGESIMAL = "steps:\n  - move: {pan: 1:30, tilt: 0}\n"
_S_HEX = "steps:\n  - wait: 0x1e\n"
_S_FAST = "steps:\n  - move: {pan: 10, tilt: 5}\n    speed: 500\n"
_S_BOMB = "steps:\n  - repeat: 1\n    steps: &s0 [{wait: 0.001}]\n" + "".join(
    f"  - repeat: 1\n    steps: &s{i} [" + ", ".join([f"{{repeat: 1, steps: *s{i - 1}}}"] * 10) + "]\n"
    for i in range(1, 10))

SEQUENCE_CASES = [
    seq("seq-unknown-key", _S_KEY, loc("seq.yaml", at(_S_KEY, "speeed")), r"speeed", r"`?speed`?"),
    seq("seq-unknown-pose", _S_POSE, loc("seq.yaml", at(_S_POSE, "hom\n")), r"hom\b", r"home"),
    seq("seq-negative-wait", _S_WAIT, loc("seq.yaml", at(_S_WAIT, "-1")), r"wait", r"-1", r">= 0"),
    seq("seq-zero-quat", _S_QUAT, loc("seq.yaml", at(_S_QUAT, "[0")), r"quat", r"zero"),
    seq("seq-quat-not-unit", _S_NORM, loc("seq.yaml", at(_S_NORM, "[1")), r"quat", r"norm", r"1\.414"),
    seq("seq-repeat-zero", _S_REPEAT, loc("seq.yaml", at(_S_REPEAT, "0\n")), r"repeat", r">= 1", r"\b0\b"),
    seq("seq-relative-leaves-limits", _S_REL, loc("seq.yaml", line(_S_REL, "by")) + r"\d+:",
        r"\+?20 deg", r"\b190\b", r"180 deg"),
    seq("seq-relative-in-repeat-leaves-limits", _S_REL_TILT,
        loc("seq.yaml", line(_S_REL_TILT, "by")) + r"\d+:", r"\b95\b", r"90 deg"),
    seq("seq-target-outside-limits", _S_PAN, loc("seq.yaml", at(_S_PAN, "200")), r"pan 200 deg", r"180 deg"),
    seq("seq-pose-outside-limits", _S_POSE_TILT, loc("seq.yaml", at(_S_POSE_TILT, "120")), r"sky",
        r"tilt 120 deg", r"90 deg"),
    seq("seq-bad-yaml", _S_YAML, r"seq\.yaml:\d+:\d+:", r"YAML"),
    seq("seq-two-target-forms", _S_TWO, loc("seq.yaml", at(_S_TWO, "{pan")), r"pan", r"quat", r"one"),
    seq("seq-negative-speed", _S_SPEED, loc("seq.yaml", at(_S_SPEED, "-5")), r"speed", r"> 0", r"-5"),
    seq("seq-zero-rate", _S_RATE, loc("seq.yaml", at(_S_RATE, "0\n")), r"rate", r"> 0"),
    seq("seq-look-at-origin", _S_LOOK, loc("seq.yaml", at(_S_LOOK, "[0")), r"look_at"),
    seq("seq-no-steps", _S_NOSTEPS, r"seq\.yaml:1:1:", r"steps"),
    seq("seq-duration-too-short", _S_DURATION, loc("seq.yaml", line(_S_DURATION, "pan: 100")) + r"\d+:",
        r"0\.1(00)? s", r"at least"),
    seq("seq-tilt-missing", _S_TILT_ONLY, loc("seq.yaml", at(_S_TILT_ONLY, "{tilt")), r"pan", r"by"),
    seq("seq-config-file-missing", _S_CONFIG, loc("seq.yaml", at(_S_CONFIG, "nothere")), r"nothere\.yaml",
        r"(?i)does not exist|not found"),
    # a forever loop whose passes take no time would spin flat out (50,000 "pass done" lines in 3 s)
    seq("seq-forever-loop-of-zero-waits", _S_SPIN_WAIT, loc("seq.yaml", at(_S_SPIN_WAIT, "forever")),
        r"loop: forever", r"takes no time", r"wait"),
    seq("seq-forever-loop-to-one-pose", _S_SPIN_MOVE, loc("seq.yaml", at(_S_SPIN_MOVE, "true")),
        r"takes no time", r"pan 10 deg, tilt 5 deg", r"go nowhere"),
    Case("seq-forever-loop-to-one-pose-on-the-bus", ["run", "seq.yaml", "--sim"], 2,
         [loc("seq.yaml", at(_S_SPIN_MOVE, "true")), r"takes no time"], {"seq.yaml": _S_SPIN_MOVE}),
    seq("seq-rate-below-minimum", _S_SLOW_RATE, loc("seq.yaml", at(_S_SLOW_RATE, "0.01")), r"rate",
        r"at least 1 Hz"),
    seq("seq-config-is-a-directory", _S_CONFIG_DIR, loc("seq.yaml", at(_S_CONFIG_DIR, ".")), r"directory"),
    seq("seq-loop-zero", _S_LOOP, loc("seq.yaml", at(_S_LOOP, "0\n")), r"loop", r">= 1", r"\b0\b"),
    seq("seq-unknown-path", _S_PATH, loc("seq.yaml", at(_S_PATH, "jiont")), r"path", r"'jiont'",
        r"`great-circle` or `joint`", r"did you mean `joint`"),
    seq("seq-top-level-path-not-text", _S_TOP_PATH, loc("seq.yaml", at(_S_TOP_PATH, "[joint]")), r"path",
        r"a list", r"`great-circle` or `joint`"),
    seq("seq-path-on-a-wait", _S_WAIT_PATH, loc("seq.yaml", at(_S_WAIT_PATH, "path")), r"`path`", r"wait step"),
    seq("seq-base-60", _S_SEXAGESIMAL, loc("seq.yaml", at(_S_SEXAGESIMAL, "1:30")), r"pan", r"base 60",
        r"decimal"),
    seq("seq-hexadecimal", _S_HEX, loc("seq.yaml", at(_S_HEX, "0x1e")), r"wait", r"hexadecimal", r"\(30\)"),
    seq("seq-speed-above-joint-limit", _S_FAST, loc("seq.yaml", at(_S_FAST, "500")),
        r"step speed 500 deg/s is above the pan joint's max_velocity_dps 180\b", re.escape(DEFAULT_CONFIG)),
    seq("seq-alias-bomb", _S_BOMB, r"seq\.yaml:\d+:\d+:", r"expands through aliases"),
    Case("seq-missing-file", ["run", "nowhere.yaml", "--dry-run"], 2,
         [r"nowhere\.yaml", r"(?i)not found|no such file"]),
]

# ----------------------------------------------------------------- output files (--trace, --plot)
# Real moves (--sim) are among them: the path must be refused before the bus opens.
OUTPUT_CASES = [
    Case("move-trace-is-a-directory", DRY_MOVE + ["--trace", "."], 2, [r"--trace \.", r"directory"]),
    Case("move-trace-is-a-directory-on-the-bus", BUS_MOVE + ["--trace", "."], 2, [r"--trace \.", r"directory"]),
    Case("move-trace-in-missing-directory-on-the-bus", BUS_MOVE + ["--trace", "no/such/t.csv"], 2,
         [r"--trace", r"no/such/t\.csv", r"does not exist"]),
    Case("move-trace-is-the-config", DRY_MOVE + ["--config", "head.yaml", "--trace", "head.yaml"], 2,
         [r"--trace head\.yaml", r"configuration file"], {"head.yaml": "motion:\n  speed_dps: 40\n"}),
    Case("home-trace-is-a-directory", ["home", "--sim", "--trace", "."], 2, [r"--trace \.", r"directory"]),
    Case("home-trace-in-missing-directory", ["home", "--sim", "--trace", "no/such/t.csv"], 2,
         [r"--trace", r"does not exist"]),
    Case("run-trace-is-a-directory", ["run", "seq.yaml", "--dry-run", "--trace", "."], 2,
         [r"--trace \.", r"directory"], {"seq.yaml": GOOD_SEQ}),
    Case("run-trace-is-the-sequence", ["run", "seq.yaml", "--dry-run", "--trace", "seq.yaml"], 2,
         [r"--trace seq\.yaml", r"sequence file"], {"seq.yaml": GOOD_SEQ}),
    Case("run-plot-is-the-sequence-on-the-bus", ["run", "seq.yaml", "--sim", "--plot", "./seq.yaml"], 2,
         [r"--plot \./seq\.yaml", r"sequence file"], {"seq.yaml": GOOD_SEQ}),
    Case("run-trace-is-the-sequences-config", ["run", "seq.yaml", "--dry-run", "--trace", "head.yaml"], 2,
         [r"--trace head\.yaml", r"configuration file"],
         {"seq.yaml": "config: head.yaml\n" + GOOD_SEQ, "head.yaml": "motion:\n  speed_dps: 40\n"}),
    Case("run-trace-and-plot-the-same-file", ["run", "seq.yaml", "--dry-run", "--trace", "p.png",
                                              "--plot", "p.png"], 2, [r"--trace", r"--plot", r"p\.png"],
         {"seq.yaml": GOOD_SEQ}),
    Case("run-plot-pdf", ["run", "seq.yaml", "--dry-run", "--plot", "p.pdf"], 2,
         [r"--plot p\.pdf", r"\.png"], {"seq.yaml": GOOD_SEQ}),
    Case("run-plot-svg-on-the-bus", ["run", "seq.yaml", "--sim", "--plot", "p.svg"], 2,
         [r"--plot p\.svg", r"\.png"], {"seq.yaml": GOOD_SEQ}),
    Case("run-plot-txt", ["run", "seq.yaml", "--dry-run", "--plot", "p.txt"], 2,
         [r"--plot p\.txt", r"\.png"], {"seq.yaml": GOOD_SEQ}),
    Case("run-plot-without-extension", ["run", "seq.yaml", "--dry-run", "--plot", "p"], 2,
         [r"--plot p:", r"\.png"], {"seq.yaml": GOOD_SEQ}),
    Case("run-plot-is-a-directory", ["run", "seq.yaml", "--dry-run", "--plot", "."], 2,
         [r"--plot \.", r"directory"], {"seq.yaml": GOOD_SEQ}),
    # never onto the bus: the port itself, any device
    Case("move-trace-is-the-port", ["move-to", "--pan", "1", "--tilt", "1", "--port", "/dev/null",
                                    "--trace", "/dev/null"], 2, [r"--trace /dev/null is the bus port /dev/null"]),
    Case("move-trace-is-the-port-not-yet-there", ["move-to", "--pan", "1", "--tilt", "1", "--port",
                                                  "./bus-to-be", "--trace", "bus-to-be"], 2,
         [r"--trace bus-to-be is the bus port \./bus-to-be"]),
    Case("run-trace-is-a-device", ["run", "seq.yaml", "--sim", "--trace", "/dev/null"], 2,
         [r"--trace /dev/null: is a device, not a file"], {"seq.yaml": GOOD_SEQ}),
    Case("home-trace-is-a-device", ["home", "--sim", "--trace", "/dev/zero"], 2,
         [r"--trace /dev/zero: is a device, not a file"]),
]

# ------------------------------------------------ targets no start can reach: refused before the bus
def limit_at(line_number: str) -> str:
    """Regex for the `(head.yaml:N)` a limit message ends with."""
    return rf"\(head\.yaml:{line_number}\)"


_TILT_45 = "joints:\n  tilt:\n    min_deg: -45\n    max_deg: 45\n"
_PAN_FROM_5 = "joints:\n  pan:\n    min_deg: 5\n    max_deg: 90\n"
TARGET_CASES = [
    Case("move-pan-above-limit-on-the-bus", ["move-to", "--pan", "200", "--tilt", "0", "--sim"], 2,
         [r"pan 200(\.0)? deg", r"above", r"180(\.0)? deg", re.escape(DEFAULT_CONFIG)]),
    cfg("move-look-at-below-tilt-limit-on-the-bus", _TILT_45, r"tilt -90(\.0)? deg", r"below",
        r"-45(\.0)? deg", limit_at(line(_TILT_45, "min_deg")),
        argv=["move-to", "--look-at", "0", "0", "-1", "--sim"]),
    cfg("move-look-at-limit-names-config-line", _TILT_45, limit_at(line(_TILT_45, "max_deg")),
        r"tilt 90(\.0)? deg", argv=["move-to", "--look-at", "0", "0", "2", "--dry-run"]),
    cfg("move-quat-unreachable-on-the-bus", _TILT_45, r"tilt 90(\.0)? deg", r"above",
        limit_at(line(_TILT_45, "max_deg")),
        argv=["move-to", "--quat", "0.7071068", "0", "-0.7071068", "0", "--sim"]),   # boresight up
    cfg("home-outside-the-limits", _PAN_FROM_5, r"home pan 0(\.0)? deg", r"below", r"5(\.0)? deg",
        limit_at(line(_PAN_FROM_5, "min_deg")), argv=["home", "--sim"]),
    # the first dry run on such a head: say which flag gives the start
    cfg("move-dry-run-start-outside-limits", _PAN_FROM_5, r"dry run starts at pan 0 deg", r"--from-pan",
        limit_at(line(_PAN_FROM_5, "min_deg"))),
    cfg("run-dry-run-start-outside-limits", _PAN_FROM_5, r"dry run starts at pan 0 deg", r"--from-pan",
        limit_at(line(_PAN_FROM_5, "min_deg")), argv=["run", "seq.yaml", "--dry-run"]),
    Case("move-quat-not-unit", ["move-to", "--quat", "2", "0", "0", "0", "--dry-run"], 2,
         [r"--quat", r"norm 2\b", r"0\.01"]),
    Case("move-quat-not-unit-on-the-bus", ["move-to", "--quat", "0.9", "0", "-0.38", "0", "--sim"], 2,
         [r"--quat", r"norm 0\.9769", r"0\.01"]),
]

next(c for c in TARGET_CASES if c.id == "run-dry-run-start-outside-limits").files["seq.yaml"] = GOOD_SEQ

_DEFAULT_TEXT = open(DEFAULT_CONFIG, encoding="utf-8").read()
_PAN_MAX_LINE = line(_DEFAULT_TEXT, "max_deg: 180.0")
_TILT_MAX_LINE = line(_DEFAULT_TEXT, "max_deg: 90.0")

MESSAGE_CASES = [
    # The sequence-file reader refuses rates above 1000 Hz ("a bus cannot stream two servos faster");
    # the same number on the command line is accepted and planned.
    Case("move-rate-above-bus-maximum", DRY_MOVE + ["--rate", "100000"], 2, [r"--rate", r"100000", r"1000 Hz"]),
    # The start angle came from --from-pan: the message must name that flag.
    Case("move-from-pan-outside-limits", ["move-to", "--pan", "0", "--tilt", "0", "--dry-run",
                                          "--from-pan", "500"], 2, [r"--from-pan", r"500", r"180"]),
    # ... and `pantilt run` blames the first step of the file (seq.yaml:2:11) for a bad --from-pan.
    Case("run-from-pan-outside-limits", ["run", "seq.yaml", "--dry-run", "--from-pan", "500"], 2,
         [r"--from-pan", r"500", r"180"], {"seq.yaml": GOOD_SEQ}),
    # STYLE.md: "tilt 95.0 deg is above the tilt limit 90.0 deg (config/pantilt.yaml:14)": the limit's file:line.
    Case("move-tilt-limit-names-config-line", ["move-to", "--pan", "0", "--tilt", "95", "--dry-run"], 2,
         [rf"{re.escape(DEFAULT_CONFIG)}:{_TILT_MAX_LINE}\b"]),
    Case("move-pan-limit-names-config-line", ["move-to", "--pan", "200", "--tilt", "0", "--dry-run"], 2,
         [rf"{re.escape(DEFAULT_CONFIG)}:{_PAN_MAX_LINE}\b"]),
]

CASES = CLI_CASES + CONFIG_CASES + SEQUENCE_CASES + OUTPUT_CASES + TARGET_CASES + MESSAGE_CASES


class _Hung(Exception):
    pass


def _hung(signum, frame):
    raise _Hung("a bad-input case did not return within 30 s (did it start serving or moving?)")


def run_in_process(argv, capsys):
    """`cli.main(argv)` -> (exit code, stdout, stderr); argparse's SystemExit counts as an exit code.
    A case that starts serving or moving instead of refusing is stopped after 30 s and fails."""
    previous = signal.signal(signal.SIGALRM, _hung)
    signal.alarm(30)
    try:
        code = cli.main(list(argv))
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    out, err = capsys.readouterr()
    return code, out, err


def test_the_table_is_large_and_covers_every_entry_point():
    assert len(CASES) >= 30
    assert len({case.id for case in CASES}) == len(CASES)
    commands = {case.argv[0] for case in CASES if case.argv}
    assert {"move-to", "run", "sim", "reboot", "torque", "status", "scan", "home"} <= commands
    assert len(CONFIG_CASES) >= 7 and len(SEQUENCE_CASES) >= 8


def record_bus_actions(monkeypatch) -> list[str]:
    """The HeadBus calls that switch torque or send goals, recorded (and still done) as they happen."""
    from pantilt.drivers.head_bus import HeadBus

    actions: list[str] = []
    for name in ("start", "set_torque", "write_goal_deg", "prepare_goal_deg"):
        original = getattr(HeadBus, name)

        def recorded(self, *args, _name=name, _original=original, **kwargs):
            actions.append(_name)
            return _original(self, *args, **kwargs)
        monkeypatch.setattr(HeadBus, name, recorded)
    return actions


@pytest.mark.parametrize("case", CASES, ids=[case.id for case in CASES])
def test_bad_input(case, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    for name, text in case.files.items():
        (tmp_path / name).write_text(text, encoding="utf-8")
    moved = record_bus_actions(monkeypatch)
    code, out, err = run_in_process(case.argv, capsys)
    assert "Traceback" not in err + out
    assert code == case.code, err
    lines = [text for text in err.splitlines() if text.strip()]
    assert len(lines) == 1, f"expected one line on stderr, got: {err!r}"
    assert len(lines[0]) < 1000, f"a line of {len(lines[0])} characters: {lines[0][:400]!r}"   # no 309 digits
    for pattern in case.expect:
        assert re.search(pattern, err), f"{pattern!r} not in {err!r}"
    assert moved == [], f"refused only after {moved} on the bus"
    for name, text in case.files.items():   # no input file was overwritten by an output flag
        assert (tmp_path / name).read_text(encoding="utf-8") == text, f"{name} was overwritten"


# A few as real processes: the exit code reaches the shell, and still no traceback.
SUBPROCESS_IDS = ["move-nan-pan", "config-min-above-max", "seq-relative-leaves-limits", "sim-bogus-fault",
                  "status-port-missing", "unknown-command"]


@pytest.mark.slow
@pytest.mark.parametrize("case_id", SUBPROCESS_IDS)
def test_bad_input_exit_code_reaches_the_shell(case_id, tmp_path):
    case = next(c for c in CASES if c.id == case_id)
    for name, text in case.files.items():
        (tmp_path / name).write_text(text, encoding="utf-8")
    result = subprocess.run([sys.executable, "-m", "pantilt.controller", *case.argv], cwd=tmp_path,
                            capture_output=True, text=True, timeout=60)
    assert "Traceback" not in result.stderr + result.stdout
    assert result.returncode == case.code, result.stderr
    for pattern in case.expect:
        assert re.search(pattern, result.stderr), f"{pattern!r} not in {result.stderr!r}"


def test_speed_limit_message_does_not_cite_a_line_the_limit_is_not_on(tmp_path, monkeypatch, capsys):
    # motion.speed_dps 200 in a file that does not set max_velocity_dps: the limit is the default 180,
    # so "(line 1)" (the top of the file) points the user at nothing.
    monkeypatch.chdir(tmp_path)
    (tmp_path / "head.yaml").write_text("motion:\n  speed_dps: 200\n", encoding="utf-8")
    code, _, err = run_in_process(DRY_MOVE + ["--config", "head.yaml"], capsys)
    assert code == 2
    assert not re.search(r"\(line 1\)", err), err


def test_the_session_opens_the_trace_before_the_bus(tmp_path, monkeypatch):
    # Any command that reaches the session with a trace it cannot write must fail before the bus
    # opens (the commands check the path first; this is the session's own guarantee).
    from pantilt.controller.cli import bus_run
    from pantilt.controller.errors import UsageError
    from pantilt.controller.runtime import session
    from pantilt.controller.settings.model import DEFAULT_HEAD

    opened = []
    monkeypatch.setattr(session, "open_head_bus", lambda head, **kwargs: opened.append(head))
    with pytest.raises(UsageError, match="cannot write the trace"):
        bus_run.execute_timeline(DEFAULT_HEAD, lambda pan, tilt: None, trace_path=str(tmp_path))
    assert opened == []
