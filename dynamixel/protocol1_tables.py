"""`Model`, the registry's table type, and the Protocol 1.0 models' tables: AX-12A, AX-18A and
MX-28/64/106 on 1.0 firmware, written from the ROBOTIS e-Manual pages "AX-12/AX-12+/AX-12A",
"AX-18F/AX-18A", "MX-28T/R/AT/AR", "MX-64T/R/AT/AR" and "MX-106T/R" (Protocol 1.0 control tables).
Every register of those pages that pantilt (the driver or the emulator) uses is listed.

Positions: AX 0..1023 over 300 deg (0.29 deg per unit, 512 = centre, so a joint centred at 512 has
+-150 deg); MX 0..4095 over 360 deg (0.088 deg, 2048 = centre). Speeds: Moving Speed (32) and
Present Speed (38) in 0.111 rpm (AX) / 0.114 rpm (MX) per unit; Moving Speed 0 means "as fast as
the supply allows" (no speed control). Present Speed and Present Load are sign-magnitude (bit 10 =
clockwise, i.e. decreasing position).
"""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Model:
    """One model's control table, as an SDK `.model` file states it or the e-Manual for 1.0."""

    name: str                             # "XM430-W350"
    number: int                           # model number a PING returns (1020)
    protocol: int                         # 1 or 2: the firmware's Dynamixel Protocol
    registers: dict[str, tuple[int, int]]  # register name -> (address, size in bytes)
    type_info: dict[str, float]           # e.g. value_of_zero_radian_position -> 2048
    unit_info: dict[str, tuple[float, str, str]]  # data name -> (value, unit, "signed"/"unsigned")


_EEPROM = {
    "Model Number": (0, 2), "Firmware Version": (2, 1), "ID": (3, 1), "Baud Rate": (4, 1),
    "Return Delay Time": (5, 1), "CW Angle Limit": (6, 2), "CCW Angle Limit": (8, 2),
    "Temperature Limit": (11, 1), "Min Voltage Limit": (12, 1), "Max Voltage Limit": (13, 1),
    "Max Torque": (14, 2), "Status Return Level": (16, 1), "Alarm LED": (17, 1), "Shutdown": (18, 1),
}
_RAM = {
    "Torque Enable": (24, 1), "LED": (25, 1), "Goal Position": (30, 2), "Moving Speed": (32, 2),
    "Torque Limit": (34, 2), "Present Position": (36, 2), "Present Speed": (38, 2),
    "Present Load": (40, 2), "Present Voltage": (42, 1), "Present Temperature": (43, 1),
    "Registered": (44, 1), "Moving": (46, 1), "Lock": (47, 1), "Punch": (48, 2),
}
_AX_ONLY = {"CW Compliance Margin": (26, 1), "CCW Compliance Margin": (27, 1),
            "CW Compliance Slope": (28, 1), "CCW Compliance Slope": (29, 1)}
_MX_ONLY = {"Multi Turn Offset": (20, 2), "Resolution Divider": (22, 1), "D Gain": (26, 1), "I Gain": (27, 1),
            "P Gain": (28, 1), "Realtime Tick": (50, 2), "Goal Acceleration": (73, 1)}
_MX_CURRENT = {"Current": (68, 2), "Torque Control Mode Enable": (70, 1), "Goal Torque": (71, 2)}   # MX-64/106

_RPM = 2 * math.pi / 60.0


def _table(name: str, number: int, mx: bool, top_speed_rpm: float, current: bool = False) -> Model:
    registers = dict(_EEPROM, **_RAM, **(_MX_ONLY if mx else _AX_ONLY), **(_MX_CURRENT if current else {}))
    if mx:
        type_info = {"value_of_zero_radian_position": 2048, "value_of_min_radian_position": 0,
                     "value_of_max_radian_position": 4095, "min_radian": -math.pi, "max_radian": math.pi}
        speed_unit = 0.114 * _RPM
    else:   # 1023 units over 300 deg, 512 = 0 rad (the e-Manual's centre)
        type_info = {"value_of_zero_radian_position": 512, "value_of_min_radian_position": 0,
                     "value_of_max_radian_position": 1023, "min_radian": -math.radians(150.0),
                     "max_radian": math.radians(150.0)}
        speed_unit = 0.111 * _RPM
    unit_info = {"Present Speed": (speed_unit, "rad/s", "sign-magnitude"),
                 "Moving Speed": (speed_unit, "rad/s", "unsigned"),
                 "Top Speed": (top_speed_rpm * _RPM, "rad/s", "no-load at 12 V")}
    return Model(name, number, 1, registers, type_info, unit_info)


# no-load speeds at 12 V from the e-Manual pages (the servo's own cap on Moving Speed)
TABLES = {table.name: table for table in (
    _table("AX-12A", 12, False, 59.0),
    _table("AX-18A", 18, False, 97.0),
    _table("MX-28", 29, True, 55.0),
    _table("MX-64", 310, True, 63.0, current=True),
    _table("MX-106", 320, True, 45.0, current=True),
)}

# Baud Rate (4) on AX and MX 1.0 (e-Manual): bit rate = 2 Mbps / (value + 1); 1 = 1 Mbps (AX-12A
# factory), 16 = 117647 (115200 - 2.1 %), 34 = 57143 (57600 + 0.8 %: MX factory), 207 = 9615.
BAUD_CLOCK_BPS = 2_000_000


def baud_rate_of_value(value: int) -> float:
    """The bit rate a Protocol 1.0 Baud Rate register value stands for, bps."""
    return BAUD_CLOCK_BPS / (value + 1)


def baud_value_of_rate(rate: int) -> int:
    """The Baud Rate register value whose bit rate is nearest `rate` (1 Mbps -> 1, 57600 -> 34)."""
    return max(0, min(254, round(BAUD_CLOCK_BPS / rate) - 1))
