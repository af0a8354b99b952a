"""Closed-loop performance metrics, as the seed paper reports them and as python-control
users know them (``step_info``-style names). Every metric that a response does not allow
(no settling, a non-monotone crossing) is NaN with a reason, never a wrong number."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass
class StepInfo:
    """Metrics of one step of a reference.

    Attributes
    ----------
    start, end : float
        Reference before and after the step (units of the response, e.g. m).
    rise_time : float
        10-90 % of the step, s (``RiseTime``); for a downward step this is the fall time.
    overshoot : float
        Peak beyond the final value, % of the step (``Overshoot``).
    settling_time : float
        Time after the step until the response stays within ``settling`` of the final
        value (``SettlingTime``), s.
    steady_state_error : float
        ``|mean(y) - end| / |end|`` over the last ``tail`` of the hold, % (the seed's
        definition: error relative to the target).
    reasons : dict of str to str
        Why a metric is NaN.
    """

    start: float
    end: float
    rise_time: float = math.nan
    overshoot: float = math.nan
    settling_time: float = math.nan
    steady_state_error: float = math.nan
    reasons: dict[str, str] = field(default_factory=dict)


def step_info(
    t: np.ndarray,
    y: np.ndarray,
    start: float,
    end: float,
    *,
    settling: float = 0.02,
    tail: float = 1.0,
) -> StepInfo:
    """Metrics of a response ``y(t)`` to a step from ``start`` to ``end`` at ``t[0]``.

    Parameters
    ----------
    t : ndarray
        Times, s, from the step to the end of the hold.
    y : ndarray
        Response (same units as the reference).
    start, end : float
        Reference before and after.
    settling : float
        Settling band, fraction of the step (default 2 %).
    tail : float
        Length of the end of the hold used for the steady-state error, s.

    Returns
    -------
    StepInfo
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    info = StepInfo(start, end)
    span = end - start
    if span == 0 or len(t) < 3:
        info.reasons = {k: "no step" for k in ("rise_time", "overshoot", "settling_time")}
        return info
    s = (y - start) / span  # normalised: 0 -> 1
    tail_mask = t >= t[-1] - tail
    info.steady_state_error = (
        float(abs(np.mean(y[tail_mask]) - end) / abs(end) * 100) if end else math.nan
    )
    if not end:
        info.reasons["steady_state_error"] = "target is 0"
    i10 = np.flatnonzero(s >= 0.1)
    i90 = np.flatnonzero(s >= 0.9)
    if len(i10) and len(i90):
        info.rise_time = float(_cross(t, s, 0.9, i90[0]) - _cross(t, s, 0.1, i10[0]))
    else:
        info.reasons["rise_time"] = (
            "the response never reached " + ("10 %" if not len(i10) else "90 %") + " of the step"
        )
    final = np.mean(s[tail_mask])
    info.overshoot = float(max(0.0, (s.max() - max(final, 1.0)) * 100)) if len(i90) else math.nan
    if not len(i90):
        info.reasons["overshoot"] = "the response never reached 90 % of the step"
    outside = np.flatnonzero(np.abs(s - 1.0) > settling)
    if not len(outside):
        info.settling_time = 0.0
    elif outside[-1] == len(s) - 1:
        info.reasons["settling_time"] = (
            f"still outside the ±{settling * 100:g} % band at the end of the hold"
        )
    else:
        info.settling_time = float(t[outside[-1] + 1] - t[0])
    return info


def _cross(t, s, level, i):
    if i == 0:
        return t[0]
    a, b = s[i - 1], s[i]
    return t[i - 1] + (level - a) / (b - a) * (t[i] - t[i - 1]) if b != a else t[i]


def tracking_error(y: np.ndarray, r: np.ndarray) -> float:
    """RMS tracking error as % of the reference's range (the seed's ramp metric).

    Parameters
    ----------
    y, r : ndarray
        Response and reference.

    Returns
    -------
    float
        ``rms(y - r) / (max(r) - min(r)) * 100``.
    """
    r = np.asarray(r, float)
    rng = float(np.ptp(r))
    if rng == 0:
        return math.nan
    return float(np.sqrt(np.mean((np.asarray(y, float) - r) ** 2)) / rng * 100)


def sine_lag(t: np.ndarray, y: np.ndarray, r: np.ndarray, f: float) -> float:
    """Phase lag of ``y`` behind ``r`` at frequency ``f``, degrees (least-squares fit of a
    sine and cosine at ``f`` to each signal).

    Parameters
    ----------
    t : ndarray
        Times, s.
    y, r : ndarray
        Response and reference.
    f : float
        The reference's frequency, Hz.

    Returns
    -------
    float
        ``angle(R) - angle(Y)`` in degrees, positive when ``y`` lags.
    """
    t = np.asarray(t, float)
    basis = np.stack(
        [np.cos(2 * np.pi * f * t), np.sin(2 * np.pi * f * t), np.ones_like(t)], axis=1
    )

    def phase(v):
        c, *_ = np.linalg.lstsq(basis, np.asarray(v, float), rcond=None)
        return math.atan2(-c[1], c[0])

    lag = math.degrees(phase(r) - phase(y))
    return (lag + 180) % 360 - 180
