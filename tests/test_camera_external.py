"""A detector program (`--detector CMD`): a tiny Python script printing NDJSON pixel targets; its lines
parsed, its bad lines counted and named, its death reported with its status and last stderr line."""
import json
import shlex
import sys
import textwrap
import time

import pytest

from pantilt.controller.camera.external import MAX_LINE_BYTES, ExternalDetector, command_argv, parse_report
from pantilt.controller.errors import CameraError, UsageError

pytestmark = pytest.mark.slow     # each test runs a Python process

DEADLINE_S = 60.0


def detector_script(tmp_path, lines: list[str], *, then: str = "hold", stderr: str = "") -> list[str]:
    """argv of a program that prints `lines` on stdout, `stderr` on stderr, then holds (until stopped)
    or exits with status 3."""
    script = tmp_path / "detector.py"
    end = "time.sleep(600)" if then == "hold" else "sys.exit(3)"
    script.write_text(textwrap.dedent(f"""\
        import sys, time
        for line in {lines!r}:
            sys.stdout.write(line + "\\n")
        sys.stdout.flush()
        sys.stderr.write({stderr!r})
        sys.stderr.flush()
        {end}
        """))
    return [sys.executable, str(script)]


def test_its_pixel_targets_are_read_with_their_capture_time(tmp_path):
    lines = [json.dumps({"pixel": [100.5, 80.25], "age_s": 0.1}),
             json.dumps({"pixel": [120, 90], "age_s": 0.05, "size_px": 30, "confidence": 0.8, "label": "person"})]
    with ExternalDetector(detector_script(tmp_path, lines), clock=lambda: 500.0) as detector:   # lines arrive at 500 s
        count, latest = detector.next_report(after=1, timeout_s=DEADLINE_S)
        assert count == 2 and detector.bad_lines == 0
        assert (latest.u_px, latest.v_px, latest.size_px, latest.confidence, latest.label) == (120, 90, 30, 0.8,
                                                                                             "person")
        assert detector.detect() == latest
    assert latest.capture_s == pytest.approx(500.0 - 0.05)          # seen age_s before it arrived


def test_lost_clears_the_target(tmp_path):
    lines = [json.dumps({"pixel": [10, 20]}), json.dumps({"lost": True})]
    with ExternalDetector(detector_script(tmp_path, lines)) as detector:
        count, latest = detector.next_report(after=1, timeout_s=DEADLINE_S)
        assert count == 2 and latest is None and detector.detect() is None


def test_bad_lines_are_counted_and_named_and_skipped(tmp_path):
    lines = ["not json", "[1, 2]", json.dumps({"pixel": [1]}), json.dumps({"pixel": [1, 2], "age_s": -1}),
             json.dumps({"pixel": [1, "x"]}), "x" * (3 * MAX_LINE_BYTES), '{"pixel": [1e999, 2]}',
             json.dumps({"pixel": [7, 8]})]
    with ExternalDetector(detector_script(tmp_path, lines)) as detector:
        count, latest = detector.next_report(after=0, timeout_s=DEADLINE_S)   # the last line: all were read
        assert count == 1 and (latest.u_px, latest.v_px) == (7, 8)
        assert detector.bad_lines == 7
        assert detector.last_bad == 'line 7: expected {"pixel": [u, v], "age_s": S} or {"lost": true}'


def test_a_too_long_line_is_named_as_such(tmp_path):
    lines = ["y" * (MAX_LINE_BYTES + 10), json.dumps({"pixel": [3, 4]})]
    with ExternalDetector(detector_script(tmp_path, lines)) as detector:
        detector.next_report(after=0, timeout_s=DEADLINE_S)
        assert detector.last_bad == f"line 1: longer than {MAX_LINE_BYTES} bytes" and detector.bad_lines == 1


def test_its_death_is_an_error_naming_it_its_status_and_its_last_words(tmp_path):
    argv = detector_script(tmp_path, [json.dumps({"pixel": [5, 6]})], then="exit", stderr="model not found\n")
    with ExternalDetector(argv) as detector:
        with pytest.raises(CameraError) as died:
            detector.next_report(after=1, timeout_s=DEADLINE_S)
        with pytest.raises(CameraError):
            detector.detect()
    message = str(died.value)
    assert message.startswith(f"detector {argv[0]} {argv[1]}: the program ended (exit status 3)")
    assert message.endswith("its last words: model not found") and "\n" not in message


def test_a_program_that_cannot_be_started_is_one_line(tmp_path):
    with pytest.raises(UsageError, match=r"^detector .*no-such-program: cannot be started: No such file"):
        ExternalDetector([str(tmp_path / "no-such-program")])
    with pytest.raises(UsageError, match="give the program and its arguments"):
        ExternalDetector([])
    with pytest.raises(UsageError, match=r"^--detector 'python \"det.py': No closing quotation$"):
        ExternalDetector('python "det.py')
    with pytest.raises(UsageError, match=r"^--detector ' ': give the program and its arguments$"):
        ExternalDetector(" ")


def test_a_command_string_is_split_into_words_and_run_without_a_shell(tmp_path):
    script = detector_script(tmp_path, [json.dumps({"pixel": [1, 2]})])
    assert command_argv(f"{shlex.quote(script[0])} '{script[1]}' ; rm -rf x") == [*script, ";", "rm", "-rf", "x"]
    with ExternalDetector(shlex.join(script)) as detector:
        _, latest = detector.next_report(after=0, timeout_s=DEADLINE_S)
    assert (latest.u_px, latest.v_px) == (1, 2)


@pytest.mark.parametrize("line, problem", [
    (b"{", "not JSON"), (b"3", "not a JSON object"), (b'{"pixel": [true, 2]}', "expected"),
    (b'{"pixel": [1, 2], "age_s": "soon"}', "age_s 'soon'"), (b'{"pixel": [1, 2], "size_px": "big"}', "numbers"),
    (b"[" * 100000, "not JSON"),
])
def test_report_lines_that_are_refused(line, problem):
    with pytest.raises(ValueError, match=problem):
        parse_report(line, 0.0)


def test_closing_stops_what_the_program_started_too(tmp_path):
    # a shell running the detector in the background: that child holds stdout; close() ends the group
    inner = detector_script(tmp_path, [json.dumps({"pixel": [1, 2]})])
    pid_file = tmp_path / "inner.pid"
    shell = ["/bin/sh", "-c", f"{shlex.join(inner)} & echo $! > {shlex.quote(str(pid_file))}; wait"]
    with ExternalDetector(shell) as detector:
        detector.next_report(after=0, timeout_s=DEADLINE_S)
    inner_pid = int(pid_file.read_text())
    deadline_s = time.monotonic() + DEADLINE_S
    while alive(inner_pid) and time.monotonic() < deadline_s:     # the kernel delivers SIGTERM at once
        time.sleep(0.01)
    assert not alive(inner_pid)


def alive(pid: int) -> bool:
    """The process exists and is not a zombie (one reparented to a non-reaping init stays a zombie)."""
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False
