"""The sequences a served head runs by name: `--sequences DIR` first, then the packaged ones."""
from __future__ import annotations

import os

from ..errors import UsageError
from ..settings.head_keys import name_problem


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
    from ..cli.commands.sequences import packaged_sequence, packaged_sequences

    packaged = packaged_sequence(name)
    if packaged is not None:
        return packaged
    where = f"{folder} nor " if folder else ""
    raise UsageError(f"sequence {name!r}: not in {where}the packaged sequences ({', '.join(packaged_sequences())})")
