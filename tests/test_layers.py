"""The layer order, read from the imports of every module (ast, no import is executed).

    pantilt.sim       imports nothing of pantilt.controller or pantilt.drivers (an independent check)
    pantilt.drivers   imports nothing of pantilt.controller or pantilt.sim
    pantilt.controller on top; inside it, from the bottom up:
        settings, geometry, motion, sequence   never import runtime or cli
        geometry                               never imports motion or sequence
        runtime                                never imports cli

Function-level (lazy) imports count like any other: an import that runs later still ties the
layers together. A failure lists each offending file:line and the import.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE_DIRS = {"pantilt.controller": ROOT / "controller", "pantilt.drivers": ROOT / "drivers",
                "pantilt.sim": ROOT / "sim"}

# (modules under this prefix, modules they must not import, why)
RULES = (
    ("pantilt.sim", ("pantilt.controller", "pantilt.drivers"), "the emulator stands apart"),
    ("pantilt.drivers", ("pantilt.controller", "pantilt.sim"), "the driver is below the controller"),
    ("pantilt.controller.settings", ("pantilt.controller.runtime", "pantilt.controller.cli"),
     "settings is a lower layer"),
    ("pantilt.controller.geometry", ("pantilt.controller.runtime", "pantilt.controller.cli",
                                     "pantilt.controller.motion", "pantilt.controller.sequence"),
     "geometry is pure maths"),
    ("pantilt.controller.motion", ("pantilt.controller.runtime", "pantilt.controller.cli"),
     "motion is a lower layer"),
    ("pantilt.controller.sequence", ("pantilt.controller.runtime", "pantilt.controller.cli"),
     "sequence is a lower layer"),
    ("pantilt.controller.runtime", ("pantilt.controller.cli",), "runtime is below the CLI"),
    ("pantilt.controller.rotator", ("pantilt.controller.cli",), "the rotctld server is below the CLI"),
    ("pantilt.controller.network", ("pantilt.controller.cli",), "the network layer is below the CLI"),
)


# Known, dated exceptions ("file: imported module"), each to be removed by the work that ends it; an
# entry that no longer occurs fails the test, so none outlives its reason.
KNOWN: set[str] = set()


def module_files() -> dict[str, Path]:
    """Dotted module name -> source file, for every module of the three packages."""
    found = {}
    for package, directory in PACKAGE_DIRS.items():
        for path in sorted(directory.rglob("*.py")):
            parts = list(path.relative_to(directory).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            found[".".join([package, *parts])] = path
    return found


def imported_modules(module: str, path: Path) -> list[tuple[int, str]]:
    """(line, absolute dotted name) of every import in `path`, at any depth (lazy ones too).
    `from X import Y` yields X.Y as well as X, so importing a sub-module by name is seen."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            out.append((node.lineno, target))
            out += [(node.lineno, f"{target}.{alias.name}") for alias in node.names]
    return out


def violations(files: dict[str, Path], root: Path = ROOT) -> list[str]:
    """"file:line: module imports name (why)" for every import against RULES."""
    found, seen = [], set()
    for module, path in files.items():
        for prefix, forbidden, why in RULES:
            if not _within(module, prefix):
                continue
            for line, target in imported_modules(module, path):
                bad = next((f for f in forbidden if _within(target, f)), None)
                if bad is not None and (path, line) not in seen:   # one line per import statement
                    seen.add((path, line))
                    found.append(f"{path.relative_to(root)}:{line}: {module} imports {target} "
                                 f"({why}: {prefix} must not import {bad})")
    return found


def _known(problem: str) -> str | None:
    """The KNOWN entry `problem` is, if any."""
    where, _, rest = problem.partition(": ")
    entry = f"{where.rpartition(':')[0]}: {rest.split(' imports ')[1].split(' (')[0]}"
    return entry if entry in KNOWN else None


def _within(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def test_every_layer_imports_only_downwards():
    files = module_files()
    assert {"pantilt.sim.bus", "pantilt.drivers.head_bus", "pantilt.controller.runtime.control_loop",
            "pantilt.controller.cli.app"} <= set(files)       # the walk found the packages
    problems = violations(files)
    new = [p for p in problems if _known(p) is None]
    assert not new, "imports against the layer order:\n  " + "\n  ".join(new)
    gone = KNOWN - {_known(p) for p in problems}
    assert not gone, f"KNOWN exceptions that no longer occur (delete them from tests/test_layers.py): {sorted(gone)}"


@pytest.mark.parametrize("module, source, expected", [
    ("pantilt.sim.bad", "import os\nfrom pantilt.controller.errors import UsageError\n",
     "bad.py:2: pantilt.sim.bad imports pantilt.controller.errors (the emulator stands apart: "
     "pantilt.sim must not import pantilt.controller)"),
    ("pantilt.sim.bad", "def f():\n    import pantilt.drivers.head_bus\n",
     "bad.py:2: pantilt.sim.bad imports pantilt.drivers.head_bus ("),
    ("pantilt.drivers.bad", "def f():\n    from ..sim import embedded\n",
     "bad.py:2: pantilt.drivers.bad imports pantilt.sim ("),
    ("pantilt.controller.runtime.bad", "from ..cli.progress import ProgressLine\n",
     "bad.py:1: pantilt.controller.runtime.bad imports pantilt.controller.cli.progress ("),
    ("pantilt.controller.geometry.bad", "from .. import motion\n",
     "bad.py:1: pantilt.controller.geometry.bad imports pantilt.controller.motion ("),
    ("pantilt.controller.settings.bad", "from pantilt.controller import runtime\n",
     "bad.py:1: pantilt.controller.settings.bad imports pantilt.controller.runtime ("),
])
def test_a_forbidden_import_is_named_with_its_file_and_line(tmp_path, module, source, expected):
    (tmp_path / "bad.py").write_text(source)
    found = violations({module: tmp_path / "bad.py"}, root=tmp_path)
    assert len(found) == 1 and found[0].startswith(expected), found


@pytest.mark.parametrize("module, source", [
    ("pantilt.drivers.fine", "from .errors import PortError\nfrom . import units\nimport serial\n"),
    ("pantilt.controller.runtime.fine", "from ..settings.model import HeadConfig\nfrom pantilt.drivers import scan\n"),
    ("pantilt.controller.cli.fine", "from ..runtime import session\n"),
    ("pantilt.controller.motion.fine", "from ..geometry import kinematics\n"),
    ("pantilt.controller.geometryx", "from pantilt.controller import motion\n"),   # a name that merely starts alike
])
def test_imports_downwards_pass(tmp_path, module, source):
    (tmp_path / "fine.py").write_text(source)
    assert violations({module: tmp_path / "fine.py"}, root=tmp_path) == []
