"""`pantilt setup --sim --config FILE` on Protocol 1.0 heads: factory-new AX-12A servos (ID 1 at 1 Mbps)
and MX-28 on 1.0 firmware (ID 1 at 57600), set up end to end on virtual time in this process, the
emulated hand turning them; and a bus of a 1.0 and a 2.0 servo refused.

The expected values are the e-Manual's, not the wizard's: AX-12A 1023 ticks over 300 deg, centre
512; MX-28 4096 a turn, centre 2048; Baud Rate register 2 Mbps / (value + 1): 1 = 1 Mbps, 34 =
57600; ID at address 3, Baud Rate at 4, Model Number at 0 (AX-12A 12, MX-28 29). Registers are
read back with the SDK's own Protocol 1.0 PacketHandler, an independent client of the emulator."""
from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import yaml
from cli_run import run_in_process
from dynamixel_sdk import COMM_SUCCESS, PacketHandler
from setup_dialogue import holding, interrupted_at, questions_in, typed

from pantilt.controller.cli import app
from pantilt.controller.runtime import sim_factory
from pantilt.drivers.transport import open_link

ROOT = Path(__file__).parent.parent
AX12 = ROOT / "config" / "ax12_head.yaml"
ID_ADDRESS, BAUD_ADDRESS, MODEL_ADDRESS, MAX_TORQUE_ADDRESS = 3, 4, 0, 14
MODELS = {   # model: (ticks per deg, centre tick, model number, factory baud rate)
    "AX-12A": (1023 / 300, 512, 12, 1_000_000),
    "MX-28": (4096 / 360, 2048, 29, 57600),
}
BAUD_CODE = {1_000_000: 1, 57600: 34, 115200: 16}
# the same user as tests/test_setup_wizard.py: the zero 10 deg left and 12 deg down of where the
# horns start (their centre tick), then the ends +100/-90 (pan) and +70/-30 (tilt) from the zero
ANSWERS = {
    "pan_alone": {"hand": "tilt unplug"},
    "tilt_connected": {"hand": "tilt plug"},
    "turned_left": {"hand": "pan 20"},
    "turned_up": {"hand": "tilt 15"},
    "zero": {"hand": "pan -10, tilt -27"},
    "pan_left_end": {"hand": "pan 100"},
    "pan_right_end": {"hand": "pan -190"},
    "tilt_up_end": {"hand": "tilt 70"},
    "tilt_down_end": {"hand": "tilt -100"},
    "centred": {"hand": "pan 90, tilt 30"},
}


def head_config(tmp_path, model: str) -> Path:
    """config/ax12_head.yaml, or the same head built of MX-28 (1.0 firmware) servos."""
    if model == "AX-12A":
        return AX12
    text = AX12.read_text().replace("AX-12A", "MX-28").replace("zero_offset_ticks: 512", "zero_offset_ticks: 2048")
    path = tmp_path / "mx28_head.yaml"
    path.write_text(text.replace("min_deg: -150.0", "min_deg: -180.0").replace("max_deg: 150.0", "max_deg: 180.0"))
    return path


def write_answers(path, answers) -> str:
    path.write_text("".join(f"{key}: {json.dumps(value)}\n" for key, value in answers.items()))
    return str(path)


@pytest.fixture
def shared_sim():
    """Port `sim` on virtual time, one emulator for every open: the wizard's, then move-to's."""
    with sim_factory.virtual_sim(sim_factory.VirtualSim(shared=True)) as sim:
        yield sim


def sdk_read(bus, baud_rate: int, servo_id: int, address: int, size: int = 1) -> int:
    """A register read by the SDK's Protocol 1.0 PacketHandler on the emulator (at `baud_rate`)."""
    bus.start()
    link = open_link(bus, baud_rate, protocol=1)
    try:
        handler = PacketHandler(1.0)
        read = handler.read1ByteTxRx if size == 1 else handler.read2ByteTxRx
        value, result, _ = read(link.port, servo_id, address)
        assert result == COMM_SUCCESS, handler.getTxRxResult(result)
        return value
    finally:
        link.close()


@pytest.mark.parametrize("model, baud_rate", [("AX-12A", 57600), ("MX-28", 1_000_000)])
def test_factory_new_protocol1_head_to_a_working_move_to(tmp_path, shared_sim, model, baud_rate):
    per_deg, centre, number, factory_baud = MODELS[model]
    out = tmp_path / "head.yaml"
    answers = dict(ANSWERS, baud_rate=baud_rate)
    result = run_in_process("setup", "--sim", "--config", head_config(tmp_path, model),
                            "--answers", write_answers(tmp_path / "a.yaml", answers), "--out", out)
    assert result.returncode == 0, result.stderr + result.stdout
    assert f"Several servos answer as ID 1 at {factory_baud} baud" in result.stdout
    config = yaml.safe_load(out.read_text())
    assert config["bus"] == {"port": "sim", "baud_rate": baud_rate, "protocol": 1.0}
    pan, tilt = config["joints"]["pan"], config["joints"]["tilt"]
    assert (pan["servo_id"], tilt["servo_id"], pan["model"], tilt["model"]) == (1, 2, model, model)
    assert (pan["direction"], tilt["direction"]) == (1, 1)
    assert pan["zero_offset_ticks"] == pytest.approx(centre + 10 * per_deg, abs=1)
    assert tilt["zero_offset_ticks"] == pytest.approx(centre - 12 * per_deg, abs=1)
    tick_deg = 1 / per_deg                                            # one tick of reading either way
    assert (pan["min_deg"], pan["max_deg"]) == pytest.approx((-88.0, 98.0), abs=tick_deg + 0.1)
    assert (tilt["min_deg"], tilt["max_deg"]) == pytest.approx((-28.0, 68.0), abs=tick_deg + 0.1)
    bus = shared_sim.buses[0]
    for servo_id in (1, 2):            # the SDK's view: the new ID answers, at the new rate, with the new code
        assert sdk_read(bus, baud_rate, servo_id, ID_ADDRESS) == servo_id
        assert sdk_read(bus, baud_rate, servo_id, BAUD_ADDRESS) == BAUD_CODE[baud_rate]
        assert sdk_read(bus, baud_rate, servo_id, MODEL_ADDRESS, 2) == number
    bus.close()

    moved = run_in_process("move-to", "--config", out, "--pan", "30", "--tilt", "20")
    assert moved.returncode == 0, moved.stderr
    servo_pan, servo_tilt = bus.servos                    # built in the configuration's order: pan, tilt
    assert servo_pan.read_register("Present Position") == pytest.approx(pan["zero_offset_ticks"] + 30 * per_deg,
                                                                        abs=0.5 * per_deg + 1)
    assert servo_tilt.read_register("Present Position") == pytest.approx(tilt["zero_offset_ticks"] + 20 * per_deg,
                                                                         abs=0.5 * per_deg + 1)


def test_a_factory_new_ax12_head_says_where_the_parked_pan_servo_ends(tmp_path, shared_sim):
    """Both AX-12A at ID 1, 1 Mbps, the pan one's target: it waits at ID 200 while the tilt servo
    leaves ID 1, and the last word on it is its real ID (it once stopped at "ID 200")."""
    answers = write_answers(tmp_path / "a.yaml", dict(ANSWERS, trial_move="n"))
    result = run_in_process("setup", "--sim", "--config", AX12, "--answers", answers, "--out", tmp_path / "h.yaml")
    assert result.returncode == 0, result.stderr + result.stdout
    said = [line.strip() for line in result.stdout.splitlines() if line.strip().startswith("pan servo:")]
    assert said == ["pan servo: ID 200 at 1000000 baud (read back), parked there until the tilt servo leaves ID 1",
                    "pan servo: ID 1 at 1000000 baud (read back)"], said
    assert [servo.servo_id for servo in shared_sim.buses[0].servos] == [1, 2]


def test_swapped_and_reversed_ax12_servos(tmp_path, shared_sim):
    """The TILT servo left connected when asked for the pan one, both horns the other way round:
    the IDs are swapped and both directions are -1, and move-to moves the right servo the right way."""
    per_deg, centre, _, _ = MODELS["AX-12A"]
    answers = dict(ANSWERS, pan_alone={"hand": "pan unplug"}, tilt_connected={"hand": "pan plug"},
                   turned_left={"hand": "pan -20"}, turned_up={"hand": "tilt -15"}, zero={"hand": "pan 20, tilt 15"},
                   pan_left_end={"hand": "pan -100"}, pan_right_end={"hand": "pan 190"},
                   tilt_up_end={"hand": "tilt -70"}, tilt_down_end={"hand": "tilt 100"},
                   centred={"hand": "pan -90, tilt -30"})
    out = tmp_path / "head.yaml"
    result = run_in_process("setup", "--sim", "--config", AX12,
                            "--answers", write_answers(tmp_path / "a.yaml", answers), "--out", out)
    assert result.returncode == 0, result.stderr
    assert "swapping IDs" in result.stdout
    joints = yaml.safe_load(out.read_text())["joints"]
    assert (joints["pan"]["direction"], joints["tilt"]["direction"]) == (-1, -1)
    servo_pan, servo_tilt = shared_sim.buses[0].servos
    assert (servo_pan.servo_id, servo_tilt.servo_id) == (1, 2)
    moved = run_in_process("move-to", "--config", out, "--pan", "30", "--tilt", "20")
    assert moved.returncode == 0, moved.stderr
    assert servo_pan.read_register("Present Position") == pytest.approx(centre - 30 * per_deg, abs=0.5 * per_deg + 1)
    assert servo_tilt.read_register("Present Position") == pytest.approx(centre - 20 * per_deg, abs=0.5 * per_deg + 1)


STOPS_DEG = {"pan": (-100.0, 95.0), "tilt": (-30.0, 70.0)}    # of each servo's position from its centre tick
CAP_PERCENT = 25.0
STOP_ANSWERS = {"pan_alone": {"hand": "tilt unplug"}, "tilt_connected": {"hand": "tilt plug"},
                "turned_left": {"hand": "pan 20"}, "turned_up": {"hand": "tilt 15"},
                "zero": {"hand": "pan -20, tilt -15"},          # back at the centre: joint deg = stop deg
                "centred": ""}


def stops_for(model: str):
    per_deg, centre, _, _ = MODELS[model]

    def with_stops(bus):
        for servo, (low, high) in zip(bus.servos, STOPS_DEG.values()):
            servo.set_hard_stops(centre + low * per_deg, centre + high * per_deg)
            servo.write_log = []
    return with_stops


def torque_within_the_cap(writes, cap_units: int) -> bool:
    """Replay a servo's writes: while its Max Torque was lowered (the search), whenever its torque
    was on, Torque Limit and Max Torque were at most the cap. True when it searched at all."""
    held = {"Torque Enable": 0, "Max Torque": 1023, "Torque Limit": 1023}
    searched = False
    for name, value in writes:
        held[name] = value
        if held["Torque Enable"] and held["Max Torque"] < 1023:
            searched = True
            assert held["Torque Limit"] <= cap_units and held["Max Torque"] <= cap_units, held
    return searched


@pytest.mark.parametrize("model", ["AX-12A", "MX-28"])
def test_find_limits_on_protocol1_within_half_a_degree_of_the_stops_at_capped_torque(tmp_path, model):
    out = tmp_path / "head.yaml"
    with sim_factory.virtual_sim(sim_factory.VirtualSim(prepare=stops_for(model))) as sim:
        result = run_in_process("setup", "--sim", "--config", head_config(tmp_path, model), "--find-limits",
                                "--max-torque-percent", CAP_PERCENT, "--margin-deg", "0.1",
                                "--answers", write_answers(tmp_path / "a.yaml", STOP_ANSWERS), "--out", out)
    assert result.returncode == 0, result.stderr + result.stdout
    joints = yaml.safe_load(out.read_text())["joints"]
    for name, (low, high) in STOPS_DEG.items():
        assert low < joints[name]["min_deg"] <= low + 0.5, (name, joints[name])
        assert high - 0.5 <= joints[name]["max_deg"] < high, (name, joints[name])
    peaks = [float(p) for p in re.findall(r"peak load ([\d.]+) % of its torque", result.stdout)]
    assert len(peaks) == 2 and all(0.8 * CAP_PERCENT <= peak <= CAP_PERCENT for peak in peaks), result.stdout
    cap_units = int(CAP_PERCENT / 100 * 1023)
    for servo in sim.buses[0].servos:
        assert torque_within_the_cap(servo.write_log, cap_units)
        assert servo.read_register("Max Torque") == 1023           # its own back


def test_calibrate_finds_an_ax12_heads_limits_non_interactively(tmp_path):
    config = tmp_path / "head.yaml"
    config.write_text(AX12.read_text())
    new = tmp_path / "new.yaml"
    with sim_factory.virtual_sim(sim_factory.VirtualSim(prepare=stops_for("AX-12A"))):
        result = run_in_process("calibrate", "--config", config, "--limits", "--find-limits", "--yes", "--out", new)
    assert result.returncode == 0, result.stderr + result.stdout
    joints = yaml.safe_load(new.read_text())["joints"]
    for name, (low, high) in STOPS_DEG.items():     # the default margin, 2 deg
        assert low < joints[name]["min_deg"] <= low + 2.5 and high - 2.5 <= joints[name]["max_deg"] < high
    assert "(the old one kept" not in result.stdout and config.read_text() == AX12.read_text()


@pytest.mark.parametrize("answers, line, message", [
    ({"baud_rate": 2_000_000}, 1, "baud_rate: expected one of 9600, 57600, 115200, 1000000, got '2000000'"),
    (dict(ANSWERS, turned_up={"hand": "pan 20"}), 4, "turned_up: the pan servo turned, not the tilt one"),
    (dict(ANSWERS, tilt_up_end={"hand": "tilt -20"}), 8,     # -20 deg within an AX tick (0.29 deg)
     r"tilt_up_end: tilt is at -(19\.[7-9]|20\.[0-3]) deg; this end must be positive"),
    (dict(ANSWERS, pan_alone={}), 1, "pan_alone: not exactly one servo answers as ID 1 at 1000000 baud"),
])
def test_a_nonsense_answer_on_an_ax12_head_is_its_line_and_exit_2(tmp_path, shared_sim, answers, line, message):
    out = tmp_path / "head.yaml"
    result = run_in_process("setup", "--sim", "--config", AX12,
                            "--answers", write_answers(tmp_path / "a.yaml", answers), "--out", out)
    assert result.returncode == 2, result.stdout
    error, = result.stderr.splitlines()
    assert re.match(re.escape(f"pantilt setup: error: {tmp_path / 'a.yaml'}:{line}: ") + message, error), error
    assert not out.exists()
    assert [servo.read_register("Torque Enable") for servo in shared_sim.buses[0].servos] == [0, 0]


def test_bad_flags_of_a_protocol1_setup_are_one_line(tmp_path):
    for args, message in [(("--max-torque-percent", "95"), "--max-torque-percent: expected a share"),
                          (("--max-torque-percent", "x"), "--max-torque-percent: expected a share"),
                          (("--config", "/nonexistent/head.yaml"), "/nonexistent/head.yaml")]:
        result = run_in_process("setup", "--sim", "--out", tmp_path / "head.yaml", *args)
        assert result.returncode == 2 and message in result.stderr, (args, result.stderr)
        # argparse: its usage line and the error line
        assert len(result.stderr.strip().splitlines()) <= 2 and "Traceback" not in result.stderr
    real = run_in_process("setup", "--port", "/dev/nonexistent-pantilt", "--config", AX12, "--out", tmp_path / "h.yaml")
    assert real.returncode == 2 and "--config: only with --sim" in real.stderr
    assert not (tmp_path / "head.yaml").exists()


TYPED = ["", "", "", "hand tilt unplug", "", "hand tilt plug", "", "hand pan 20", "", "hand tilt 15", "",
         "hand pan -10, tilt -27", "", "hand pan 100", "", "hand pan -190", "", "hand tilt 70", "",
         "hand tilt -100", "", "y", "y", "hand pan 90, tilt 30", ""]
QUESTIONS = questions_in(TYPED)


@pytest.mark.parametrize("answered", range(QUESTIONS))
def test_ctrl_c_at_any_question_on_an_ax12_head_leaves_torque_off_and_writes_nothing(tmp_path, monkeypatch, capsys,
                                                                                      answered):
    monkeypatch.setattr("sys.stdin", interrupted_at(TYPED, answered))
    with sim_factory.virtual_sim(sim_factory.VirtualSim(prepare=holding)) as sim:
        code = app.main(["setup", "--sim", "--config", str(AX12), "--out", str(tmp_path / "head.yaml")])
    err = capsys.readouterr().err
    assert code == 130, err
    assert "stopped by SIGINT" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []
    assert [servo.read_register("Torque Enable") for servo in sim.buses[0].servos] == [0, 0]


def test_the_whole_typed_dialogue_on_an_ax12_head_ends_in_a_configuration(tmp_path, shared_sim, monkeypatch):
    """TYPED answers every question (the Ctrl-C test's premise)."""
    result = run_in_process("setup", "--sim", "--config", AX12, "--out", tmp_path / "head.yaml",
                            stdin=typed(TYPED))
    assert result.returncode == 0, result.stderr
    assert yaml.safe_load((tmp_path / "head.yaml").read_text())["bus"]["protocol"] == 1.0


def test_a_bus_of_a_protocol1_and_a_protocol2_servo_is_refused_naming_both(tmp_path):
    """An XM430-W350 and an AX-12A, both factory-new, on one wire (`sim.mixed.MixedWire`)."""
    from pantilt.controller.errors import BusError
    from pantilt.controller.setup.wire import SetupWire
    from pantilt.controller.setup.wizard import SetupOptions, run_setup
    from pantilt.sim.mixed import MixedWire
    from pantilt.sim.servo import ServoSpec
    from pantilt.sim.servo1 import ServoSpec1
    from pantilt.sim.virtual import VirtualBus, VirtualClock

    clock = VirtualClock()
    wire = MixedWire([VirtualBus([ServoSpec(1)], baud_rate=57600, clock=clock, match_baud=True),
                      VirtualBus([ServoSpec1(1, "AX-12A")], baud_rate=1_000_000, clock=clock, match_baud=True)])
    asked = []
    with wire:
        for servo in wire.servos:
            servo.write_register("Torque Enable", 1)
        with pytest.raises(BusError) as refused:
            run_setup(SetupWire(wire, "/dev/ttyUSB0"), SetupOptions(port="/dev/ttyUSB0", out=str(tmp_path / "h.yaml")),
                      lambda question, check: asked.append(question.key), lambda text: None)
        assert [servo.read_register("Torque Enable") for servo in wire.servos] == [0, 0]
    message = str(refused.value)
    assert "\n" not in message and message.startswith("Protocol 1.0 and 2.0 servos share /dev/ttyUSB0")
    assert "ID 1 AX-12A at 1000000 baud on Protocol 1.0" in message
    assert "ID 1 XM430-W350 at 57600 baud on Protocol 2.0" in message
    assert asked == [] and list(tmp_path.iterdir()) == []


def test_pantilt_sim_refuses_hard_stops_outside_an_ax12s_range(tmp_path):
    result = run_in_process("sim", "--config", AX12, "--hard-stop", "1:-160:40")
    assert result.returncode == 2 and "--hard-stop 1:-160:40: outside AX-12A's" in result.stderr, result.stderr


def test_ctrl_c_while_an_ax12_pushes_into_a_stop_puts_its_torque_back_and_writes_nothing(tmp_path, monkeypatch,
                                                                                        capsys):
    from pantilt.controller.setup import stop_drives

    real_sample, samples = stop_drives.TorqueDrive.sample, []

    def sample_then_ctrl_c(drive, last):
        samples.append(drive.sid)
        if len(samples) == 40:            # pushing the pan servo towards its positive stop
            raise KeyboardInterrupt
        return real_sample(drive, last)

    monkeypatch.setattr(stop_drives.TorqueDrive, "sample", sample_then_ctrl_c)
    with sim_factory.virtual_sim(sim_factory.VirtualSim(prepare=stops_for("AX-12A"))) as sim:
        code = app.main(["setup", "--sim", "--config", str(AX12), "--find-limits",
                         "--answers", write_answers(tmp_path / "a.yaml", STOP_ANSWERS),
                         "--out", str(tmp_path / "head.yaml")])
    assert code == 130, capsys.readouterr().err
    assert not (tmp_path / "head.yaml").exists()
    pan = sim.buses[0].servos[0]
    assert torque_within_the_cap(pan.write_log, int(30 / 100 * 1023))     # it had started pushing
    for servo in sim.buses[0].servos:
        assert servo.read_register("Torque Enable") == 0
        assert (servo.read_register("Max Torque"), servo.read_register("Torque Limit")) == (1023, 1023)


def test_ax12_servos_set_up_before_are_moved_in_place(tmp_path):
    """One AX-12A at ID 2, 57600 baud, the other at ID 1, 1 Mbps (in the way of the pan ID): parked,
    then both at 1 and 2, 1 Mbps (Baud Rate 1), read back."""
    from pantilt.controller.setup.answers import FileAnswers
    from pantilt.controller.setup.emulator import hand_action
    from pantilt.controller.setup.wire import SetupWire
    from pantilt.controller.setup.wizard import ANSWER_KEYS, SetupOptions, run_setup
    from pantilt.sim.hand import Hand
    from pantilt.sim.servo1 import ServoSpec1
    from pantilt.sim.virtual import VirtualBus

    bus = VirtualBus([ServoSpec1(2, "AX-12A"), ServoSpec1(1, "AX-12A")], baud_rate=57600, match_baud=True)
    bus.servos[1].write_register("Baud Rate", 1)                   # 1 Mbps
    answers = {key: value for key, value in ANSWERS.items() if key not in ("pan_alone", "tilt_connected")}
    text = "".join(f"{key}: {json.dumps(value)}\n" for key, value in dict(answers, trial_move="n").items())
    with bus:
        ask = FileAnswers("a.yaml", text, ANSWER_KEYS, hand_action(Hand(bus, ("pan", "tilt")))).ask
        said: list[str] = []
        result = run_setup(SetupWire(bus, "the bus"), SetupOptions(port="/dev/ttyX", out=str(tmp_path / "h.yaml")),
                           ask, said.append)
        assert [sdk_read(bus, 1_000_000, servo_id, BAUD_ADDRESS) for servo_id in (1, 2)] == [1, 1]
    assert any("parked at ID 200" in line for line in said), said
    assert [servo.servo_id for servo in bus.servos] == [1, 2]
    assert (result.config.pan.servo_id, result.config.tilt.servo_id) == (1, 2)
    assert int(result.config.bus.protocol) == 1 and result.status is None
