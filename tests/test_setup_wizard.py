"""`pantilt setup --sim`: the wizard on an emulated head out of the box (every servo at ID 1, 57600
baud, their replies colliding), answered from a file or a terminal, on virtual time in this
process (`virtual_sim`), the emulated hand turning the servos (`hand:` in the answers).

The expected configuration is worked out from what the hand did (degrees turned, from the horns'
starting tick 2048 of the packaged configuration), not from the wizard's code: ticks = 2048 +
turned_deg * 4096 / 360 (X-series, README's ticks table)."""
from __future__ import annotations

import json

import pytest
import yaml
from cli_run import run_in_process
from setup_dialogue import holding, interrupted_at, questions_in, typed

from pantilt.controller.cli import app
from pantilt.controller.runtime import sim_factory

TICKS_PER_DEG = 4096 / 360
START_TICKS = 2048          # the packaged configuration's zero_offset_ticks: where the emulated horns start

# A user with a factory-new head: the tilt servo unplugged while the pan one is set up, the head
# turned left 20 deg and up 15, the zero found 10 deg left and 12 deg down of where it started,
# then each end, then back to about the middle for the test move.
ANSWERS = {
    "pan_alone": {"hand": "tilt unplug"},
    "tilt_connected": {"hand": "tilt plug"},
    "turned_left": {"hand": "pan 20"},
    "turned_up": {"hand": "tilt 15"},
    "zero": {"hand": "pan -10, tilt -27"},           # pan +10, tilt -12 deg from the start
    "pan_left_end": {"hand": "pan 100"},            # +100 deg from the zero
    "pan_right_end": {"hand": "pan -190"},          # -90
    "tilt_up_end": {"hand": "tilt 70"},             # +70
    "tilt_down_end": {"hand": "tilt -100"},         # -30
    "centred": {"hand": "pan 90, tilt 30"},
}


def write_answers(path, answers) -> str:
    path.write_text("".join(f"{key}: {json.dumps(value)}\n" for key, value in answers.items()))   # a line a step
    return str(path)


@pytest.fixture
def shared_sim():
    """Port `sim` on virtual time, one emulator for every open: the wizard's, then move-to's."""
    with sim_factory.virtual_sim(sim_factory.VirtualSim(shared=True)) as sim:
        yield sim


def physical(sim):
    """The emulated servos by the joint they physically drive (the order the wizard's emulator was built in)."""
    pan, tilt = sim.buses[0].servos
    return pan, tilt


def test_factory_new_head_to_a_working_move_to(tmp_path, shared_sim):
    out = tmp_path / "head.yaml"
    result = run_in_process("setup", "--sim", "--answers", write_answers(tmp_path / "a.yaml", ANSWERS),
                            "--out", out)
    assert result.returncode == 0, result.stderr
    assert "Several servos answer as ID 1 at 57600 baud" in result.stdout
    config = yaml.safe_load(out.read_text())
    assert config["bus"] == {"port": "sim", "baud_rate": 1_000_000, "protocol": 2.0}
    pan, tilt = config["joints"]["pan"], config["joints"]["tilt"]
    assert (pan["servo_id"], tilt["servo_id"]) == (1, 2)
    assert (pan["direction"], tilt["direction"]) == (1, 1)
    assert pan["zero_offset_ticks"] == pytest.approx(START_TICKS + 10 * TICKS_PER_DEG, abs=1)
    assert tilt["zero_offset_ticks"] == pytest.approx(START_TICKS - 12 * TICKS_PER_DEG, abs=1)
    # the ends a 2 deg margin inside (one tick of reading either way)
    assert (pan["min_deg"], pan["max_deg"]) == pytest.approx((-88.0, 98.0), abs=0.15)
    assert (tilt["min_deg"], tilt["max_deg"]) == pytest.approx((-28.0, 68.0), abs=0.15)
    servo_pan, servo_tilt = physical(shared_sim)
    assert (servo_pan.servo_id, servo_tilt.servo_id) == (1, 2)
    assert servo_pan.read_register("Baud Rate") == servo_tilt.read_register("Baud Rate") == 3   # 1 Mbps

    moved = run_in_process("move-to", "--config", out, "--pan", "30", "--tilt", "20")
    assert moved.returncode == 0, moved.stderr
    assert servo_pan.read_register("Present Position") == pytest.approx(
        pan["zero_offset_ticks"] + 30 * TICKS_PER_DEG, abs=6)       # settle tolerance 0.5 deg
    assert servo_tilt.read_register("Present Position") == pytest.approx(
        tilt["zero_offset_ticks"] + 20 * TICKS_PER_DEG, abs=6)


def test_swapped_connectors_and_reversed_horns(tmp_path, shared_sim):
    """The user leaves the TILT servo connected when asked for the pan one (it gets ID 1), and
    both horns turn the other way: the wizard swaps the IDs and writes direction -1."""
    answers = dict(ANSWERS, pan_alone={"hand": "pan unplug"}, tilt_connected={"hand": "pan plug"},
                   turned_left={"hand": "pan -20"}, turned_up={"hand": "tilt -15"},
                   zero={"hand": "pan 20, tilt 15"},
                   pan_left_end={"hand": "pan -100"}, pan_right_end={"hand": "pan 190"},
                   tilt_up_end={"hand": "tilt -70"}, tilt_down_end={"hand": "tilt 100"},
                   centred={"hand": "pan -90, tilt -30"})
    out = tmp_path / "head.yaml"
    result = run_in_process("setup", "--sim", "--answers", write_answers(tmp_path / "a.yaml", answers), "--out", out)
    assert result.returncode == 0, result.stderr
    assert "swapping IDs" in result.stdout
    config = yaml.safe_load(out.read_text())["joints"]
    assert (config["pan"]["direction"], config["tilt"]["direction"]) == (-1, -1)
    servo_pan, servo_tilt = physical(shared_sim)
    assert (servo_pan.servo_id, servo_tilt.servo_id) == (1, 2)
    assert (config["pan"]["min_deg"], config["pan"]["max_deg"]) == pytest.approx((-88.0, 98.0), abs=0.15)

    moved = run_in_process("move-to", "--config", out, "--pan", "30", "--tilt", "20")
    assert moved.returncode == 0, moved.stderr
    assert servo_pan.read_register("Present Position") == pytest.approx(START_TICKS - 30 * TICKS_PER_DEG, abs=6)
    assert servo_tilt.read_register("Present Position") == pytest.approx(START_TICKS - 20 * TICKS_PER_DEG, abs=6)


def torque_of(sim) -> list[int]:
    return [servo.read_register("Torque Enable") for servo in sim.buses[0].servos]


@pytest.mark.parametrize("answers, line, message", [
    ({"baud_rate": 12345}, 1, "baud_rate: expected one of 9600, 57600"),
    ({"pan_id": 1, "tilt_id": 1}, 2, "tilt_id: ID 1 is the pan servo's already"),
    ({"pan_id": "pan"}, 1, "pan_id: expected a servo ID 0..252, got 'pan'"),
    ({"turnd_left": ""}, 1, "unknown step 'turnd_left'"),
    (dict(ANSWERS, turned_left="yes"), 3, "turned_left: press Enter (an empty line) once done, got 'yes'"),
    (dict(ANSWERS, turned_left={"hand": "pan 2"}), 3, "turned_left: no servo turned by 5 deg or more"),
    (dict(ANSWERS, turned_left={"hand": "pan 20, tilt 20"}), 3, "turned_left: both servos turned"),
    (dict(ANSWERS, pan_left_end={"hand": "pan -30"}), 6, "pan_left_end: pan is at -30."),
    (dict(ANSWERS, pan_alone={}), 1, "pan_alone: not exactly one servo answers as ID 1 at 57600 baud"),
    ({k: v for k, v in ANSWERS.items() if k != "pan_alone"}, None,
     "pan_alone (not in the file: Enter): not exactly one servo answers as ID 1"),
    (dict(ANSWERS, zero={"hand": "wrist 3"}), 5, "zero: hand: no servo named 'wrist'"),
    (dict(ANSWERS, confirm_limits="maybe"), 11, "confirm_limits: expected y or n, got 'maybe'"),
])
def test_a_nonsense_answer_in_a_file_is_its_line_and_exit_2(tmp_path, shared_sim, answers, line, message):
    out = tmp_path / "head.yaml"
    result = run_in_process("setup", "--sim", "--answers", write_answers(tmp_path / "a.yaml", answers), "--out", out)
    assert result.returncode == 2, result.stdout
    error, = result.stderr.splitlines()
    where = f"{tmp_path / 'a.yaml'}:{line}: " if line else f"{tmp_path / 'a.yaml'}: "
    assert error.startswith(f"pantilt setup: error: {where}{message}"), error
    assert not out.exists()
    if shared_sim.buses:          # a file refused before the emulator started leaves none
        assert torque_of(shared_sim) == [0, 0]


def test_an_answers_file_that_cannot_be_read_is_the_only_thing_said(tmp_path, shared_sim):
    out = tmp_path / "head.yaml"
    result = run_in_process("setup", "--sim", "--answers", tmp_path / "missing.yaml", "--out", out)
    assert result.returncode == 2 and result.stdout == "", result.stdout
    assert result.stderr == (f"pantilt setup: error: --answers {tmp_path / 'missing.yaml'}: cannot read it: "
                             "No such file or directory\n")
    assert not out.exists()


# The whole dialogue typed at a terminal (with the emulated hand's `hand ...` lines), nonsense included.
TYPED = ["fast", "", "", "0", "", "hand tilt unplug", "", "hand tilt plug", "", "hand pan 20", "", "hand tilt 15", "",
         "hand pan -10, tilt -27", "", "hand pan 100", "", "hand pan -190", "", "hand tilt 70", "", "hand tilt -100",
         "", "sure", "y", "", "hand pan 90, tilt 30", "now", ""]
QUESTIONS = questions_in(TYPED)


def test_a_user_answering_nonsense_at_a_terminal_is_asked_again(tmp_path, shared_sim):
    result = run_in_process("setup", "--sim", "--out", tmp_path / "head.yaml", stdin=typed(TYPED))
    assert result.returncode == 0, result.stderr
    assert "baud_rate: expected one of 9600, 57600, 115200, 1000000, 2000000, 3000000, 4000000, got 'fast'; " \
           "try again" in result.stdout
    assert "tilt_id: ID 1 is the pan servo's already" not in result.stdout
    assert "confirm_limits: expected y or n, got 'sure'; try again" in result.stdout
    assert "centred: press Enter (an empty line) once done, got 'now'; try again" in result.stdout
    config = yaml.safe_load((tmp_path / "head.yaml").read_text())["joints"]
    assert (config["pan"]["servo_id"], config["tilt"]["servo_id"]) == (1, 0)    # Enter, then "0" for the tilt ID


@pytest.mark.parametrize("answered", range(QUESTIONS))
def test_ctrl_c_at_any_step_leaves_torque_off_and_writes_nothing(tmp_path, monkeypatch, capsys, answered):
    """The emulated servos start with torque on (a head left holding); Ctrl-C at question N."""
    monkeypatch.setattr("sys.stdin", interrupted_at(TYPED, answered))
    with sim_factory.virtual_sim(sim_factory.VirtualSim(prepare=holding)) as sim:
        code = app.main(["setup", "--sim", "--out", str(tmp_path / "head.yaml")])
    err = capsys.readouterr().err
    assert code == 130, err
    assert "stopped by SIGINT" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []           # no configuration, no temporary file
    assert torque_of(sim) == [0, 0]


def test_an_existing_file_is_replaced_only_with_force_and_kept(tmp_path, shared_sim):
    out = tmp_path / "head.yaml"
    out.write_text("# mine\n")
    answers = write_answers(tmp_path / "a.yaml", ANSWERS)
    refused = run_in_process("setup", "--sim", "--answers", answers, "--out", out)
    assert refused.returncode == 2
    assert "--out" in refused.stderr and "exists; add --force" in refused.stderr
    assert out.read_text() == "# mine\n" and shared_sim.buses == []   # refused before anything started
    replaced = run_in_process("setup", "--sim", "--answers", answers, "--out", out, "--force")
    assert replaced.returncode == 0, replaced.stderr
    assert (tmp_path / "head.yaml.bak").read_text() == "# mine\n"
    assert yaml.safe_load(out.read_text())["joints"]["pan"]["servo_id"] == 1


def test_hand_entries_are_refused_on_a_real_port(tmp_path):
    answers = write_answers(tmp_path / "a.yaml", {"turned_left": {"hand": "pan 20"}})
    result = run_in_process("setup", "--port", "/dev/nonexistent-pantilt", "--answers", answers,
                            "--out", tmp_path / "head.yaml")
    assert result.returncode == 2
    assert f"{tmp_path / 'a.yaml'}:1: turned_left: hand: only with --sim" in result.stderr


def test_no_bus_named_is_refused():
    result = run_in_process("setup")
    assert result.returncode == 2 and "give the bus: --port PATH" in result.stderr


@pytest.mark.slow       # the real wire: `pantilt sim --factory-new --hand` in a process of its own, ~30 s of scans
@pytest.mark.contract
def test_the_wizard_on_a_pty_with_the_hand_socket(tmp_path):
    """A user at the wizard (its questions answered here) whose hands are `pantilt sim --hand`."""
    import socket
    import subprocess
    import sys

    from pantilt.controller.setup.wire import SetupWire
    from pantilt.controller.setup.wizard import SetupOptions, run_setup

    hand_path = str(tmp_path / "hand.sock")
    proc = subprocess.Popen([sys.executable, "-m", "pantilt.controller", "sim", "--factory-new", "--hand", hand_path],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        pty = proc.stdout.readline().strip()
        with socket.socket(socket.AF_UNIX) as hand:
            hand.settimeout(30)
            hand.connect(hand_path)
            replies = hand.makefile("r")     # closed below: it holds the socket's fd open

            def ask(question, check):
                for action in ANSWERS.get(question.key, {}).get("hand", "").split(","):
                    if action.strip():
                        joint, what = action.split()
                        command = ({"joint": joint, "plug": what == "plug"} if what in ("plug", "unplug")
                                   else {"joint": joint, "turn_deg": float(what)})
                        hand.sendall(json.dumps(command).encode() + b"\n")
                        assert json.loads(replies.readline()) == {"ok": True}
                return check(question.default)

            said = []
            try:
                result = run_setup(SetupWire(pty, pty), SetupOptions(port=pty, out=str(tmp_path / "head.yaml")), ask,
                                   said.append)
            finally:
                replies.close()
    finally:
        proc.send_signal(2)
        assert proc.wait(timeout=20) == 0
        proc.stdout.close()
        proc.stderr.close()
    assert result.status is not None and result.status.ok, said
    config = yaml.safe_load((tmp_path / "head.yaml").read_text())
    assert config["bus"] == {"port": pty, "baud_rate": 1_000_000, "protocol": 2.0}
    assert config["joints"]["pan"]["zero_offset_ticks"] == pytest.approx(START_TICKS + 10 * TICKS_PER_DEG, abs=1)


def test_servos_set_up_before_are_moved_in_place(tmp_path):
    """A head set up elsewhere: one servo at ID 2, 115200 baud, the other at ID 1 already at 1 Mbps
    (in the way of the pan ID): parked, then both at 1 and 2, 1 Mbps, read back."""
    from pantilt.controller.setup.answers import FileAnswers
    from pantilt.controller.setup.emulator import hand_action
    from pantilt.controller.setup.wire import SetupWire
    from pantilt.controller.setup.wizard import ANSWER_KEYS, SetupOptions, run_setup
    from pantilt.sim.hand import Hand
    from pantilt.sim.servo import ServoSpec
    from pantilt.sim.virtual import VirtualBus

    bus = VirtualBus([ServoSpec(2, position_ticks=START_TICKS), ServoSpec(1, position_ticks=START_TICKS)],
                     baud_rate=115200, match_baud=True)
    bus.servos[1].write_register("Baud Rate", 3)                   # 1 Mbps
    answers = {key: value for key, value in ANSWERS.items() if key not in ("pan_alone", "tilt_connected")}
    text = "".join(f"{key}: {json.dumps(value)}\n" for key, value in dict(answers, trial_move="n").items())
    with bus:
        ask = FileAnswers("a.yaml", text, ANSWER_KEYS, hand_action(Hand(bus, ("pan", "tilt")))).ask
        said = []
        result = run_setup(SetupWire(bus, "the bus"), SetupOptions(port="/dev/ttyX", out=str(tmp_path / "h.yaml")),
                           ask, said.append)
    assert any("parked at ID 200" in line for line in said), said
    assert [(s.servo_id, s.baud_value) for s in bus.servos] == [(1, 3), (2, 3)]
    assert (result.config.pan.servo_id, result.config.tilt.servo_id) == (1, 2) and result.status is None


def test_ctrl_c_while_scanning_or_moving_leaves_torque_off(tmp_path, monkeypatch, capsys):
    """Ctrl-C lands during the scan (step 1), or during the test move (step 7: the file is written
    by then, the head stops within its limits, then torque goes off)."""
    from pantilt.controller.runtime.head import Head
    from pantilt.controller.setup import trial_move, wire

    real_scan, scans = wire.SetupPort.who_answers, []

    def scan_then_ctrl_c(port, *args, **kwargs):
        scans.append((port.baud_rate, port.protocol))
        if len(scans) == 5:              # 9600 (2.0, 1.0), 57600 (2.0, 1.0), then at 115200
            raise KeyboardInterrupt
        return real_scan(port, *args, **kwargs)

    monkeypatch.setattr(wire.SetupPort, "who_answers", scan_then_ctrl_c)
    with sim_factory.virtual_sim(sim_factory.VirtualSim(prepare=holding)) as sim:
        code = app.main(["setup", "--sim", "--answers", write_answers(tmp_path / "a.yaml", ANSWERS),
                         "--out", str(tmp_path / "head.yaml")])
    assert code == 130 and not (tmp_path / "head.yaml").exists()
    assert scans[-1] == (115200, 2)
    assert torque_of(sim) == [0, 0]         # found so far (both, colliding at 57600): let go at once

    monkeypatch.setattr(wire.SetupPort, "who_answers", real_scan)
    real_move = Head.move_to

    def move_then_ctrl_c(self, *args, **kwargs):
        real_move(self, *args, **kwargs)
        raise KeyboardInterrupt

    monkeypatch.setattr(trial_move.Head, "move_to", move_then_ctrl_c)
    with sim_factory.virtual_sim() as sim:
        code = app.main(["setup", "--sim", "--answers", write_answers(tmp_path / "a.yaml", ANSWERS),
                         "--out", str(tmp_path / "head.yaml")])
    assert code == 130, capsys.readouterr().err
    assert torque_of(sim) == [0, 0]


def test_answers_from_standard_input(tmp_path, shared_sim):
    text = "".join(f"{key}: {json.dumps(value)}\n" for key, value in dict(ANSWERS, trial_move="n").items())
    result = run_in_process("setup", "--sim", "--answers", "-", "--out", tmp_path / "head.yaml", stdin=text)
    assert result.returncode == 0, result.stderr
    assert "(<stdin>:3, hand: pan 20)" in result.stdout
    assert yaml.safe_load((tmp_path / "head.yaml").read_text())["joints"]["tilt"]["servo_id"] == 2
    bad = run_in_process("setup", "--sim", "--answers", "-", "--out", tmp_path / "other.yaml", stdin="zero: [1, 2]\n")
    assert bad.returncode == 2 and "<stdin>:1: zero: expected an answer or {answer: ..., hand: ...}" in bad.stderr
    deep = run_in_process("setup", "--sim", "--answers", "-", "--out", tmp_path / "other.yaml",
                          stdin="zero: " + "[" * 5000 + "\n")
    assert deep.returncode == 2 and "<stdin>:1: not valid YAML" in deep.stderr      # no RecursionError


def test_a_port_that_is_not_there_is_one_line_and_exit_1(tmp_path):
    result = run_in_process("setup", "--port", tmp_path / "ttyUSB9", "--out", tmp_path / "head.yaml", stdin="")
    assert result.returncode == 1
    error, = result.stderr.splitlines()
    assert error.startswith(f"pantilt setup: error: cannot open port {tmp_path / 'ttyUSB9'}: no such device"), error
    assert not (tmp_path / "head.yaml").exists()


def test_docs_list_the_steps_the_wizard_prints(tmp_path, shared_sim):
    """docs/setup.md's numbered steps are the wizard's `Step N/M` lines, as many and in order."""
    import re
    from pathlib import Path

    result = run_in_process("setup", "--sim", "--answers", write_answers(tmp_path / "a.yaml", ANSWERS),
                            "--out", tmp_path / "head.yaml")
    assert result.returncode == 0, result.stderr
    printed = re.findall(r"^Step (\d+)/(\d+): ", result.stdout, re.MULTILINE)
    total = int(printed[0][1])
    assert [int(n) for n, _ in printed] == list(range(1, total + 1)) and {m for _, m in printed} == {str(total)}
    doc = (Path(__file__).parent.parent / "docs" / "setup.md").read_text()
    listed = re.findall(r"^(\d+)\. \*\*", doc.split("## Answers from a file")[0], re.MULTILINE)
    assert [int(n) for n in listed] == list(range(1, total + 1)), listed
    assert f"its {total} steps as `Step N/{total}`" in doc


def test_status_on_the_emulator_says_so_in_one_line_on_stderr(virtual_sim):
    moved = run_in_process("move-to", "--sim", "--pan", "5", "--tilt", "0")
    note = moved.stdout.splitlines()[0]
    assert moved.returncode == 0 and note == "pantilt: on the embedded simulated bus (port: sim), not a real head"
    table = run_in_process("status", "--sim")
    assert table.returncode == 0, table.stderr
    # the note first, once; then status's own notes (a new emulator's position limits are its own)
    assert table.stderr.splitlines()[0] == note and table.stderr.count(note) == 1 and note not in table.stdout
    assert table.stdout.startswith("bus sim")
    document = run_in_process("status", "--json")           # the packaged configuration: port sim
    assert document.returncode == 0 and document.stderr.splitlines()[0] == note
    assert json.loads(document.stdout)["ok"] is True
