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
        w, r = divmod(n, buckets)  # near-equal buckets: the first r hold one sample more
        edges = [b * w + min(b, r) for b in range(buckets + 1)]
        widths = np.diff(edges)
        assert widths.max() - widths.min() <= 1
        for b in range(buckets):
            seg = y[edges[b] : edges[b + 1]]
            assert seg.max() in y_out and seg.min() in y_out


@settings(max_examples=200, deadline=None)
@given(n=st.integers(3, 40_000), max_points=st.integers(2, 4000), seed=st.integers(0, 10_000))
def test_the_kept_samples_reach_the_end_without_a_long_last_gap(
    n: int, max_points: int, seed: int
) -> None:
    """No bucket is wider than ceil(n / buckets): a last bucket holding the leftover samples
    (768 of a 32768-sample AE record at 4000 points) drew a long straight segment at the
    chart's right edge and dropped the record's end."""
    y = np.random.default_rng(seed).standard_normal(n)
    keep = minmax_indices(y, max_points)
    if n <= max_points:
        assert keep.size == n
        return
    widest = -(-n // (max_points // 2))
    assert n - 1 - keep[-1] < widest  # the last bucket's extremes lie in its last `widest`
    assert np.diff(keep).max() < 2 * widest
