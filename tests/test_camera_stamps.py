"""camera/stamps.py: a camera's own picture stamps onto our monotonic clock, checked against the
times the pictures were really taken (drawn here: a camera clock with an offset and a drift, delays
that are never negative and sometimes long, as on a busy machine), never against the code's own
arithmetic."""
import numpy as np
import pytest

from pantilt.controller.camera.stamps import RESYNC_S, SAME_HOST_S, WINDOW, FrameTimes, OwnClocks, StampClock

LINK_S = 0.04            # the least delay from a stamp to its arrival (encode, send, read)


def pictures(count: int, *, offset_s: float, held_up_s: float, seed: int = 0, fps: float = 30.0,
             quick_every: int = 1, drift: float = 0.0):
    """(stamp on the camera's clock, arrival on ours, the time the stamp was taken on ours): each
    picture held up 0..held_up_s beyond LINK_S, except every `quick_every`-th which comes at once
    (0: none does)."""
    rng = np.random.default_rng(seed)
    for k in range(count):
        taken_s = 100.0 + k / fps
        quick = quick_every > 0 and k % quick_every == 0
        held_s = 0.0 if quick else float(rng.uniform(0.0, held_up_s))
        yield taken_s * (1 + drift) - offset_s, taken_s + LINK_S + held_s, taken_s


def test_the_least_delay_sets_the_offset_so_pictures_held_up_are_timed_as_if_they_were_not():
    clock = StampClock()
    errors = []
    for stamp_s, arrival_s, taken_s in pictures(300, offset_s=5000.0, held_up_s=0.5, quick_every=7):
        capture_s = clock.map(stamp_s, arrival_s)
        assert capture_s <= arrival_s
        errors.append(capture_s - (taken_s + LINK_S))     # against when it would have come, not held up
    assert max(np.abs(errors[7:])) < 1e-9                 # from the first quick picture on: exact
    assert clock.offset_s == pytest.approx(5000.0 + LINK_S) and clock.uncertainty_s < 1e-9
    # the arrival time (what a stamp-less picture is timed by) is wrong by the hold-up
    held = [a - (t + LINK_S) for _, a, t in pictures(300, offset_s=5000.0, held_up_s=0.5, quick_every=7)]
    assert max(held) > 0.4


def test_before_a_quick_picture_the_uncertainty_covers_the_error_of_the_offset():
    # every picture held up: the offset is too large by the least hold-up, and the gap between the
    # two least delays says about how much (it is an estimate: it need only be of that size)
    clock = StampClock()
    misses, uncertainties = [], []
    for stamp_s, arrival_s, taken_s in pictures(200, offset_s=-3.0, held_up_s=0.3, seed=4, quick_every=0):
        capture_s = clock.map(stamp_s, arrival_s)
        misses.append(capture_s - (taken_s + LINK_S))
        uncertainties.append(clock.uncertainty_s)
    assert all(m >= -1e-12 for m in misses)                # never earlier than the truth: only ever late
    assert misses[-1] < 0.01 and uncertainties[-1] < 0.02   # 200 pictures: a few ms
    assert 0.2 * misses[5] < uncertainties[5] < 20 * misses[5]


def test_a_drifting_camera_clock_is_followed_and_a_clock_stepped_back_starts_again():
    clock = StampClock()
    worst = 0.0
    for stamp_s, arrival_s, taken_s in pictures(3 * WINDOW, offset_s=0.0, held_up_s=0.05, drift=1e-4):
        worst = max(worst, abs(clock.map(stamp_s, arrival_s) - (taken_s + LINK_S)))
    # 100 ppm is 2 ms over the 20 s window: the offset follows the drift within that
    assert worst < 0.003 + 1e-9
    stepped = StampClock()
    for stamp_s, arrival_s, _ in pictures(10, offset_s=0.0, held_up_s=0.0):
        stepped.map(stamp_s, arrival_s)
    # the camera's clock set back an hour (NTP): the old offset would put pictures an hour early
    stamp_s, arrival_s = 200.0 - 3600.0, 200.0 + LINK_S
    assert stepped.map(stamp_s, arrival_s) == pytest.approx(arrival_s)
    assert stepped.offset_s == pytest.approx(3600.0 + LINK_S)
    # set back by less than a picture's interval: the stamp goes backwards, and that restarts it too
    assert stepped.map(stamp_s - 0.01, arrival_s + 0.03) == pytest.approx(arrival_s + 0.03)
    # held up by more than RESYNC_S beyond the least: taken as a stepped clock, not as a slow link
    slow = StampClock()
    slow.map(10.0, 10.0 + LINK_S)
    assert slow.map(11.0, 11.0 + LINK_S + RESYNC_S + 1.0) == pytest.approx(11.0 + LINK_S + RESYNC_S + 1.0)


def test_stamps_on_our_own_clocks_are_recognised_and_a_clock_elsewhere_is_not():
    wall_minus_monotonic = 1.7e9
    own = OwnClocks(lambda: wall_minus_monotonic)
    for stamp_s, arrival_s, taken_s in pictures(20, offset_s=0.0, held_up_s=0.4):     # the monotonic clock
        assert own.stamp_on_monotonic(stamp_s, arrival_s) == pytest.approx(taken_s)
    wall = OwnClocks(lambda: wall_minus_monotonic)
    for stamp_s, arrival_s, taken_s in pictures(20, offset_s=-wall_minus_monotonic, held_up_s=0.4):
        assert wall.stamp_on_monotonic(stamp_s, arrival_s) == pytest.approx(taken_s)    # mjpg-streamer here
    esp32 = OwnClocks(lambda: wall_minus_monotonic)                 # its time since boot: 20 minutes
    assert all(esp32.stamp_on_monotonic(s, a) is None for s, a, _ in pictures(20, offset_s=100.0 - 1200.0,
                                                                                 held_up_s=0.1))
    # near our clock by chance, then beyond SAME_HOST_S: not ours, and never again taken for ours
    chance = OwnClocks(lambda: wall_minus_monotonic)
    assert chance.stamp_on_monotonic(99.0, 100.0) == pytest.approx(99.0)
    assert chance.stamp_on_monotonic(100.0, 101.0 + SAME_HOST_S) is None
    assert chance.stamp_on_monotonic(101.0, 101.5) is None
    # a stamp after its own arrival is no clock of ours either
    assert OwnClocks(lambda: wall_minus_monotonic).stamp_on_monotonic(100.5, 100.0) is None


def test_frame_times_take_the_stamp_on_our_clock_as_the_bound_and_time_the_unstamped_by_arrival():
    times = FrameTimes(wall_minus_monotonic=lambda: 1.7e9)
    for stamp_s, arrival_s, taken_s in pictures(30, offset_s=0.0, held_up_s=0.3, seed=2):
        capture_s, early_s, own_s = times.take(arrival_s, stamp_s)
        assert own_s == pytest.approx(taken_s) and early_s == 0.0 and capture_s <= arrival_s
    elsewhere = FrameTimes(wall_minus_monotonic=lambda: 1.7e9)
    for stamp_s, arrival_s, _ in pictures(5, offset_s=-9000.0, held_up_s=0.3, seed=2, quick_every=0):
        capture_s, early_s, own_s = elsewhere.take(arrival_s, stamp_s)
        assert own_s is None and capture_s <= arrival_s
    assert early_s > 0.0                                   # five held-up pictures: the offset is uncertain
    assert FrameTimes().take(12.5) == (12.5, 0.0, None)
