"""Long traces replayed window by window, the windows starting at setpoint standstills."""

import itertools

import numpy as np
import pytest

from sim_core import residuals
from sim_core.long_traces import MAX_WINDOW_S, replay_long, split_at_rest
from sim_core.machines import GEISS_AXES

DT = 2e-3  # s, a 2 ms trace (a SINUMERIK servo trace at 500 Hz)


def moves(duration_s: float, every_s: float, stroke_m: float = 0.1) -> tuple:
    """Back-and-forth moves of ``stroke_m`` (2 s each) every ``every_s``, at rest between."""
    t = np.arange(0.0, duration_s, DT)
    x = np.full_like(t, 0.5)
    for k, start in enumerate(np.arange(1.0, duration_s - 3.0, every_s)):
        x += stroke_m * (1 if k % 2 == 0 else -1) * np.clip((t - start) / 2.0, 0.0, 1.0)
    return t, x


def test_windows_start_at_the_end_of_a_standstill_and_fit_one_replay() -> None:
    t, x = moves(400.0, 10.0)
    starts = split_at_rest(t, x)
    assert starts[0] == 0 and len(starts) >= 4
    spans = np.diff([*t[starts], t[-1]])
    assert np.all(spans <= MAX_WINDOW_S)
    for i in starts[1:]:  # at rest up to the cut, in motion right after it
        assert x[i] == x[i - 10] and x[i + 2] != x[i]


def test_each_window_is_the_replay_of_that_stretch_from_rest() -> None:
    t, x = moves(250.0, 10.0)
    axis = GEISS_AXES["Y1"]
    joined = replay_long(axis, t, x)
    assert joined.t.size == t.size
    starts = [*split_at_rest(t, x), t.size]
    for a, b in itertools.pairwise(starts):
        stop = min(b + 1, t.size)
        alone = residuals.replay(axis, t[a:stop], x[a:stop])
        np.testing.assert_array_equal(joined.data[a:b], alone.data[: b - a])
    # across a cut the model is continuous: it had settled, and it starts at rest there
    x_l = joined.signal("x_L")
    for i in starts[1:-1]:
        assert abs(x_l[i] - x_l[i - 1]) < 1e-6
    assert np.max(np.abs(x - x_l)) < 0.01  # it follows the moves


def test_a_long_stretch_in_motion_is_refused() -> None:
    t = np.arange(0.0, 200.0, DT)
    x = 0.5 + 0.05 * np.sin(2 * np.pi * t / 7.0)  # never at rest
    with pytest.raises(ValueError, match="no setpoint standstill"):
        split_at_rest(t, x)
