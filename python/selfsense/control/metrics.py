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

    The definitions are python-control's ``step_info`` applied to the response relative
    to the step's start, ``y - start``, with the final value taken as the target
    ``end - start``: times are read at the loop's own samples (the first sample at or
    beyond a threshold), so they are resolved to one loop period, exactly as
    ``control.step_info(y - start, t - t[0], yfinal=end - start)`` reads them.

    Attributes
    ----------
    start, end : float
        Reference before and after the step (units of the response, e.g. m).
    rise_time : float
        From the first sample at 10 % of the step to the first at 90 %, s
        (``RiseTime``); for a downward step this is the fall time.
    overshoot : float
        Largest excursion beyond the target in the step's direction, % of the step
        (``Overshoot``): for a fall, how far the response goes below the target.
    undershoot : float
        Largest excursion against the step's direction (before the start), % of the step
        (``Undershoot``, non-minimum-phase behaviour).
    settling_time : float
        Time from the step to the first sample after which the response stays within
        ``settling`` of the target (``SettlingTime``), s.
    steady_state_error : float
        ``|mean(y) - end| / |end|`` over the last ``tail`` of the hold, % (the seed's
        definition: error relative to the target level, not to the step).
    reasons : dict of str to str
        Why a metric is NaN.
    """

    start: float
    end: float
    rise_time: float = math.nan
    overshoot: float = math.nan
    undershoot: float = math.nan
    settling_time: float = math.nan
    steady_state_error: float = math.nan
    reasons: dict[str, str] = field(default_factory=dict)

    def as_dict(self, unit: str = "m") -> dict[str, float | dict[str, str]]:
        """The metrics with their units in the keys (``rise_time_s``, ``overshoot_pct``,
        ...; NaN where :attr:`reasons` says why); ``unit`` names the response's unit in
        the keys of ``start``/``end`` (``from_m``, ``to_m``)."""
        return {
            f"from_{unit}": self.start,
            f"to_{unit}": self.end,
            "rise_time_s": self.rise_time,
            "overshoot_pct": self.overshoot,
            "undershoot_pct": self.undershoot,
            "settling_time_s": self.settling_time,
            "steady_state_error_pct": self.steady_state_error,
            "reasons": dict(self.reasons),
        }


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
        See :class:`StepInfo` for the definitions (python-control's, on ``y - start``
        with the target as the final value).
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    info = StepInfo(start, end)
    span = end - start
    tail_mask = t >= t[-1] - tail
    if not len(t):
        info.reasons["steady_state_error"] = "no samples"
    elif end:
        info.steady_state_error = float(abs(np.mean(y[tail_mask]) - end) / abs(end) * 100)
    else:
        info.reasons["steady_state_error"] = "target is 0"
    if span == 0 or len(t) < 3:
        for k in ("rise_time", "overshoot", "undershoot", "settling_time"):
            info.reasons[k] = "no step"
        return info
    s = (y - start) / span  # normalised: 0 -> 1 in the step's direction
    i10 = np.flatnonzero(s >= 0.1)
    i90 = np.flatnonzero(s >= 0.9)
    if len(i10) and len(i90):
        info.rise_time = float(t[i90[0]] - t[i10[0]])
    else:
        info.reasons["rise_time"] = (
            "the response never reached " + ("10 %" if not len(i10) else "90 %") + " of the step"
        )
    info.overshoot = float(max(0.0, s.max() - 1.0) * 100)
    info.undershoot = float(max(0.0, -s.min()) * 100)
    outside = np.flatnonzero(np.abs(s - 1.0) >= settling)
    if not len(outside):
        info.settling_time = 0.0
    elif outside[-1] == len(s) - 1:
        info.reasons["settling_time"] = (
            f"still outside the ±{settling * 100:g} % band at the end of the hold"
        )
    else:
        info.settling_time = float(t[outside[-1] + 1] - t[0])
    return info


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
