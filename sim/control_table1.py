"""Control tables of the emulated Protocol 1.0 servos: AX-12A, AX-18A and MX-28/64/106 on 1.0 firmware.

dynamixel-sdk ships no `.model` file for these tables (its `mx_28.model` etc. are the MX 2.0
firmware's X-style table, model numbers 30/311/321), so they are written here, from the ROBOTIS
e-Manual pages "AX-12/AX-12+/AX-12A", "AX-18F/AX-18A", "MX-28T/R/AT/AR", "MX-64T/R/AT/AR" and
"MX-106T/R" (Protocol 1.0 control tables: address, size, access, initial value). The emulator keeps
its own copy, apart from the driver's (`pantilt.drivers.protocol1_models`): a table shared by both
would hide a wrong address from every test.

EEPROM is addresses 0..23; unlike X-series it is NOT locked by Torque Enable: the Lock register (47)
= 1 locks it until power-off. Units: AX positions 0..1023 over 300 deg (512 = centre), MX 0..4095
over 360 deg (2048 = centre); Moving Speed 0.111 rpm (AX) / 0.114 rpm (MX) per unit, 0 = the
servo's top speed (no speed control); Goal Acceleration (MX, 73) 8.583 deg/s^2 per unit, 0 = none.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

from .control_table import ControlTable, Register

EEPROM_END = 24

# (address, size, name, default, writable, (low, high) or None)
_COMMON_EEPROM = [
    (0, 2, "Model Number", 0, False, None),
    (2, 1, "Firmware Version", 0, False, None),
    (3, 1, "ID", 1, True, (0, 253)),
    (4, 1, "Baud Rate", 1, True, (0, 254)),
    (5, 1, "Return Delay Time", 250, True, (0, 254)),
    (6, 2, "CW Angle Limit", 0, True, None),          # bounded by the position range (below)
    (8, 2, "CCW Angle Limit", 1023, True, None),
    (11, 1, "Temperature Limit", 70, True, (0, 150)),
    (12, 1, "Min Voltage Limit", 60, True, (50, 250)),
    (13, 1, "Max Voltage Limit", 140, True, (50, 250)),
    (14, 2, "Max Torque", 1023, True, (0, 1023)),
    (16, 1, "Status Return Level", 2, True, (0, 2)),
    (17, 1, "Alarm LED", 36, True, (0, 127)),
    (18, 1, "Shutdown", 36, True, (0, 127)),
]
_AX_RAM = [
    (26, 1, "CW Compliance Margin", 1, True, (0, 255)),
    (27, 1, "CCW Compliance Margin", 1, True, (0, 255)),
    (28, 1, "CW Compliance Slope", 32, True, (1, 254)),
    (29, 1, "CCW Compliance Slope", 32, True, (1, 254)),
]
_MX_RAM = [
    (26, 1, "D Gain", 0, True, (0, 254)),
    (27, 1, "I Gain", 0, True, (0, 254)),
    (28, 1, "P Gain", 32, True, (0, 254)),
]
_COMMON_RAM = [
    (24, 1, "Torque Enable", 0, True, (0, 1)),
    (25, 1, "LED", 0, True, (0, 1)),
    (30, 2, "Goal Position", 0, True, None),
    (32, 2, "Moving Speed", 0, True, (0, 1023)),
    (34, 2, "Torque Limit", 1023, True, (0, 1023)),
    (36, 2, "Present Position", 0, False, None),
    (38, 2, "Present Speed", 0, False, None),
    (40, 2, "Present Load", 0, False, None),
    (42, 1, "Present Voltage", 120, False, None),
    (43, 1, "Present Temperature", 30, False, None),
    (44, 1, "Registered", 0, False, None),
    (46, 1, "Moving", 0, False, None),
    (47, 1, "Lock", 0, True, (0, 1)),
    (48, 2, "Punch", 32, True, (0, 1023)),
]
_MX_EXTRA = [
    (20, 2, "Multi Turn Offset", 0, True, (-24576, 24576)),
    (22, 1, "Resolution Divider", 1, True, (1, 4)),
    (50, 2, "Realtime Tick", 0, False, None),
    (73, 1, "Goal Acceleration", 0, True, (0, 254)),
]
_MX_CURRENT = [
    (68, 2, "Current", 2048, False, None),
    (70, 1, "Torque Control Mode Enable", 0, True, (0, 1)),
    (71, 2, "Goal Torque", 0, True, (0, 2047)),
]


@dataclass(frozen=True)
class Model1:
    """A Protocol 1.0 model: its number, position range and speeds."""

    name: str
    number: int
    max_ticks: int               # 1023 (AX) or 4095 (MX)
    range_deg: float             # 300 (AX) or 360 (MX)
    speed_unit_rpm: float        # Moving Speed / Present Speed unit
    top_speed_rpm: float         # no-load speed at 12 V (e-Manual): Moving Speed 0 or above it
    firmware: int
    overrides: tuple[tuple[str, int], ...] = ()
    extra: tuple = ()

    @property
    def is_mx(self) -> bool:
        return self.name.startswith("MX")


MODELS = {m.name: m for m in (
    Model1("AX-12A", 12, 1023, 300.0, 0.111, 59.0, 24),
    Model1("AX-18A", 18, 1023, 300.0, 0.111, 97.0, 41, (("Temperature Limit", 75),)),
    Model1("MX-28", 29, 4095, 360.0, 0.114, 55.0, 30,
           (("Temperature Limit", 80), ("Max Voltage Limit", 160), ("CCW Angle Limit", 4095),
            ("Baud Rate", 34), ("Punch", 0)), tuple(_MX_EXTRA)),
    Model1("MX-64", 310, 4095, 360.0, 0.114, 63.0, 30,
           (("Temperature Limit", 80), ("Max Voltage Limit", 160), ("CCW Angle Limit", 4095),
            ("Baud Rate", 34), ("Punch", 0)), tuple(_MX_EXTRA + _MX_CURRENT)),
    Model1("MX-106", 320, 4095, 360.0, 0.114, 45.0, 30,
           (("Temperature Limit", 80), ("Max Voltage Limit", 160), ("CCW Angle Limit", 4095),
            ("Baud Rate", 34), ("Punch", 0)), tuple(_MX_EXTRA + _MX_CURRENT)),
)}


def known_models() -> list[str]:
    return sorted(MODELS)


@functools.lru_cache(maxsize=None)
def load_control_table(model_name: str) -> tuple[ControlTable, Model1]:
    """The table of a Protocol 1.0 model and its model facts; ValueError naming the known ones."""
    model = MODELS.get(model_name.upper())
    if model is None:
        raise ValueError(f"unknown Protocol 1.0 Dynamixel model {model_name!r}; known: {', '.join(known_models())}")
    rows = _COMMON_EEPROM + _COMMON_RAM + (_MX_RAM if model.is_mx else _AX_RAM) + list(model.extra)
    defaults = dict(model.overrides, **{"Model Number": model.number, "Firmware Version": model.firmware})
    registers = [Register(name, address, size, not writable, address < EEPROM_END,
                          name == "Multi Turn Offset", defaults.get(name, default))
                 for address, size, name, default, writable, _ in rows]
    table = ControlTable(model.name, model.number, registers)
    position = (0, model.max_ticks)
    table.bounds = {name: (position if name in ("CW Angle Limit", "CCW Angle Limit", "Goal Position")
                           else bounds)
                    for _, _, name, _, _, bounds in rows}
    return table, model
