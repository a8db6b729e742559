"""The checks of the files a run writes (a trace, a plot), shared by the CLI and the Python API.

`check_output_paths` refuses, as a UsageError (exit 2), an output that is a directory, a device
(`/dev/null` too), the bus port, one of the run's input files (the loaded configuration, the
sequence) or another output, and one whose directory is missing or not writable. The CLI names
each output by its flag (`--trace`), `Head` by its keyword (`trace`); the words are the same.
It runs before any bus opens: a typo in a trace path never costs a move, and a trace never
lands on an input or the bus.
"""
from __future__ import annotations

import os
import stat
from typing import Iterable

from ..errors import UsageError

Named = tuple[str, "str | os.PathLike | None"]   # (how the caller names it, path or None: not given)


def trace_outputs(name: str, trace: str | os.PathLike | None, capped: bool) -> list[Named]:
    """(name, path) of the trace files a run may write: FILE.csv, and FILE.csv.1 when `capped`
    (the rotation of a size-capped trace)."""
    outputs: list[Named] = [(name, trace)]
    if trace and capped:
        outputs.append((f"{name} (rotated)", os.fspath(trace) + ".1"))
    return outputs


def check_output_paths(outputs: Iterable[Named], inputs: Iterable[Named] = (), port: str | None = None) -> None:
    """UsageError (exit 2) unless every (name, path) of `outputs` can be written as a new or
    replaced regular file that is none of the `inputs` ((what, path): the sequence, the
    configuration), not the bus `port`, no device, and no other output. Paths are compared after
    resolving symlinks (a --plot linked to the --trace is the trace)."""
    given = [(name, os.fspath(path)) for name, path in outputs if path]
    inputs = [(what, os.fspath(path)) for what, path in inputs if path]
    for name, path in given:
        _check_one(name, path, inputs, port)
    for i, (name, path) in enumerate(given):
        for other_name, other in given[i + 1:]:
            if _same_file(path, other):
                raise UsageError(f"{name} and {other_name} name the same file {path}; give two names")


def _check_one(name: str, path: str, inputs: list[tuple[str, str]], port: str | None) -> None:
    real = os.path.realpath(path)
    if os.path.isdir(real):
        raise UsageError(f"{name} {path}: is a directory; give a file name")
    if port and port != "sim" and _same_file(real, port):
        raise UsageError(f"{name} {path} is the bus port {port}; refusing to write to it")
    if _is_device(real):
        shown = f" ({real})" if real != os.path.abspath(path) else ""
        raise UsageError(f"{name} {path}{shown}: is a device, not a file; refusing to write to it")
    directory = os.path.dirname(real)
    if not os.path.isdir(directory):
        raise UsageError(f"{name} {path}: the directory {os.path.dirname(os.path.abspath(path))} does not exist")
    if not os.access(directory, os.W_OK) or (os.path.exists(real) and not os.access(real, os.W_OK)):
        raise UsageError(f"{name} {path}: not writable")
    for what, other in inputs:
        if _same_file(real, other):
            raise UsageError(f"{name} {path} is the {what}; refusing to overwrite it")


def _is_device(path: str) -> bool:
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return stat.S_ISCHR(mode) or stat.S_ISBLK(mode)


def _same_file(a: str, b: str) -> bool:
    """The same file, or (when either does not exist yet) the same path once symlinks are resolved."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)
