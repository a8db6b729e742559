"""`pantilt follow` against hostile lines (issue 22, item 3 and the bad-line flood): a 400-digit
integer or 30,000 levels of nesting is one warning with its line number, later lines still steer
the head, and the exit code is what any bad line gives (0, the bad lines counted); a flood of bad
lines is summarised. A subprocess on the embedded emulator, as in test_follow_cli.py."""
from __future__ import annotations

import re
import time

import pytest
from test_follow_cli import run_follow

from pantilt.controller.cli.bad_lines import FIRST_WARNINGS, SUMMARY_PERIOD_S
from pantilt.controller.runtime.trace import read_trace

pytestmark = pytest.mark.slow


def test_huge_numbers_and_deep_nesting_are_warned_and_later_lines_still_steer(tmp_path):
    trace = tmp_path / "follow.csv"
    lines = "\n".join(['{"pan": 20, "tilt": 5}', '{"pan": ' + "9" * 400 + ', "tilt": 0}', "[" * 30000 + "]" * 30000,
                       '{"by": {"pan": ' + "[" * 30000 + "]" * 30000 + '}}', '{"pan": -12, "tilt": 7}']) + "\n"
    done = run_follow(lines, "--trace", str(trace))
    err = done.stderr.decode()
    assert done.returncode == 0, err
    assert "Traceback" not in err
    warnings = [line for line in err.splitlines() if "warning" in line]
    assert [w.split("stdin:")[1].split(":")[0] for w in warnings] == ["2", "3", "4"]
    assert "pan: a 400-digit integer is beyond the range of a float" in warnings[0]
    assert "nested deeper than 8 levels" in warnings[1] and "nested deeper than 8 levels" in warnings[2]
    assert "followed 2 commands, 3 bad lines skipped" in done.stdout.decode()
    columns, _ = read_trace(str(trace))
    assert (columns["pan_cmd"][-1], columns["tilt_cmd"][-1]) == (pytest.approx(-12), pytest.approx(7))


ONE_BY_ONE = re.compile(r"warning: stdin:(\d+): not JSON")
SUMMARY = re.compile(r"warning: stdin: (\d+) more bad lines? since line (\d+), skipped "
                     r"\(the last, line (\d+): not JSON")


def test_a_flood_of_bad_lines_gets_a_few_warnings_a_summary_and_the_total():
    bad = 20000
    started_s = time.monotonic()
    done = run_follow("not json\n" * bad + '{"pan": 3, "tilt": 1}\n')
    elapsed_s = time.monotonic() - started_s
    err = done.stderr.decode()
    assert done.returncode == 0, err[-2000:]
    # only the bad-line warnings: a loaded machine adds others (a servo's watchdog re-armed, ...)
    one_by_one = [int(m.group(1)) for m in ONE_BY_ONE.finditer(err)]
    summaries = [tuple(map(int, m.groups())) for m in SUMMARY.finditer(err)]
    assert one_by_one == list(range(1, FIRST_WARNINGS + 1)), err[-2000:]
    assert summaries, err[-2000:]
    # the rest said in summaries covering every later line once, in order, up to the last bad one
    expected_from = FIRST_WARNINGS + 1
    for count, since, last in summaries:
        assert since == expected_from and count == last - since + 1, summaries
        expected_from = last + 1
    assert expected_from == bad + 1, summaries
    # at most one a period while the flood lasts (the period on the command's own clock: never more
    # than the time it ran, however slow), and the rest at the end (the bound on virtual time:
    # test_hardening_commands.py)
    assert len(summaries) <= elapsed_s / SUMMARY_PERIOD_S + 1, (summaries, elapsed_s)
    assert f"followed 1 command, {bad} bad lines skipped" in done.stdout.decode()
