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
    if np.isnan(values).any():
        return np.nan
    virtual = (values.size - 1) * (q / 100)
    lo = int(np.floor(virtual))
    hi = min(lo + 1, values.size - 1)
    ordered = np.partition(values, lo)
    a = ordered[lo]
    b = ordered[lo + 1:].min() if hi > lo else a
    gamma = virtual - lo
    return b - (b - a) * (1 - gamma) if gamma >= 0.5 else a + (b - a) * gamma


@numba.njit(cache=True, nogil=True)
def median(values):
    """np.median(values) of a non-empty (N,) array, bit for bit: the middle order statistic, or the mean of the
    middle two, summed in the array's own precision (NaN where a value is NaN)."""
    if np.isnan(values).any():
        return np.nan
    half = values.size // 2
    ordered = np.partition(values, half)
    if values.size % 2:
        return ordered[half]
    return (ordered[:half].max() + ordered[half]) / 2
