"""Fuzz: whatever a user feeds the loader (and the planner behind it), the only failure is a located
SequenceError; never a traceback of another kind."""
import math
import os

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pantilt.controller.errors import SequenceError
from pantilt.controller.sequence.reader import MOVE_KEYS, REPEAT_KEYS, TARGET_KEYS, TOP_KEYS, load_sequence_text
from pantilt.controller.settings.model import DEFAULT_HEAD

# PANTILT_FUZZ_EXAMPLES=5000 for a long hunt; the default keeps the suite quick.
EXAMPLES = int(os.environ.get("PANTILT_FUZZ_EXAMPLES", 100))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
FUZZ_SLOW = settings(max_examples=max(1, EXAMPLES // 2), deadline=None,
                     suppress_health_check=[HealthCheck.too_slow])
KEYS = sorted(set(TOP_KEYS + MOVE_KEYS + REPEAT_KEYS + TARGET_KEYS + ("wait", "poses")))

scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-10**30, 10**30), st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12), st.sampled_from(["home", "forever", ".inf", "inf", "1e999", "0x1F", "~", "2001-02-30"]))
keys = st.one_of(st.sampled_from(KEYS), st.text(max_size=8))
documents = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=5), st.dictionaries(keys, inner, max_size=6)), max_leaves=30)


def loads_or_locates(text):
    try:
        load_sequence_text(text, "fuzz.yaml")
    except SequenceError as err:
        assert str(err).startswith("fuzz.yaml")
        assert "\n" not in str(err)


@pytest.mark.slow
@FUZZ
@given(st.text(max_size=200))
def test_random_text(text):
    loads_or_locates(text)


@FUZZ
@given(st.binary(max_size=200))
def test_random_bytes(data):
    loads_or_locates(data)


@pytest.mark.slow   # about a second or more of emulator time or examples
@FUZZ
@given(documents)
def test_random_documents(document):
    loads_or_locates(yaml.safe_dump(document))


@pytest.mark.slow
@FUZZ_SLOW
@given(st.dictionaries(keys, documents, max_size=4))
def test_random_top_level_mappings(document):
    loads_or_locates(yaml.safe_dump(document))


# Plausible sequences: the right keys with random values, planned too (planning errors are located).
numbers = st.one_of(st.floats(-400, 400), st.integers(-400, 400), st.sampled_from([0, 1e-9, math.inf, "x"]))
targets = st.one_of(
    st.fixed_dictionaries({"pan": numbers, "tilt": numbers}),
    st.fixed_dictionaries({"quat": st.lists(st.floats(-1.5, 1.5), min_size=3, max_size=5)}),
    st.fixed_dictionaries({"look_at": st.lists(st.floats(-5, 5), min_size=3, max_size=3)}),
    st.fixed_dictionaries({"by": st.fixed_dictionaries({}, optional={"pan": numbers, "tilt": numbers})}),
    st.sampled_from(["a", "b", "nowhere"]))
moves = st.fixed_dictionaries({"move": targets}, optional={
    "speed": st.one_of(st.floats(-10, 400), st.sampled_from([1e-300, 0.05, 0.1])),
    "accel": st.one_of(st.floats(-10, 2000), st.just(math.inf)),
    "duration": st.floats(-1, 5), "jerk": st.floats(1, 5000), "name": st.text(max_size=5)})
waits = st.fixed_dictionaries({"wait": st.floats(-1, 2)})
steps = st.recursive(st.one_of(moves, waits), lambda inner: st.fixed_dictionaries(
    {"repeat": st.integers(-1, 3), "steps": st.lists(inner, min_size=0, max_size=3)}), max_leaves=6)
sequences = st.fixed_dictionaries(
    {"poses": st.fixed_dictionaries({"a": targets.filter(lambda t: not isinstance(t, str)),
                                     "b": st.fixed_dictionaries({"pan": st.floats(-90, 90),
                                                                 "tilt": st.floats(-45, 45)})}),
     "steps": st.lists(steps, min_size=0, max_size=5)},
    optional={"speed": st.floats(1, 200), "accel": st.floats(1, 2000), "rate": st.sampled_from([20, 50, 100])})


@pytest.mark.slow   # about a second or more of emulator time or examples
@FUZZ
@given(sequences, st.floats(-180, 180), st.floats(-90, 90))
def test_plausible_sequences_plan_or_fail_located(document, from_pan_deg, from_tilt_deg):
    from pantilt.controller.sequence.timeline import plan_sequence

    try:
        seq = load_sequence_text(yaml.safe_dump(document), "fuzz.yaml")
        timeline = plan_sequence(seq, DEFAULT_HEAD, from_pan_deg, from_tilt_deg)
    except SequenceError as err:
        assert err.line is not None, str(err)
        return
    plan = timeline.plan
    assert DEFAULT_HEAD.pan.contains(plan.pan_deg.min(), 1e-6) and DEFAULT_HEAD.pan.contains(plan.pan_deg.max(), 1e-6)
    assert DEFAULT_HEAD.tilt.contains(plan.tilt_deg.min(), 1e-6)
    assert DEFAULT_HEAD.tilt.contains(plan.tilt_deg.max(), 1e-6)
    assert len(plan.step) == len(plan.t_s)


# Typos in a real file: the issue's example with characters deleted, inserted or replaced.
def _issue_example():
    from test_sequence_file import ISSUE_EXAMPLE

    return ISSUE_EXAMPLE


edits = st.lists(st.tuples(st.sampled_from(["delete", "insert", "replace"]), st.integers(0, 10_000),
                           st.sampled_from(list(" \t\n:-{}[],#&*!|>'\"0123456789.abcxyz"))),
                 min_size=1, max_size=4)


@FUZZ
@given(edits)
def test_typos_in_the_issue_example(changes):
    from pantilt.controller.sequence.timeline import plan_sequence

    text = _issue_example()
    for kind, position, char in changes:
        i = position % (len(text) + 1)
        if kind == "delete":
            text = text[:i] + text[i + 1:]
        elif kind == "insert":
            text = text[:i] + char + text[i:]
        else:
            text = text[:i] + char + text[i + 1:]
    try:
        plan_sequence(load_sequence_text(text, "fuzz.yaml"), DEFAULT_HEAD)
    except SequenceError as err:
        assert str(err).startswith("fuzz.yaml") and "\n" not in str(err)
