"""The sequences a served head runs by name: `--sequences DIR` first, then the packaged ones."""
from __future__ import annotations

import os
from importlib import resources

from ..errors import UsageError
from ..settings.head_keys import name_problem

PACKAGED = "pantilt.config.sequences"


def find_sequence(name, folder: str | None) -> str:
    """The path of the sequence `name` (a bare name, never a path: a client cannot read files)."""
    problem = name_problem(name)
    if problem:
        raise UsageError(f"sequence: {problem} (a sequence's name, as `pantilt sequences` lists them)")
    if folder:
        for suffix in (".yaml", ".yml"):
            path = os.path.join(folder, name + suffix)
            if os.path.isfile(path):
                return path
    packaged = {entry.name[:-len(".yaml")]: str(entry) for entry in resources.files(PACKAGED).iterdir()
                if entry.name.endswith(".yaml") and entry.is_file()}   # as `pantilt sequences` lists them
    if name in packaged:
        return packaged[name]
    where = f"{folder} nor " if folder else ""
    raise UsageError(f"sequence {name!r}: not in {where}the packaged sequences ({', '.join(sorted(packaged))})")
