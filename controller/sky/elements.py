"""Satellite element sets from a file (`--tle FILE [--name NAME]`): TLE (two lines, or three with a
name line; many in one file) or OMM (CelesTrak's JSON, CSV or XML). No network. Every problem is
a `SkyError` naming the file and, for a TLE, the line ("sats.txt:3: TLE line 2 checksum is 7,
the line says 4").
"""
from __future__ import annotations

import io
import json
from dataclasses import dataclass
from typing import Any

from ..errors import UsageError

MAX_FILE_BYTES = 16 * 1024 * 1024      # CelesTrak's whole catalogue is ~3 MB as TLE
OMM_KEYS = ("OBJECT_NAME", "EPOCH", "MEAN_MOTION", "ECCENTRICITY", "INCLINATION", "RA_OF_ASC_NODE",
            "ARG_OF_PERICENTER", "MEAN_ANOMALY", "NORAD_CAT_ID", "BSTAR", "MEAN_MOTION_DOT", "MEAN_MOTION_DDOT")


class SkyError(UsageError):
    """A sky target that is not one (a bad TLE, an unknown name, a site missing): exit 2."""


@dataclass(frozen=True)
class ElementSet:
    name: str
    satrec: Any             # sgp4.api.Satrec
    where: str              # file:line


def read_elements(path: str, name: str | None = None) -> ElementSet:
    """The element set named `name` (its name line or catalogue number; the only one when None)."""
    try:
        with open(path, "rb") as handle:
            data = handle.read(MAX_FILE_BYTES + 1)
    except OSError as err:
        raise SkyError(f"--tle {path}: cannot read it ({err.strerror or err})") from None
    if len(data) > MAX_FILE_BYTES:
        raise SkyError(f"--tle {path}: over {MAX_FILE_BYTES // (1024 * 1024)} MiB, no element file is that big")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise SkyError(f"--tle {path}: not text (expected TLE lines or an OMM file)") from None
    stripped = text.lstrip()
    if stripped.startswith(("[", "{", "<")) or stripped.startswith("OBJECT_NAME,") or stripped.startswith("CCSDS"):
        found = _omm_sets(path, stripped)
    else:
        found = _tle_sets(path, text)
    return _pick(path, found, name)


def elements_from_lines(lines: list[str] | tuple[str, ...], name: str | None = None, where: str = "tle") -> ElementSet:
    """An element set given as its lines (a live command's `tle`); errors name `where` and the line."""
    return _pick(where, _tle_sets(where, "\n".join(lines)), name)


def _pick(path: str, found: list[ElementSet], name: str | None) -> ElementSet:
    if not found:
        raise SkyError(f"--tle {path}: no element set in it (expected TLE lines 1 and 2, or OMM)")
    if name is None:
        if len(found) > 1:
            shown = ", ".join(s.name for s in found[:5]) + (", ..." if len(found) > 5 else "")
            raise SkyError(f"--tle {path} holds {len(found)} satellites ({shown}): choose one with --name")
        return found[0]
    wanted = name.strip().casefold()
    for candidate in found:
        if candidate.name.strip().casefold() == wanted or str(candidate.satrec.satnum) == wanted:
            return candidate
    raise SkyError(f"--name {name!r}: no such satellite in {path} ({len(found)} there, by name line or number)")


def tle_checksum(line: str) -> int:
    return sum(int(c) if c.isdigit() else (1 if c == "-" else 0) for c in line[:68]) % 10


def _tle_sets(path: str, text: str) -> list[ElementSet]:
    from sgp4.api import Satrec

    lines = [(number, line.rstrip()) for number, line in enumerate(text.splitlines(), 1) if line.strip()]
    found, index = [], 0
    while index < len(lines):
        number, line = lines[index]
        title = None
        if not line.startswith("1 "):
            title, index = line.strip().removeprefix("0 ").strip(), index + 1
            if index >= len(lines):
                raise SkyError(f"{path}:{number}: a name line with no TLE lines after it")
            number, line = lines[index]
        if index + 1 >= len(lines):
            raise SkyError(f"{path}:{number}: TLE line 1 with no line 2 after it")
        second_number, second = lines[index + 1]
        for n, text_line, first in ((number, line, "1"), (second_number, second, "2")):
            _check_tle_line(path, n, text_line, first)
        try:
            satrec = Satrec.twoline2rv(line, second)
        except ValueError as err:
            raise SkyError(f"{path}:{number}: not a TLE the propagator takes ({err})") from None
        found.append(ElementSet(title or str(satrec.satnum), satrec, f"{path}:{number}"))
        index += 2
    return found


def _check_tle_line(path: str, number: int, line: str, first: str) -> None:
    if not line.startswith(first + " ") or len(line) < 69:
        raise SkyError(f"{path}:{number}: expected TLE line {first} (69 characters starting {first!r}), "
                       f"got {line[:30]!r}{'...' if len(line) > 30 else ''}")
    if not line[68].isdigit() or int(line[68]) != tle_checksum(line):
        raise SkyError(f"{path}:{number}: TLE line {first} checksum is {tle_checksum(line)}, "
                       f"the line says {line[68]!r}")


def _omm_sets(path: str, text: str) -> list[ElementSet]:
    from sgp4 import omm
    from sgp4.api import Satrec

    try:
        if text.startswith(("[", "{")):
            records = json.loads(text)
            records = [records] if isinstance(records, dict) else records
        elif text.startswith("OBJECT_NAME,"):
            records = list(omm.parse_csv(io.StringIO(text)))
        else:
            records = list(omm.parse_xml(io.StringIO(text)))
    except Exception as err:      # json, csv and XML errors alike: the file is not OMM
        raise SkyError(f"--tle {path}: not a readable OMM file ({type(err).__name__}: {err})") from None
    found = []
    for index, record in enumerate(records if isinstance(records, list) else []):
        if not isinstance(record, dict) or any(key not in record for key in OMM_KEYS):
            missing = [k for k in OMM_KEYS if not isinstance(record, dict) or k not in record]
            raise SkyError(f"--tle {path}: OMM record {index + 1} lacks {', '.join(missing[:3])}")
        record = {key: str(value) for key, value in record.items()}
        record.setdefault("CLASSIFICATION_TYPE", "U")
        for key, default in (("OBJECT_ID", "0000-000A"), ("EPHEMERIS_TYPE", "0"), ("ELEMENT_SET_NO", "999"),
                             ("REV_AT_EPOCH", "0")):
            record.setdefault(key, default)
        satrec = Satrec()
        try:
            omm.initialize(satrec, record)
        except (ValueError, KeyError) as err:
            raise SkyError(f"--tle {path}: OMM record {index + 1} ({record['OBJECT_NAME']}): {err}") from None
        found.append(ElementSet(record["OBJECT_NAME"], satrec, f"{path} (record {index + 1})"))
    return found
