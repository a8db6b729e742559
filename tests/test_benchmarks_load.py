"""Every script in benchmarks/ loads and says how it is run (`--help`), without running the
benchmark. The benchmarks run on demand, never in CI, so an import that broke or an API that was
renamed under them went unseen until someone wanted a figure (benchmarks/zenoh_heads.py did).

Each script is run by path as the developer runs it (`python benchmarks/x.py --help`: benchmarks/
is not a package, its folder is first on sys.path, a script imports the benchmark next door), in
this process: the libraries they import are loaded once, so the whole module takes seconds.
"""
from __future__ import annotations

import ast
import runpy
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"
SCRIPTS = sorted(BENCHMARKS.glob("*.py"))


def test_the_benchmarks_are_found():
    # a benchmarks/ folder moved or emptied would otherwise leave nothing to parametrize, and pass
    assert {"zenoh_heads.py", "control_loop.py", "camera.py"} <= {p.name for p in SCRIPTS}


@pytest.fixture
def run_as_a_script(monkeypatch):
    """sys.path and sys.modules as `python benchmarks/x.py` has them; the sibling benchmarks a
    script imported by their bare names (control_loop, rotctld) are forgotten afterwards."""
    monkeypatch.syspath_prepend(str(BENCHMARKS))
    before = set(sys.modules)
    yield
    for name in set(sys.modules) - before:
        origin = getattr(sys.modules[name], "__file__", None)
        if origin is not None and Path(origin).resolve().parent == BENCHMARKS:
            del sys.modules[name]


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda path: path.name)
def test_a_benchmark_loads_and_its_help_says_how_to_run_it(script, run_as_a_script, monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", [str(script), "--help"])
    with pytest.raises(SystemExit) as ended:
        runpy.run_path(str(script), run_name="__main__")
    assert ended.value.code == 0
    out, err = capsys.readouterr()
    assert err == ""
    # the help, and nothing before it: the parser runs before any of the benchmark's work
    assert out.startswith(f"usage: {script.name} [-h]")
    # the description is the script's own docstring (argparse rewraps it: compared without spaces)
    docstring = ast.get_docstring(ast.parse(script.read_text()))
    assert docstring, f"{script.name} has no docstring saying what it measures and how to run it"
    assert "".join(docstring.splitlines()[0].split()) in "".join(out.split())
