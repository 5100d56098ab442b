"""Min/max-preserving downsampling against a brute-force reference."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.services.downsample import minmax, minmax_indices


@settings(max_examples=200, deadline=None)
@given(n=st.integers(1, 5000), max_points=st.integers(2, 600), seed=st.integers(0, 10_000))
def test_every_bucket_keeps_its_extremes(n: int, max_points: int, seed: int) -> None:
    y = np.random.default_rng(seed).standard_normal(n)
    t = np.arange(n) * 1e-3
    t_out, y_out = minmax(t, y, max_points)
    assert y_out.size <= max_points
    assert np.all(np.diff(t_out) > 0)  # in time order, no sample twice
    assert y_out.max() == y.max() and y_out.min() == y.min()
    keep = minmax_indices(y, max_points)
    np.testing.assert_array_equal(t_out, t[keep])
    if n > max_points:  # each bucket's own min and max, by brute force
        buckets = max_points // 2
        w = n // buckets
        for b in range(buckets):
            seg = y[b * w : (b + 1) * w if b < buckets - 1 else n]
            assert seg.max() in y_out and seg.min() in y_out
