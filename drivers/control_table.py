"""The servo models pantilt knows, read from the control-table files bundled with dynamixel-sdk.

`dynamixel_easy_sdk/control_table/dynamixel.model` maps model numbers to files; each `<model>.model`
file has a `[type info]` section (position range), a `[unit info]` section (velocity unit) and a
`[control table]` section (address, size, name). This module only parses them, into `ModelTable`s
(`model_table.py`, importable from here too); `registers.py` and `units.py` turn them into
addresses and conversions.

Model names are spelled as ROBOTIS prints them: file `xm430_w350.model` is model "XM430-W350".
Only X-series models with every register the driver uses are supported on Protocol 2.0 (their
operating modes, drive-mode bits and hardware-error bits are the ones the driver writes and
decodes). The Protocol 1.0 models (AX-12A, AX-18A, MX-28/64/106 on 1.0 firmware) have no `.model`
file in the SDK: their tables are `protocol1_models.TABLES`, found by `load_model` first. A model
name therefore means one table: "MX-28" is the 1.0 firmware's (model 29), never the SDK's MX 2.0
file (model 30), which pantilt does not support.
"""
from __future__ import annotations

import functools
import importlib.util
from pathlib import Path

from .model_table import ModelTable
from .protocol1_models import TABLES as PROTOCOL1_TABLES

# Registers the driver reads or writes: a model lacking one of them is not supported.
REQUIRED_REGISTERS = (
    "Model Number", "Firmware Version", "Return Delay Time", "Drive Mode", "Operating Mode",
    "Max Position Limit", "Min Position Limit", "Torque Enable", "Hardware Error Status",
    "Bus Watchdog", "Profile Acceleration", "Profile Velocity", "Goal Position", "Moving", "Velocity Limit",
    "Present Velocity", "Present Position", "Present Input Voltage", "Present Temperature",
)


@functools.lru_cache(maxsize=None)
def _table_dir() -> Path:
    """The SDK's control-table folder, found without importing the SDK: importing it loads its serial
    port and packet handlers, which checking a configuration or planning a dry run never needs."""
    spec = importlib.util.find_spec("dynamixel_easy_sdk")
    if spec is None or not spec.submodule_search_locations:
        raise OSError("dynamixel-sdk is not installed (its package dynamixel_easy_sdk is not found)")
    return Path(next(iter(spec.submodule_search_locations))) / "control_table"


def model_name_from_file(file_name: str) -> str:
    """`xm430_w350.model` -> `XM430-W350`."""
    return file_name.removesuffix(".model").upper().replace("_", "-")


@functools.lru_cache(maxsize=None)
def model_numbers() -> dict[str, int]:
    """Every model listed in `dynamixel.model`: name -> model number."""
    names: dict[str, int] = {}
    for line in (_table_dir() / "dynamixel.model").read_text(encoding="utf-8").splitlines()[1:]:
        parts = line.split("\t")
        if len(parts) >= 2 and parts[0].strip().isdigit():
            names[model_name_from_file(parts[1].strip())] = int(parts[0])
    return names


@functools.lru_cache(maxsize=None)
def load_model(name: str) -> ModelTable:
    """A Protocol 1.0 model's table, else parse `<name>.model`. KeyError if the model is not
    listed in `dynamixel.model`."""
    if name in PROTOCOL1_TABLES:
        return PROTOCOL1_TABLES[name]
    number = model_numbers()[name]
    text = (_table_dir() / f"{name.lower().replace('-', '_')}.model").read_text(encoding="utf-8")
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
def supported_models(protocol: int = 2) -> tuple[str, ...]:
    """Names of the models the driver can run on Dynamixel Protocol `protocol` (1 or 2), sorted."""
    if protocol == 1:
        return tuple(sorted(PROTOCOL1_TABLES))
    return tuple(sorted(name for name in model_numbers() if _supported_on_protocol2(name)))


@functools.lru_cache(maxsize=None)
def _supported_on_protocol2(name: str) -> bool:
    """An X-series model the SDK lists whose table has every register the driver uses (one file
    read: checking one configured model needs no parse of all the others)."""
    if not (name.startswith("X") or name.startswith("2X")) or name not in model_numbers():
        return False
    try:
        table = load_model(name)
    except (OSError, ValueError):
        return False
    return all(reg in table.registers for reg in REQUIRED_REGISTERS) and bool(table.type_info)


def protocol_of(name: str) -> int | None:
    """The protocol (1 or 2) the supported model `name` speaks, None for a model not supported."""
    if _supported_on_protocol2(name):
        return 2
    return 1 if name in PROTOCOL1_TABLES else None


def model_number_of(name: str) -> int:
    """The model number a servo of model `name` reports (KeyError: unknown model)."""
    return load_model(name).number


def model_name_of_number(number: int, protocol: int = 2) -> str | None:
    """The model name of a model number a servo reported on Dynamixel Protocol `protocol`, or None
    when neither pantilt's 1.0 tables nor the SDK list it."""
    if protocol == 1:
        return next((name for name, table in PROTOCOL1_TABLES.items() if table.number == number), None)
    for name, value in model_numbers().items():
        if value == number:
            return name
    return None
