"""The metrics of the validation cases on time series: the pressure-quality metrics of
:mod:`mpsval.vv.metrics` (step noise, high-frequency RMS) made safe for records too short for
them (NaN, not an error; ``mpsval.vv.metrics.smoothed`` is the moving average made safe), and the
event metrics (first crossing, peak, duration, impulse, window mean, RMS difference) defined here.
tests/test_validation.py checks them on synthetic series with known answers.
"""

from __future__ import annotations

import math

import numpy as np

from mpsval.vv import metrics
from mpsval.vv import reference_data as ref


def _safe(fn, *args, **kwargs) -> float:
    """fn(*args) or NaN when the series is too short for it (metrics raise ValueError then)."""
    try:
        return float(fn(*args, **kwargs))
    except ValueError:
        return math.nan


def step_noise(t, y, span: tuple[float, float]) -> float:
    """:func:`mpsval.vv.metrics.step_noise` over ``span``; NaN when the run does not cover it."""
    return _safe(metrics.step_noise, t, y, span) if len(t) and t[-1] >= span[1] else math.nan


def hf_rms(t, y, span: tuple[float, float], width: float) -> float:
    """:func:`mpsval.vv.metrics.hf_rms` over ``span``; NaN when the run does not cover it."""
    return _safe(metrics.hf_rms, t, y, span, width) if len(t) and t[-1] >= span[1] else math.nan


def largest(y) -> float:
    return float(np.max(y)) if len(y) else math.nan


def window(t: np.ndarray, t0: float, t1: float) -> np.ndarray:
    """Boolean mask of the samples with t0 <= t <= t1."""
    t = np.asarray(t)
    return (t >= t0) & (t <= t1)


def first_crossing(t: np.ndarray, y: np.ndarray, threshold: float) -> float:
    """The first t at which y exceeds ``threshold``; NaN if it never does."""
    return ref.first_crossing(t, y, threshold)


def peak(t: np.ndarray, y: np.ndarray, t0: float, t1: float) -> tuple[float, float]:
    """(instant, value) of the maximum of y over [t0, t1]; NaNs if the window holds no sample."""
    mask = window(t, t0, t1)
    if not mask.any() or not math.isfinite(t0):
        return math.nan, math.nan
    k = int(np.argmax(np.where(mask, y, -np.inf)))
    return float(np.asarray(t)[k]), float(np.asarray(y)[k])


def duration_above_half(t: np.ndarray, y: np.ndarray, t_peak: float) -> float:
    """Length of the contiguous interval around ``t_peak`` over which y >= y(t_peak) / 2 (the full
    width at half maximum of a peak); NaN for a NaN peak."""
    if not math.isfinite(t_peak):
        return math.nan
    t, y = np.asarray(t), np.asarray(y)
    k = int(np.argmin(abs(t - t_peak)))
    half = 0.5 * y[k]
    lo = k
    while lo > 0 and y[lo - 1] >= half:
        lo -= 1
    hi = k
    while hi < len(y) - 1 and y[hi + 1] >= half:
        hi += 1
    return float(t[hi] - t[lo])


def impulse(t: np.ndarray, y: np.ndarray, t0: float, t1: float) -> float:
    """Trapezoid integral of y over [t0, t1] (y interpolated at the ends); NaN if t1 passes the
    series' end or t0 is NaN."""
    t, y = np.asarray(t, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if not (math.isfinite(t0) and t1 <= t[-1] and t0 >= t[0]):
        return math.nan
    inner = window(t, t0, t1)
    ts = np.concatenate([[t0], t[inner], [t1]])
    ys = np.concatenate([[np.interp(t0, t, y)], y[inner], [np.interp(t1, t, y)]])
    return float(np.sum(0.5 * (ys[1:] + ys[:-1]) * np.diff(ts)))


def window_mean(t: np.ndarray, y: np.ndarray, t0: float, t1: float) -> float:
    """Mean of the samples in [t0, t1]; NaN when the series does not cover the window."""
    t = np.asarray(t)
    if t[0] > t0 or t[-1] < t1:
        return math.nan
    return float(np.mean(np.asarray(y)[window(t, t0, t1)]))


def rms_difference(t_sim, y_sim, t_ref, y_ref, t0: float, t1: float) -> float:
    """RMS of (simulated - reference) at the reference's samples in [t0, t1], the simulation
    interpolated linearly; NaN when the simulation does not cover the window."""
    t_sim = np.asarray(t_sim)
    if t_sim[0] > t0 or t_sim[-1] < t1:
        return math.nan
    mask = window(t_ref, t0, t1)
    diff = np.interp(np.asarray(t_ref)[mask], t_sim, y_sim) - np.asarray(y_ref)[mask]
    return float(np.sqrt(np.mean(diff ** 2)))

