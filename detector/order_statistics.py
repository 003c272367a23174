"""Order statistics of small arrays, compiled: the values numpy's median and percentile give, without their
call overhead (tens of microseconds a call, paid per part and per finger column in the grasp stage)."""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def quantile(values, q):
    """np.percentile(values, q) of a non-empty (N,) float64 array, bit for bit: its linear method, the two order
    statistics about (N - 1) q / 100, interpolated as numpy interpolates them (NaN where a value is NaN).
    q: percent, in [0, 100]."""
    if _has_nan(values):
        return np.nan
    virtual = (values.size - 1) * (q / 100)
    lo = int(np.floor(virtual))
    ordered = values.copy()
    a = _select(ordered, lo)
    b = ordered[lo + 1:].min() if lo + 1 < values.size else a
    gamma = virtual - lo
    return b - (b - a) * (1 - gamma) if gamma >= 0.5 else a + (b - a) * gamma


@numba.njit(cache=True, nogil=True)
def median(values):
    """np.median(values) of a non-empty (N,) array, bit for bit: the middle order statistic, or the mean of the
    middle two, summed in the array's own precision (NaN where a value is NaN)."""
    if _has_nan(values):
        return np.nan
    half = values.size // 2
    ordered = values.copy()
    upper = _select(ordered, half)
    if values.size % 2:
        return upper
    return (ordered[:half].max() + upper) / 2


@numba.njit(cache=True, nogil=True)
def _select(values, k):
    """The k-th smallest of values (0-based), found in place (Hoare's quickselect): afterwards values[:k] hold
    none larger and values[k + 1:] none smaller."""
    lo, hi = 0, values.size - 1
    while lo < hi:
        pivot = values[(lo + hi) // 2]
        i, j = lo, hi
        while i <= j:
            while values[i] < pivot:
                i += 1
            while values[j] > pivot:
                j -= 1
            if i <= j:
                values[i], values[j] = values[j], values[i]
                i += 1
                j -= 1
        if k <= j:
            hi = j
        elif k >= i:
            lo = i
        else:
            break
    return values[k]


@numba.njit(cache=True, nogil=True)
def _has_nan(values):
    for x in values:
        if x != x:
            return True
    return False
