"""Ticks <-> degrees and register tables, against the e-Manual's published figures."""
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from pantilt.drivers.control_table import load_model, model_name_of_number, model_numbers
from pantilt.drivers.registers import registers_for
from pantilt.drivers.units import JointUnits, model_units

DEG_PER_TICK = 0.087890625        # e-Manual X-series: 360 / 4096
RPM_PER_VELOCITY_UNIT = 0.229     # e-Manual X-series Present Velocity unit


def test_model_numbers_from_the_sdk_list():
    assert model_numbers()["XM430-W350"] == 1020
    assert model_numbers()["XL430-W250"] == 1060
    assert model_name_of_number(1020) == "XM430-W350"
    assert model_name_of_number(9999) is None


def test_x_series_scale_matches_emanual():
    units = model_units("XM430-W350")
    assert units.ticks_per_deg == pytest.approx(1 / DEG_PER_TICK)
    assert (units.min_ticks, units.max_ticks, units.center_ticks) == (0, 4095, 2048)
    assert units.velocity_dps_per_unit == pytest.approx(RPM_PER_VELOCITY_UNIT * 360 / 60, rel=1e-3)  # 0.229 is rounded


@pytest.mark.parametrize("name, address, size", [
    ("Return Delay Time", 9, 1), ("Drive Mode", 10, 1), ("Operating Mode", 11, 1),
    ("Max Position Limit", 48, 4), ("Min Position Limit", 52, 4), ("Torque Enable", 64, 1),
    ("Hardware Error Status", 70, 1), ("Bus Watchdog", 98, 1), ("Profile Acceleration", 108, 4),
    ("Profile Velocity", 112, 4), ("Goal Position", 116, 4), ("Moving", 122, 1),
    ("Present Velocity", 128, 4), ("Present Position", 132, 4), ("Present Input Voltage", 144, 2),
    ("Present Temperature", 146, 1),
])
def test_register_addresses_match_emanual(name, address, size):
    reg = registers_for("XM430-W350")[name]
    assert (reg.address, reg.size) == (address, size)


def test_unknown_register_names_the_model():
    with pytest.raises(KeyError, match="XM430-W350 has no register named 'Goal Warp'"):
        registers_for("XM430-W350")["Goal Warp"]


def test_signed_decoding():
    regs = registers_for("XM430-W350")
    assert regs["Present Position"].decode(0xFFFFFFFF) == -1
    assert regs["Present Velocity"].decode(0x80000000) == -(1 << 31)
    assert regs["Present Temperature"].decode(0xFF) == 255
    assert regs["Goal Position"].to_bytes(-2) == [0xFE, 0xFF, 0xFF, 0xFF]
    with pytest.raises(ValueError):
        regs["Torque Enable"].encode(256)


def test_block_spans_moving_to_present_position():
    regs = registers_for("XM430-W350")
    block = regs.block("Moving", "Present Velocity", "Present Position")
    assert (block.address, block.length) == (122, 14)
    data = [0] * 14
    data[0] = 1
    data[6:10] = (-45).to_bytes(4, "little", signed=True)
    data[10:14] = (3000).to_bytes(4, "little", signed=True)
    assert block.decode(data) == {"Moving": 1, "Present Velocity": -45, "Present Position": 3000}


def test_default_joint_conversions():
    pan = JointUnits("XM430-W350", 2048, 1, -180, 180)
    assert pan.deg_to_ticks(0) == 2048
    assert pan.deg_to_ticks(90) == 3072
    assert pan.deg_to_ticks(-180) == 0
    assert pan.ticks_to_deg(1024) == pytest.approx(-90)
    assert (pan.min_limit_ticks, pan.max_limit_ticks) == (0, 4095)
    assert pan.goal_ticks(180) == 4095           # the closing tick of the turn, inside the register
    assert pan.velocity_to_dps(100) == pytest.approx(100 * 0.229 * 6, rel=1e-3)


def test_reversed_joint_with_offset():
    tilt = JointUnits("XM430-W350", 1000, -1, -60, 30)
    assert tilt.deg_to_ticks(10) == round(1000 - 10 / DEG_PER_TICK)
    assert (tilt.min_limit_ticks, tilt.max_limit_ticks) == (tilt.deg_to_ticks(30), tilt.deg_to_ticks(-60))
    assert tilt.velocity_to_dps(10) < 0
    assert tilt.dps_to_velocity(tilt.velocity_to_dps(37)) == 37


@given(st.floats(-180, 180), st.integers(1000, 3000), st.sampled_from([1, -1]))
def test_round_trip_within_half_a_tick(angle_deg, zero, direction):
    joint = JointUnits("XM430-W350", zero, direction, -10, 10)
    assert abs(joint.ticks_to_deg(joint.deg_to_ticks(angle_deg)) - angle_deg) <= DEG_PER_TICK / 2 + 1e-12


@given(st.floats(-90, 90))
def test_goal_ticks_stay_inside_limit_registers(angle_deg):
    joint = JointUnits("XM430-W350", 2048, -1, -90, 90)
    assert joint.min_limit_ticks <= joint.goal_ticks(angle_deg) <= joint.max_limit_ticks


def test_range_error_message():
    joint = JointUnits("XM430-W350", 2048, 1, -180, 180)
    assert joint.range_error(180) is None
    assert "outside the XM430-W350 position range 0..4095" in joint.range_error(181)
    assert math.isclose(load_model("XM430-W350").type_info["max_radian"], math.pi, rel_tol=1e-8)
