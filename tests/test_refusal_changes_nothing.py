"""A refused command changes nothing on the head: every check that can refuse runs before anything
is written (issue 10, item 1).

The head is left holding at tilt 40 deg by an earlier session; then each command is run with a
configuration or a target that must be refused. Two independent witnesses say nothing changed:
the emulator's log of every write it took from the bus stays empty, and every register of both
servos (EEPROM, RAM and the present position) reads as before.
"""
import pytest
from conftest import head_on, virtual_head_bus

from pantilt.controller.cli import app as cli
from pantilt.controller.runtime import sim_factory
from pantilt.controller.settings.model import DEFAULT_HEAD

HOLD_PAN_DEG, HOLD_TILT_DEG = 20.0, 40.0
TICKS_PER_DEG = 4096 / 360          # X-series: 0.087890625 deg per tick (e-Manual)


def hold_at(sim, pan_deg, tilt_deg, timeout_s=20.0):
    """A session that moved the head to (pan, tilt) and left it holding there (on_exit: hold)."""
    with virtual_head_bus(head_on("sim"), sim) as bus:
        bus.start()
        deadline = bus.clock() + timeout_s
        while True:
            bus.write_goal_deg(pan_deg, tilt_deg)
            reading = bus.read_present()
            if not reading.stale and not reading.moving and abs(reading.pan_deg - pan_deg) < 0.1 \
                    and abs(reading.tilt_deg - tilt_deg) < 0.1:
                break
            assert bus.clock() < deadline, reading
            bus.sleep(0.005)
        bus.apply_exit_policy()


def registers(sim):
    """Every register of every servo but the clock, as a READ sees it."""
    return {servo.servo_id: {reg.name: servo.read_register(reg.name) for reg in servo.table.registers
                             if reg.name != "Realtime Tick"}
            for servo in sim.servos}


@pytest.fixture
def holding():
    """The head holding at (HOLD_PAN_DEG, HOLD_TILT_DEG): one emulator on virtual time behind port
    `sim` for the whole test (every command in this process opens it again)."""
    with sim_factory.virtual_sim(sim_factory.VirtualSim(shared=True)) as virtual:
        sim = virtual.build(DEFAULT_HEAD)
        hold_at(sim, HOLD_PAN_DEG, HOLD_TILT_DEG)
        yield sim


def config(tmp_path, text):
    path = tmp_path / "head.yaml"
    path.write_text(text)
    return str(path)


TILT_MAX_30 = "joints:\n  tilt:\n    min_deg: -30\n    max_deg: 30\n    on_exit: torque_off\n"
TILT_MIN_50 = "joints:\n  tilt:\n    min_deg: 50\n    max_deg: 90\n"
PAN_MAX_10 = "joints:\n  pan:\n    min_deg: -90\n    max_deg: 10\n"
TILT_IS_XL430 = "joints:\n  tilt:\n    model: XL430-W250\n"
TILT_ID_7 = "joints:\n  tilt:\n    servo_id: 7\n"
TORQUE_OFF_ON_EXIT = "joints:\n  pan:\n    on_exit: torque_off\n  tilt:\n    on_exit: torque_off\n"
# From pan 0 (where `run` checks it before the bus opens) +170 is within the limits; from the
# real start, pan 20, it is not: refused by the plan made from the surveyed start.
BY_170 = "steps:\n  - move: {by: {pan: 170}}\n"

# (command line with CONFIG / SEQ placeholders, config text, exit code, fragment of the message)
REFUSALS = {
    "tilt above a new max_deg (move-to)": (["move-to", "--pan", "0", "--tilt", "10", "--config", "CONFIG"],
                                           TILT_MAX_30, 2, "CONFIG:4: tilt (servo 2) is at 40.0 deg, above "
                                                           "joints.tilt.max_deg 30 (limits -30..30 deg)"),
    "tilt below a new min_deg (move-to)": (["move-to", "--pan", "0", "--tilt", "60", "--config", "CONFIG"],
                                           TILT_MIN_50, 2, "CONFIG:3: tilt (servo 2) is at 40.0 deg, below "
                                                           "joints.tilt.min_deg 50"),
    "pan above a new max_deg (move-to)": (["move-to", "--pan", "0", "--tilt", "0", "--config", "CONFIG"],
                                          PAN_MAX_10, 2, "CONFIG:4: pan (servo 1) is at 20.0 deg, above "
                                                         "joints.pan.max_deg 10"),
    "home": (["home", "--config", "CONFIG"], TILT_MAX_30, 2, "above joints.tilt.max_deg 30"),
    "run": (["run", "SEQ", "--config", "CONFIG"], TILT_MAX_30, 2, "above joints.tilt.max_deg 30"),
    "torque on": (["torque", "on", "--config", "CONFIG"], TILT_MAX_30, 2, "above joints.tilt.max_deg 30"),
    "a plan that cannot start from where the head is": (["run", "SEQ", "--config", "CONFIG"],
                                                        TORQUE_OFF_ON_EXIT, 2, "pan"),
    "tilt is another model": (["move-to", "--pan", "0", "--tilt", "0", "--config", "CONFIG"],
                              TILT_IS_XL430, 1, "servo 2 (tilt) is XM430-W350"),
    "no servo at tilt's ID": (["move-to", "--pan", "0", "--tilt", "0", "--config", "CONFIG"],
                              TILT_ID_7, 1, "no servo answers at ID 7 (tilt)"),
}


@pytest.mark.slow   # about a second or more of emulator time or examples
@pytest.mark.parametrize("case", list(REFUSALS))
def test_a_refusal_changes_nothing_on_the_head(case, holding, tmp_path, capsys):
    argv, text, code, message = REFUSALS[case]
    path = config(tmp_path, text)
    seq = tmp_path / "seq.yaml"
    seq.write_text(BY_170)
    argv = [{"CONFIG": path, "SEQ": str(seq)}.get(arg, arg) for arg in argv] + ["--port", "sim"]
    before = registers(holding)
    for servo in holding.servos:
        servo.write_log = []
    assert cli.main(argv) == code
    err = capsys.readouterr().err
    assert message.replace("CONFIG", path) in err
    assert len(err.strip().splitlines()) == 1, err
    assert {servo.servo_id: servo.write_log for servo in holding.servos} == {1: [], 2: []}
    assert registers(holding) == before
    tilt = holding.servo(2)
    assert tilt.read_register("Torque Enable") == 1          # still holding, not limp
    assert tilt.read_register("Present Position") == pytest.approx(2048 + HOLD_TILT_DEG * TICKS_PER_DEG, abs=2)


def test_a_latched_hardware_error_on_one_servo_leaves_the_other_untouched(holding, capsys):
    holding.servo(2).inject_hardware_error("overheat")     # Shutdown includes it: tilt goes limp
    before = registers(holding)
    for servo in holding.servos:
        servo.write_log = []
    assert cli.main(["move-to", "--pan", "0", "--tilt", "0", "--port", "sim"]) == 1
    assert "servo 2 (tilt)" in capsys.readouterr().err
    assert holding.servo(1).write_log == [] and holding.servo(2).write_log == []
    assert registers(holding) == before


@pytest.mark.slow   # about a second or more of emulator time or examples
def test_after_a_refusal_a_fitting_configuration_still_moves(holding, tmp_path, capsys):
    # the refusal left nothing half-done: the same head, a configuration that fits, moves
    assert cli.main(["move-to", "--pan", "0", "--tilt", "10", "--config", config(tmp_path, TILT_MAX_30),
                     "--port", "sim"]) == 2
    assert cli.main(["move-to", "--pan", "0", "--tilt", "10", "--port", "sim"]) == 0
    assert "arrived" in capsys.readouterr().out
