"""The documentation stays true to the program: docs/cli.md is exactly what docs/make_cli_md.py
writes from today's argparse parsers (so it names every option), every relative link and anchor in
README.md and docs/*.md resolves, and table cells stay short enough to read."""
import importlib.util
import re
from pathlib import Path

import pytest

from pantilt.controller.cli.app import COMMANDS, build_command_parser

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
REGENERATE = ".venv/bin/python docs/make_cli_md.py"
MAX_CELL_CHARS = 150


def _generator():
    spec = importlib.util.spec_from_file_location("make_cli_md", ROOT / "docs" / "make_cli_md.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _command_section(text: str, name: str) -> str:
    start = text.index(f"\n## `pantilt {name}`\n")
    end = text.find("\n## ", start + 1)
    return text[start:end if end >= 0 else None]


def test_cli_page_is_what_the_generator_writes_from_todays_parsers():
    make = _generator()
    expected = make.render(make.TEMPLATE.read_text(encoding="utf-8"))
    assert (ROOT / "docs" / "cli.md").read_text(encoding="utf-8") == expected, \
        f"docs/cli.md is not current: run {REGENERATE} (after a merge that added or changed a flag)"


def test_cli_page_lists_every_option_of_every_command_in_its_section():
    text = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    for name in COMMANDS:
        section = _command_section(text, name)
        parser, _ = build_command_parser(name)
        # argparse has no public list of a parser's options: _actions is the one place they are
        options = {option for action in parser._actions for option in action.option_strings} - {"-h", "--help"}
        missing = sorted(option for option in options if not re.search(rf"^- `{re.escape(option)}[ `,]", section, re.M))
        assert not missing, f"docs/cli.md, `pantilt {name}`, lacks {missing}"


def test_sim_section_names_every_fault_kind_the_emulator_knows():
    from pantilt.sim.faults import SCHEDULED_KINDS

    section = _command_section((ROOT / "docs" / "cli.md").read_text(encoding="utf-8"), "sim")
    for kind in SCHEDULED_KINDS:
        assert f"`{kind}`" in section, kind


def test_generator_refuses_a_template_that_leaves_a_command_out():
    make = _generator()
    template = make.TEMPLATE.read_text(encoding="utf-8").replace("<!-- pantilt reboot -->", "")
    with pytest.raises(SystemExit, match="none for \\['reboot'\\]"):
        make.render(template)


# Flags the pages name that are not pantilt's: a benchmark's and pytest's own
OTHER_PROGRAMS_FLAGS = {"--minutes", "--memory-growth", "--model", "--strict-markers", "--durations", "--maxprocesses",
                        # benchmarks/camera.py
                        "--fast", "--tune", "--tilt", "--noise-px", "--fit", "--table", "--seeds"}


@pytest.mark.parametrize("page", [*PAGES, ROOT / "docs" / "cli.in.md"], ids=lambda page: page.name)
def test_every_flag_the_pages_name_is_one_pantilt_has(page):
    """The prose cannot keep a flag that was renamed or removed (the generated lists cannot either)."""
    flags = {option for name in COMMANDS for action in build_command_parser(name)[0]._actions
             for option in action.option_strings}
    named = set(re.findall(r"(?<![\w-])--[a-z][a-z0-9-]*", page.read_text(encoding="utf-8")))
    assert not named - flags - OTHER_PROGRAMS_FLAGS, page.name


# --- links -------------------------------------------------------------------------------------

LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def _prose(text: str) -> str:
    """The text without fenced code blocks and inline code, where brackets are not links."""
    text = re.sub(r"^```.*?^```", "", text, flags=re.S | re.M)
    return re.sub(r"`[^`\n]*`", "", text)


def _anchors(text: str) -> set[str]:
    """GitHub's heading anchors: lower case, punctuation dropped, spaces to hyphens, -1, -2 for repeats."""
    seen: dict[str, int] = {}
    anchors = set()
    for heading in re.findall(r"^#{1,6} +(.+?) *#*$", re.sub(r"^```.*?^```", "", text, flags=re.S | re.M), re.M):
        slug = re.sub(r"[^\w\- ]", "", heading.lower()).replace(" ", "-")
        count = seen.get(slug, 0)
        seen[slug] = count + 1
        anchors.add(slug if count == 0 else f"{slug}-{count}")
    return anchors


def broken_links(page: Path, text: str) -> list[str]:
    broken = []
    for target in LINK.findall(_prose(text)):
        if re.match(r"[a-z][a-z0-9+.-]*:", target):   # https:, mailto: ...: not ours to check
            continue
        path, _, anchor = target.partition("#")
        if not path:   # a heading of this page
            if anchor not in _anchors(text):
                broken.append(f"{target}: no such heading")
            continue
        file = (page.parent / path).resolve()
        if not file.exists():
            broken.append(f"{target}: no such file")
        elif anchor and file.suffix == ".md" and anchor not in _anchors(file.read_text(encoding="utf-8")):
            broken.append(f"{target}: no heading #{anchor} in {file.name}")
    return broken


@pytest.mark.parametrize("page", PAGES, ids=lambda page: page.name)
def test_every_relative_link_resolves(page):
    assert not broken_links(page, page.read_text(encoding="utf-8")), page.name


def test_the_link_check_sees_a_missing_file_and_a_missing_heading(tmp_path):
    (tmp_path / "other.md").write_text("# Other page\n\n## A section, with commas\n", encoding="utf-8")
    page = tmp_path / "page.md"
    text = ("[ok](other.md#a-section-with-commas) [gone](nowhere.md) [bad](other.md#no-such) [self](#top)\n"
            "`[code](nowhere.md)` [up](#nope)\n\n# Top\n")
    assert broken_links(page, text) == ["nowhere.md: no such file", "other.md#no-such: no heading #no-such in other.md",
                                        "#nope: no such heading"]


@pytest.mark.parametrize("page", PAGES, ids=lambda page: page.name)
def test_table_cells_stay_short(page):
    long_cells = []
    for number, line in enumerate(page.read_text(encoding="utf-8").splitlines(), 1):
        if line.startswith("|"):
            cells = re.split(r"(?<!\\)\|", line.strip())[1:-1]
            long_cells += [f"{page.name}:{number}: {len(cell.strip())} characters"
                           for cell in cells if len(cell.strip()) > MAX_CELL_CHARS]
    assert not long_cells, long_cells
