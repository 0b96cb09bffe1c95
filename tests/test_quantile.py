"""perception.quantile: np.percentile and np.median bit for bit (#11 item 8: speed without a
changed output)."""

from __future__ import annotations

import numpy as np

from semsynth.perception.quantile import median, percentile


def _same(got, want) -> None:
    got, want = np.asarray(got), np.asarray(want)
    assert got.dtype == want.dtype and got.shape == want.shape
    np.testing.assert_array_equal(got, want)  # equal values (not approximately)
    assert np.array_equal(np.signbit(got), np.signbit(want))


def test_percentile_and_median_are_numpys():
    rng = np.random.default_rng(11)
    qs = (0, 2, 5, 10, 50, 90, 95, 98, 100, 90.0, 33.3, [10, 90], [2, 98], (5, 50, 95))
    n_tried = 0
    for dtype in (np.float32, np.float64):
        for n in (1, 2, 3, 4, 7, 10, 11, 100, 101, 1000, 4097):
            for scale in (1.0, 1e-3, 50.0):
                v = (rng.normal(size=n) * scale).astype(dtype)
                if n > 3:
                    v[:2] = v[2]  # ties
                before = v.copy()
                for q in qs:
                    _same(percentile(v, q), np.percentile(v, q))
                    n_tried += 1
                _same(median(v), np.median(v))
                np.testing.assert_array_equal(v, before)  # the input is left as it was
    # values that make the interpolation's two forms (a + d t, b - d (1 - t)) differ in float
    v = np.array([0.1, 0.7, 0.3, 1e8, -3.0], dtype=np.float32)
    for q in np.linspace(0, 100, 401):
        _same(percentile(v, float(q)), np.percentile(v, float(q)))
    assert n_tried > 900
