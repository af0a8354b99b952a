"""Scores of a calibration against the truth: RMSE, NRMSE, percent error, R^2, the phase
lag between two series, and all of them at once (:func:`metrics`). Definitions in
:mod:`selfsense.calibration`."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from selfsense._core import (
    SelfsenseError,
)

__all__ = ["PhaseLag", "metrics", "nrmse", "percent_error", "phase_lag", "r_squared", "rmse"]


def _pair(y_true: npt.ArrayLike, y_est: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    y = np.asarray(y_true, dtype=float).ravel()
    e = np.asarray(y_est, dtype=float).ravel()
    if y.shape != e.shape:
        raise SelfsenseError(f"y_true and y_est must have the same length: {y.size} != {e.size}")
    ok = np.isfinite(y) & np.isfinite(e)
    if ok.sum() < 2:
        raise SelfsenseError("need at least 2 finite (y_true, y_est) pairs")
    return y[ok], e[ok]


def rmse(y_true: npt.ArrayLike, y_est: npt.ArrayLike) -> float:
    """Root-mean-square error ``sqrt(mean((y_est - y_true)**2))``, output units.

    Parameters
    ----------
    y_true, y_est : array_like
        Truth and estimate, same length; pairs with a non-finite member are ignored.

    Returns
    -------
    float
    """
    y, e = _pair(y_true, y_est)
    return float(np.sqrt(np.mean((e - y) ** 2)))


def nrmse(y_true: npt.ArrayLike, y_est: npt.ArrayLike) -> float:
    """RMSE normalised by the range of the truth, ``RMSE / (max(y_true) - min(y_true))``.

    Parameters
    ----------
    y_true, y_est : array_like
        Truth and estimate (non-finite pairs ignored).

    Returns
    -------
    float
        Dimensionless; ``nan`` if the truth is constant.
    """
    y, e = _pair(y_true, y_est)
    span = float(np.max(y) - np.min(y))
    return rmse(y, e) / span if span > 0 else math.nan


def percent_error(y_true: npt.ArrayLike, y_est: npt.ArrayLike) -> float:
    """Percent error ``100 * RMSE / range(y_true)`` (``100 * nrmse``).

    Parameters
    ----------
    y_true, y_est : array_like
        Truth and estimate (non-finite pairs ignored).

    Returns
    -------
    float
        Percent.
    """
    return 100.0 * nrmse(y_true, y_est)


def r_squared(y_true: npt.ArrayLike, y_est: npt.ArrayLike) -> float:
    """Coefficient of determination ``1 - SS_res / SS_tot``.

    Parameters
    ----------
    y_true, y_est : array_like
        Truth and estimate (non-finite pairs ignored).

    Returns
    -------
    float
        At most 1; ``nan`` if the truth is constant.
    """
    y, e = _pair(y_true, y_est)
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    return 1.0 - float(np.sum((y - e) ** 2)) / ss_tot if ss_tot > 0 else math.nan


@dataclass(frozen=True)
class PhaseLag:
    """Lag of an estimate behind the truth, from their cross-correlation.

    Attributes
    ----------
    seconds : float
        Lag, s; positive when the estimate lags (``est(t) ~ truth(t - seconds)``).
    samples : float
        The same in samples (sub-sample, parabolic interpolation of the peak).
    degrees : float
        ``360 * f * seconds`` at the drive frequency ``f``; ``nan`` without ``f``.
    correlation : float
        Normalised correlation at the integer peak (Pearson, in [-1, 1]).
    """

    seconds: float
    samples: float
    degrees: float
    correlation: float


def _parabolic(ym1: float, y0: float, yp1: float) -> float:
    """Offset in (-0.5, 0.5) of the vertex of the parabola through three equally spaced points."""
    den = ym1 - 2.0 * y0 + yp1
    if den >= 0 or not math.isfinite(den):
        return 0.0
    return float(np.clip(0.5 * (ym1 - yp1) / den, -0.5, 0.5))


def phase_lag(
    y_est: npt.ArrayLike,
    y_true: npt.ArrayLike,
    dt: float,
    *,
    f: float | None = None,
    max_lag: float | None = None,
) -> PhaseLag:
    """Lag of ``y_est`` behind ``y_true`` by cross-correlation with sub-sample refinement.

    Parameters
    ----------
    y_est, y_true : array_like
        Estimate and truth, uniformly sampled at the same instants (same length).
    dt : float
        Sample interval, s.
    f : float, optional
        Drive frequency, Hz, to express the lag in degrees (``360 * f * lag``).
    max_lag : float, optional
        Largest lag searched, s (default a quarter period if ``f`` is given, else a quarter
        of the record); the peak is the largest normalised correlation within it.

    Returns
    -------
    PhaseLag
        Lag in seconds, samples and degrees, and the peak correlation.

    Notes
    -----
    Both series have their mean removed; the correlation at each lag is normalised by the
    overlap length and the series' norms. The integer peak is refined by fitting a
    parabola through it and its two neighbours.
    """
    e = np.asarray(y_est, dtype=float).ravel()
    y = np.asarray(y_true, dtype=float).ravel()
    if e.shape != y.shape:
        raise SelfsenseError(f"y_est and y_true must have the same length: {e.size} != {y.size}")
    if not (dt > 0 and math.isfinite(dt)):
        raise SelfsenseError(f"dt = {dt} must be finite and > 0 (s)")
    ok = np.isfinite(e) & np.isfinite(y)
    if ok.sum() < 8:
        raise SelfsenseError("phase_lag needs at least 8 finite samples")
    e = np.where(ok, e - e[ok].mean(), 0.0)
    y = np.where(ok, y - y[ok].mean(), 0.0)
    n = e.size
    if max_lag is None:
        max_lag = 0.25 / f if f else 0.25 * n * dt
    kmax = int(min(n - 2, max(1, round(max_lag / dt))))
    m = ok.astype(float)
    nfft = 1 << int(np.ceil(np.log2(2 * n)))

    def xc(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        # c[k] = sum_i a[i] * b[i - k], k = -kmax..kmax
        c = np.fft.irfft(np.fft.rfft(a, nfft) * np.conj(np.fft.rfft(b, nfft)), nfft)
        return np.concatenate([c[nfft - kmax :], c[: kmax + 1]])

    num = xc(e, y)
    ee = xc(e * e, m)
    yy = xc(m, y * y)
    r = num / np.sqrt(np.maximum(ee * yy, 1e-300))
    i = int(np.argmax(r))
    off = _parabolic(r[i - 1], r[i], r[i + 1]) if 0 < i < r.size - 1 else 0.0
    k = (i - kmax) + off
    lag = k * dt
    return PhaseLag(
        seconds=lag, samples=k, degrees=360.0 * f * lag if f else math.nan, correlation=float(r[i])
    )


def metrics(
    y_true: npt.ArrayLike, y_est: npt.ArrayLike, *, dt: float | None = None, f: float | None = None
) -> dict:
    """Every score of an estimate against the truth.

    Parameters
    ----------
    y_true, y_est : array_like
        Truth and estimate.
    dt : float, optional
        Uniform sample interval, s: adds ``lag_s`` (and ``lag_deg`` with ``f``) from
        :func:`phase_lag`.
    f : float, optional
        Drive frequency, Hz.

    Returns
    -------
    dict
        ``n``, ``r2``, ``rmse``, ``nrmse``, ``percent_error``, ``residual_std``,
        ``max_abs_error``, and ``lag_s``/``lag_deg`` when ``dt`` is given.
    """
    y, e = _pair(y_true, y_est)
    res = e - y
    out = {
        "n": int(y.size),
        "r2": r_squared(y, e),
        "rmse": rmse(y, e),
        "nrmse": nrmse(y, e),
        "percent_error": percent_error(y, e),
        "residual_std": float(np.std(res, ddof=1)) if y.size > 1 else math.nan,
        "max_abs_error": float(np.max(np.abs(res))),
    }
    if dt is not None:
        pl = phase_lag(y_est, y_true, dt, f=f)
        out["lag_s"] = pl.seconds
        out["lag_deg"] = pl.degrees
    return out


# ---------------------------------------------------------------------------------------
# robust least squares
