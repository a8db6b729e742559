"""`pantilt sequences`: list the example sequences that come with pantilt (name and description).

`pantilt run NAME` runs one of them by name, wherever pantilt is installed; the format they are
written in is described in the packaged copy of docs/sequences.md, whose path is printed too.
"""
from __future__ import annotations

import argparse
import os
from importlib import resources

from ...report.sequences import description
from ...sequence.packaged import PACKAGE, packaged_sequence, packaged_sequences  # noqa: F401 - re-exported

FORMAT_DOC = "sequences.md"        # docs/sequences.md, shipped with the examples


def configure(parser: argparse.ArgumentParser) -> None:
    del parser   # no options


def run(args: argparse.Namespace) -> int:
    del args
    found = packaged_sequences()
    width = max((len(name) for name in found), default=0)
    for name, path in found.items():
        print(f"{name:<{width}}  {description(path)}")
    folder = os.path.dirname(next(iter(found.values()))) if found else str(resources.files(PACKAGE))
    print(f"\nrun one with `pantilt run NAME` (add --dry-run to see its plan); files in {folder}")
    doc = resources.files(PACKAGE) / FORMAT_DOC
    if doc.is_file():
        print(f"the sequence format: {doc}")
    return 0
