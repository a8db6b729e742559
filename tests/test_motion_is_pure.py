"""Motion planning and geometry are pure: no bus, no clock, no files, no CLI.

Read from the modules' own import statements, so a stray import cannot come back unnoticed.
"""
import ast
from pathlib import Path

import pytest

CONTROLLER = Path(__file__).resolve().parents[1] / "controller"
PURE = sorted((CONTROLLER / "motion").glob("*.py")) + sorted((CONTROLLER / "geometry").glob("*.py"))
# what a pure module may import: the maths, the settings' shapes and checks, the error tree
ALLOWED_TOP = {"__future__", "math", "bisect", "enum", "dataclasses", "typing", "numpy", "ruckig"}
ALLOWED_OWN = ("errors", "geometry", "motion", "settings.model", "settings.numbers")


def _imports(path: Path) -> list[tuple[int, str]]:
    """(level, dotted module) of every import in the file (level 0: absolute)."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found += [(0, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            found.append((node.level, node.module or ""))
    return found


def _own_module(path: Path, level: int, module: str) -> str:
    """The import as a module path under controller/ ("settings.model")."""
    package = path.parent.relative_to(CONTROLLER).parts
    base = package[:len(package) - (level - 1)]
    return ".".join(base + tuple(filter(None, module.split("."))))


@pytest.mark.parametrize("path", PURE, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_pure_modules_import_only_maths_settings_and_errors(path):
    assert PURE, "no modules found"
    for level, module in _imports(path):
        if level == 0:
            assert module.split(".")[0] in ALLOWED_TOP, f"{path.name} imports {module}"
            continue
        own = _own_module(path, level, module)
        assert own.startswith(ALLOWED_OWN), f"{path.name} imports controller.{own}"


def test_the_check_itself_sees_a_forbidden_import(tmp_path):
    """The reader above resolves relative imports: `from ..runtime import x` in motion/ is runtime."""
    assert _own_module(CONTROLLER / "motion" / "planner.py", 2, "runtime.session") == "runtime.session"
    assert _own_module(CONTROLLER / "motion" / "planner.py", 1, "plan") == "motion.plan"
    assert not _own_module(CONTROLLER / "motion" / "planner.py", 3, "cli").startswith(ALLOWED_OWN)
