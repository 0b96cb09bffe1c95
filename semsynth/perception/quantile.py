"""np.percentile and np.median of a 1-D array of finite values, without their set-up cost.

numpy's functions check their arguments, move axes, look for NaNs and build index arrays
on every call: ~40-60 us a call here on the few-thousand-value arrays of the whole-object
merge, the wall lines and the tread test (about a dozen calls on the real Kinect frame,
measured here), against ~10 us for the partial sort itself. These are numpy's default
("linear") method step for step, the same ufuncs on the same dtypes, so they give the same
numbers bit for bit (tests/test_quantile.py compares them on random arrays of both float
types, even and odd sizes and the ends of the range); they are not for NaNs (numpy returns
NaN for an array that holds one, these do not look).
"""

from __future__ import annotations

import math

import numpy as np


def percentile(v: np.ndarray, q: float | list[float] | tuple[float, ...]) -> np.floating | np.ndarray:
    """``np.percentile(v, q)`` for a 1-D array ``v`` of finite values (q in 0..100).

    The index arithmetic is numpy's in Python floats (the same IEEE float64 operations:
    ``(n - 1) * (q / 100)``, its floor and the weight), the interpolation numpy's _lerp
    with the same ufuncs and dtypes."""
    v = np.asarray(v)
    n = v.size
    if n == 0:
        return np.percentile(v, q)  # numpy's NaN and warning
    weak = type(q) in (int, float)  # numpy's weak promotion of a Python number q
    prev, nxt, gamma = [], [], []
    for qi in ([q] if weak else q):
        virtual = (n - 1) * (float(qi) / 100)
        if virtual >= n - 1:  # at or past the last value numpy takes index -1 for both ends
            prev.append(n - 1)
            nxt.append(n - 1)
            gamma.append(virtual + 1)  # its weight: virtual less that index (-1)
        else:
            lo = math.floor(virtual)
            prev.append(lo)
            nxt.append(lo + 1)
            gamma.append(virtual - lo)
    part = np.partition(v, sorted(set(prev) | set(nxt)))
    if weak:
        a, b, t = part[prev[0]], part[nxt[0]], gamma[0]
    else:
        a, b, t = part[prev], part[nxt], np.array(gamma)
    diff = b - a  # numpy's _lerp: a + (b - a) t, and b - (b - a)(1 - t) from t = 0.5 on
    out = np.add(a, diff * t, out=...)
    np.subtract(b, diff * (1 - t), out=out, where=t >= 0.5, casting="unsafe", dtype=type(out.dtype))
    return out[()] if out.ndim == 0 else out


def median(v: np.ndarray) -> np.floating:
    """``np.median(v)`` for a 1-D array ``v`` of finite values: the mean of the middle one
    or two of a partial sort, by np.mean as numpy takes it."""
    v = np.asarray(v)
    n = v.size
    if n == 0:
        return np.median(v)  # numpy's NaN and warning
    half = n // 2
    kth = [half - 1, half] if n % 2 == 0 else [half]
    part = np.partition(v, kth)
    return np.mean(part[half - 1 : half + 1] if n % 2 == 0 else part[half : half + 1], axis=0)
