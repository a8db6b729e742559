"""The example sequences that come with pantilt, found by name (`pantilt run NAME`, `Head.run(NAME)`)."""
from __future__ import annotations

import os

from ..errors import SequenceError

PACKAGE = "pantilt.config.sequences"


def packaged_sequences() -> dict[str, str]:
    """Name (file name without .yaml) -> path of each packaged example sequence, sorted by name."""
    # here, not at the top: it loads zipfile, tempfile and shutil, which a sequence file needs none of
    from importlib import resources

    folder = resources.files(PACKAGE)
    found = {entry.name[:-len(".yaml")]: str(entry) for entry in folder.iterdir()
             if entry.name.endswith(".yaml") and entry.is_file()}
    return dict(sorted(found.items()))


def packaged_sequence(name: str) -> str | None:
    """The path of the packaged sequence called `name` (with or without .yaml); None if none is."""
    if os.sep in name or (os.altsep and os.altsep in name):
        return None
    stem = name[:-len(".yaml")] if name.endswith(".yaml") else name
    return packaged_sequences().get(stem)


def sequence_path(file: str) -> str:
    """`file` itself when it exists; else the packaged example of that name; SequenceError naming
    the packaged ones when neither is."""
    if os.path.exists(file):
        return file
    packaged = packaged_sequence(file)
    if packaged is not None:
        return packaged
    names = ", ".join(packaged_sequences())
    raise SequenceError(f"no such file, nor a packaged sequence of that name (packaged: {names}; "
                        "see `pantilt sequences`)", file)
