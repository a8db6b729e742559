"""`ModelTable`: one servo model's control table, the shape every table takes in the driver, whether
parsed from an SDK `.model` file (`control_table.py`) or written from the e-Manual
(`protocol1_models.py`). A leaf both import, so neither imports the other's module to name it."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ModelTable:
    """One model's control table as the SDK's `.model` file states it."""

    name: str                             # "XM430-W350"
    number: int                           # model number a PING returns (1020)
    registers: dict[str, tuple[int, int]]  # register name -> (address, size in bytes)
    type_info: dict[str, float]           # e.g. value_of_zero_radian_position -> 2048
    unit_info: dict[str, tuple[float, str, str]]  # data name -> (value, unit, "signed"/"unsigned")
