"""The servo models pantilt knows, read from the control-table files bundled with dynamixel-sdk.

`dynamixel_easy_sdk/control_table/dynamixel.model` maps model numbers to files; each `<model>.model`
file has a `[type info]` section (position range), a `[unit info]` section (velocity unit) and a
`[control table]` section (address, size, name). This module only parses them; `registers.py`
and `units.py` turn them into addresses and conversions.

Model names are spelled as ROBOTIS prints them: file `xm430_w350.model` is model "XM430-W350".
Only X-series models with every register the driver uses are supported (their operating modes,
drive-mode bits and hardware-error bits are the ones the driver writes and decodes).
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from importlib.resources import files

_TABLE_DIR = files("dynamixel_easy_sdk") / "control_table"

# Registers the driver reads or writes: a model lacking one of them is not supported.
REQUIRED_REGISTERS = (
    "Model Number", "Firmware Version", "Return Delay Time", "Drive Mode", "Operating Mode",
    "Max Position Limit", "Min Position Limit", "Torque Enable", "Hardware Error Status",
    "Bus Watchdog", "Profile Acceleration", "Profile Velocity", "Goal Position", "Moving", "Velocity Limit",
    "Present Velocity", "Present Position", "Present Input Voltage", "Present Temperature",
)


@dataclass(frozen=True)
class ModelTable:
    """One model's control table as the SDK's `.model` file states it."""

    name: str                             # "XM430-W350"
    number: int                           # model number a PING returns (1020)
    registers: dict[str, tuple[int, int]]  # register name -> (address, size in bytes)
    type_info: dict[str, float]           # e.g. value_of_zero_radian_position -> 2048
    unit_info: dict[str, tuple[float, str, str]]  # data name -> (value, unit, "signed"/"unsigned")


def model_name_from_file(file_name: str) -> str:
    """`xm430_w350.model` -> `XM430-W350`."""
    return file_name.removesuffix(".model").upper().replace("_", "-")


@functools.lru_cache(maxsize=None)
def model_numbers() -> dict[str, int]:
    """Every model listed in `dynamixel.model`: name -> model number."""
    names: dict[str, int] = {}
    for line in (_TABLE_DIR / "dynamixel.model").read_text(encoding="utf-8").splitlines()[1:]:
        parts = line.split("\t")
        if len(parts) >= 2 and parts[0].strip().isdigit():
            names[model_name_from_file(parts[1].strip())] = int(parts[0])
    return names


@functools.lru_cache(maxsize=None)
def load_model(name: str) -> ModelTable:
    """Parse `<name>.model`. KeyError if the model is not listed in `dynamixel.model`."""
    number = model_numbers()[name]
    text = (_TABLE_DIR / f"{name.lower().replace('-', '_')}.model").read_text(encoding="utf-8")
    sections: dict[str, list[list[str]]] = {}
    current = None
    for raw in text.splitlines():
        line = raw.strip()
        if not line:
            continue
        if line.startswith("[") and line.endswith("]"):
            current = sections.setdefault(line[1:-1], [])
            continue
        if current is not None:
            current.append([part.strip() for part in line.split("\t")])
    registers: dict[str, tuple[int, int]] = {}
    for row in sections.get("control table", [])[1:]:  # first row is the column header
        # Indirect-data aliases repeat addresses; the first name given to an address wins.
        if len(row) >= 3 and row[2] not in registers:
            registers[row[2]] = (int(row[0]), int(row[1]))
    type_info = {row[0]: float(row[1]) for row in sections.get("type info", [])[1:] if len(row) >= 2}
    unit_info = {row[0]: (float(row[1]), row[2], row[3])
                 for row in sections.get("unit info", [])[1:] if len(row) >= 4}
    return ModelTable(name, number, registers, type_info, unit_info)


@functools.lru_cache(maxsize=None)
def supported_models() -> tuple[str, ...]:
    """Names of the models the driver can run, sorted."""
    found = []
    for name in model_numbers():
        if not (name.startswith("X") or name.startswith("2X")):
            continue
        try:
            table = load_model(name)
        except (OSError, ValueError):
            continue
        if all(reg in table.registers for reg in REQUIRED_REGISTERS) and table.type_info:
            found.append(name)
    return tuple(sorted(found))


def model_name_of_number(number: int) -> str | None:
    """The model name of a model number a PING returned, or None when the SDK does not list it."""
    for name, value in model_numbers().items():
        if value == number:
            return name
    return None
