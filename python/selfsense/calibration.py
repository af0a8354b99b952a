"""Calibration: fit displacement (or strain, or force) as a function of capacitance.

A HASEL's capacitance-to-displacement relation has no closed form (zipping electrodes,
liquid dielectric, instabilities), so the seed paper fits one per actuator design: a
second-order polynomial in MATLAB, and ``d = a + b*exp(c*C)`` in the authors' firmware.
This module fits those forms and a monotone one, robustly, and scores them:

* :func:`fit_polynomial` (any order up to 8, 2 by default), :func:`fit_exponential`,
  :func:`fit_monotone` (isotonic regression on quantile bins, then a PCHIP curve), and
  :func:`fit` which dispatches on a form name (``"poly2"``, ``"exponential"``, ...).
* Robust losses by iteratively reweighted least squares (``robust="huber"`` by default,
  ``"soft_l1"``, ``"bisquare"`` or ``None``); rows with a NaN or an infinity are dropped and
  counted.
* :func:`select_model`: blocked k-fold cross-validated RMSE of several forms.
* Metrics: :func:`r_squared`, :func:`rmse`, :func:`nrmse`, :func:`percent_error`,
  :func:`phase_lag`, all in :func:`metrics`.
* :class:`Calibration`: evaluates in the Rust core (:class:`selfsense._core.CalibrationMap`),
  round-trips through JSON and exports a C header for firmware.

Definitions (``y`` the truth, ``yhat`` the estimate, ``n`` points):

* ``RMSE = sqrt(mean((yhat - y)**2))`` in output units;
* ``NRMSE = RMSE / (max(y) - min(y))`` (normalised by the range of the truth, as the
  paper's Fig. 3g-h);
* ``percent error = 100 * NRMSE`` (the paper's "% error" beside an RMSE in mm is consistent
  with this reading: 0.04 mm at 2.92 % means a range of about 1.4 mm);
* ``R^2 = 1 - sum((y - yhat)**2) / sum((y - mean(y))**2)``.

Inputs are SI where they have a unit (farads, metres); arbitrary units (a board's raw DFT
output) are fine too: the map does not care, and the unit is stored as metadata.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from selfsense._core import (
    CALIBRATION_MAX_KNOTS,
    CALIBRATION_MAX_ORDER,
    CalibrationMap,
    SelfsenseError,
)

__all__ = [
    "Calibration",
    "ModelSelection",
    "PhaseLag",
    "fit",
    "fit_exponential",
    "fit_monotone",
    "fit_polynomial",
    "metrics",
    "nrmse",
    "percent_error",
    "phase_lag",
    "r_squared",
    "rmse",
    "select_model",
]

MAX_ORDER = CALIBRATION_MAX_ORDER
MAX_KNOTS = CALIBRATION_MAX_KNOTS
FORMS = ("polynomial", "exponential", "monotone")
_ROBUST = (None, "huber", "soft_l1", "bisquare")
_OUTLIER_Z = 3.5  # residuals beyond this many robust sigmas are counted as outliers

# ---------------------------------------------------------------------------------------
# metrics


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


def _clean(x: npt.ArrayLike, y: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray, int]:
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    if x.shape != y.shape:
        raise SelfsenseError(f"x and y must have the same length: {x.size} != {y.size}")
    ok = np.isfinite(x) & np.isfinite(y)
    return x[ok], y[ok], int(x.size - ok.sum())


def _scaling(x: np.ndarray) -> tuple[float, float]:
    lo, hi = float(np.min(x)), float(np.max(x))
    if not hi > lo:
        raise SelfsenseError(f"x is constant ({lo}): cannot fit a calibration to one input value")
    return 0.5 * (lo + hi), 0.5 * (hi - lo)


def _robust_scale(r: np.ndarray, floor: float) -> float:
    s = 1.4826 * float(np.median(np.abs(r - np.median(r))))
    return max(s, floor)


def _weights(r: np.ndarray, s: float, loss: str | None) -> np.ndarray:
    z = np.abs(r) / s
    if loss is None:
        return np.ones_like(z)
    if loss == "huber":
        k = 1.345
        return np.where(z <= k, 1.0, k / np.maximum(z, 1e-300))
    if loss == "soft_l1":
        return 1.0 / np.sqrt(1.0 + z * z)
    if loss == "bisquare":
        c = 4.685
        return np.where(z < c, (1.0 - (z / c) ** 2) ** 2, 0.0)
    raise SelfsenseError(f"robust must be one of {_ROBUST}, got {loss!r}")


def _check_robust(robust: str | None) -> str | None:
    if robust in ("none", "linear", False):
        return None
    if robust not in _ROBUST:
        raise SelfsenseError(
            f"robust must be one of None, 'huber', 'soft_l1', 'bisquare', got {robust!r}"
        )
    return robust


def _irls(solve, y: np.ndarray, robust: str | None, max_iter: int = 100, tol: float = 1e-9):
    """Iteratively reweighted least squares. ``solve(w) -> (params, yhat)`` does a weighted fit.

    Stops when no fitted value moves by more than ``tol`` times the range of ``y``.
    """
    w = np.ones_like(y)
    params, yhat = solve(w)
    if robust is None:
        return params, yhat, w, 0
    floor = 1e-12 * max(float(np.ptp(y)), 1e-300)
    it = 0
    for it in range(1, max_iter + 1):
        s = _robust_scale(y - yhat, floor)
        w = _weights(y - yhat, s, robust)
        if robust == "bisquare" and np.count_nonzero(w) < 0.5 * w.size:
            w = _weights(y - yhat, s, "huber")  # a descending loss needs a sane start
        params, new_yhat = solve(w)
        step = float(np.max(np.abs(new_yhat - yhat)))
        yhat = new_yhat
        if step <= tol * max(float(np.ptp(y)), 1e-300):
            break
    return params, yhat, w, it


def _fit_meta(
    x: np.ndarray, y: np.ndarray, yhat: np.ndarray, w: np.ndarray, dropped: int, robust, iters: int
) -> dict:
    res = yhat - y
    s = _robust_scale(res, 1e-300)
    outliers = int(np.count_nonzero(np.abs(res - np.median(res)) > _OUTLIER_Z * s)) if s > 0 else 0
    inl = np.abs(res - np.median(res)) <= _OUTLIER_Z * s if s > 0 else np.ones(res.size, bool)
    m = metrics(y, yhat)
    meta = {
        "n_points": int(x.size),
        "n_dropped_nonfinite": dropped,
        "n_outliers": outliers,
        "robust": robust,
        "irls_iterations": iters,
        "input_range": [float(np.min(x)), float(np.max(x))],
        "output_range": [float(np.min(y)), float(np.max(y))],
        "residual_robust_std": s,
        "metrics": m,
    }
    if outliers and inl.sum() >= 2:
        meta["metrics_inliers"] = metrics(y[inl], yhat[inl])
    return meta


# ---------------------------------------------------------------------------------------
# fits


def fit_polynomial(
    x: npt.ArrayLike,
    y: npt.ArrayLike,
    order: int = 2,
    *,
    robust: str | None = "huber",
    **names: str,
) -> Calibration:
    """Fit ``y = sum_k p[k] * u**k``, ``u = (x - centre) / scale``, by (robust) least squares.

    Parameters
    ----------
    x : array_like
        Sensed input (capacitance, F, or a board's raw output).
    y : array_like
        Truth (displacement, m; or strain, force), same length.
    order : int, default 2
        Polynomial order, 0 to 8 (the paper uses 2).
    robust : {"huber", "soft_l1", "bisquare", None}, default "huber"
        Loss, minimised by iteratively reweighted least squares with the residual scale
        re-estimated (MAD) at each step. ``None``: ordinary least squares.
    **names : str
        ``input_name``, ``input_unit``, ``output_name``, ``output_unit`` for the metadata.

    Returns
    -------
    Calibration
        ``centre``/``scale`` map the input range onto ``[-1, 1]`` (conditioning); rows with a
        non-finite value are dropped and counted in ``metadata["n_dropped_nonfinite"]``.
    """
    robust = _check_robust(robust)
    if not (isinstance(order, (int, np.integer)) and 0 <= order <= MAX_ORDER):
        raise SelfsenseError(f"order = {order!r} must be an integer in 0..{MAX_ORDER}")
    xs, ys, dropped = _clean(x, y)
    if xs.size < order + 1:
        raise SelfsenseError(
            f"need at least {order + 1} finite rows for order {order}, got {xs.size}"
        )
    centre, scale = _scaling(xs)
    u = (xs - centre) / scale
    a = np.vander(u, order + 1, increasing=True)

    def solve(w):
        sw = np.sqrt(w)
        p, *_ = np.linalg.lstsq(a * sw[:, None], ys * sw, rcond=None)
        return p, a @ p

    p, yhat, w, it = _irls(solve, ys, robust)
    meta = _fit_meta(xs, ys, yhat, w, dropped, robust, it)
    return Calibration(
        "polynomial",
        {"coeffs": [float(v) for v in p], "centre": centre, "scale": scale},
        metadata=meta,
        **names,
    )


def fit_exponential(
    x: npt.ArrayLike,
    y: npt.ArrayLike,
    *,
    robust: str | None = "huber",
    rate_bound: float = 30.0,
    **names: str,
) -> Calibration:
    """Fit ``y = a + b * exp(c * u)``, ``u = (x - centre) / scale`` (the authors' firmware form).

    Parameters
    ----------
    x, y : array_like
        Sensed input and truth.
    robust : {"huber", "soft_l1", "bisquare", None}, default "huber"
        Loss (see :func:`fit_polynomial`).
    rate_bound : float, default 30
        Largest ``|c|`` searched, per unit of ``u`` (``u`` spans [-1, 1]).
    **names : str
        Metadata names and units.

    Returns
    -------
    Calibration
        With ``centre = 0, scale = 1`` the parameters would be those of
        ``d = a + b*exp(c*C)``; :meth:`Calibration.raw_exponential` gives them.

    Notes
    -----
    Variable projection: for a fixed rate ``c`` the model is linear in ``(a, b)``, so the
    (weighted) residual is minimised over ``c`` alone, by a grid over ``[-rate_bound,
    rate_bound]`` then golden-section refinement; robust weights are updated around it.
    """
    robust = _check_robust(robust)
    xs, ys, dropped = _clean(x, y)
    if xs.size < 3:
        raise SelfsenseError(f"need at least 3 finite rows for an exponential fit, got {xs.size}")
    centre, scale = _scaling(xs)
    u = (xs - centre) / scale

    def linear(c, w):
        # columns 1 and exp(c*(u - u_max)) (or u_min for c < 0): both bounded by 1, so the
        # 2x2 normal equations stay well conditioned for any |c| <= rate_bound
        ref_u = 1.0 if c > 0 else -1.0
        e = np.exp(c * (u - ref_u))
        s0, s1, s2 = np.sum(w), np.dot(w, e), np.dot(w, e * e)
        t0, t1 = np.dot(w, ys), np.dot(w, e * ys)
        det = s0 * s2 - s1 * s1
        if not det > 1e-14 * s0 * s2:
            return np.array([t0 / s0, 0.0]), np.full_like(ys, t0 / s0), math.inf
        a0 = (s2 * t0 - s1 * t1) / det
        b0 = (s0 * t1 - s1 * t0) / det
        yhat = a0 + b0 * e
        r = ys - yhat
        return np.array([a0, b0 * math.exp(-c * ref_u)]), yhat, float(np.dot(w, r * r))

    grid = np.concatenate([-np.geomspace(rate_bound, 1e-2, 60), np.geomspace(1e-2, rate_bound, 60)])
    state = {"c": None}

    def golden(lo, hi, w):
        g = (math.sqrt(5) - 1) / 2
        a_, b_ = lo, hi
        c1, c2 = b_ - g * (b_ - a_), a_ + g * (b_ - a_)
        f1, f2 = linear(c1, w)[2], linear(c2, w)[2]
        for _ in range(100):
            if f1 < f2:
                b_, c2, f2 = c2, c1, f1
                c1 = b_ - g * (b_ - a_)
                f1 = linear(c1, w)[2]
            else:
                a_, c1, f1 = c1, c2, f2
                c2 = a_ + g * (b_ - a_)
                f2 = linear(c2, w)[2]
            if abs(b_ - a_) < 1e-9 * (1 + abs(a_)):
                break
        return 0.5 * (a_ + b_)

    def solve(w):
        c = None
        prev = state["c"]
        if prev is not None:  # warm start: a narrow bracket around the last rate
            d = max(0.2 * abs(prev), 0.05)
            lo, hi = (
                (max(prev - d, 1e-3), prev + d) if prev > 0 else (prev - d, min(prev + d, -1e-3))
            )
            c = golden(lo, hi, w)
            if min(abs(c - lo), abs(c - hi)) < 1e-3 * d:
                c = None  # hit the bracket: search the whole grid again
        if c is None:
            cost = np.array([linear(c_, w)[2] for c_ in grid])
            i = int(np.argmin(cost))
            lo = grid[max(i - 1, 0)]
            hi = grid[min(i + 1, grid.size - 1)]
            if lo < 0 < hi:  # do not bracket the degenerate c = 0 (collinear columns)
                lo, hi = (lo, -1e-3) if grid[i] < 0 else (1e-3, hi)
            c = golden(lo, hi, w)
        state["c"] = c
        ab, yhat, _ = linear(c, w)
        return np.array([ab[0], ab[1], c]), yhat

    p, yhat, w, it = _irls(solve, ys, robust)
    meta = _fit_meta(xs, ys, yhat, w, dropped, robust, it)
    params = {
        "a": float(p[0]),
        "b": float(p[1]),
        "c": float(p[2]),
        "centre": centre,
        "scale": scale,
    }
    return Calibration("exponential", params, metadata=meta, **names)


def _pava(y: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Weighted pool-adjacent-violators: the non-decreasing least-squares fit to ``y``."""
    vals, wts, cnt = [], [], []
    for v, wi in zip(y.tolist(), w.tolist()):
        vals.append(v)
        wts.append(wi)
        cnt.append(1)
        while len(vals) > 1 and vals[-2] > vals[-1]:
            wsum = wts[-2] + wts[-1]
            v2 = (vals[-2] * wts[-2] + vals[-1] * wts[-1]) / wsum
            c2 = cnt[-2] + cnt[-1]
            vals[-2:], wts[-2:], cnt[-2:] = [v2], [wsum], [c2]
    return np.repeat(vals, cnt)


def fit_monotone(
    x: npt.ArrayLike,
    y: npt.ArrayLike,
    *,
    knots: int = 12,
    robust: str | None = "huber",
    increasing: bool | None = None,
    **names: str,
) -> Calibration:
    """Fit a monotone curve: isotonic regression on quantile bins, then a PCHIP interpolant.

    Parameters
    ----------
    x, y : array_like
        Sensed input and truth.
    knots : int, default 12
        Number of quantile bins of ``x`` (2 to 32); each gives one knot at its median ``x``.
    robust : {"huber", "soft_l1", "bisquare", None}, default "huber"
        Any robust loss makes each bin's value its median ``y`` (outliers cannot move it);
        ``None`` uses the bin mean.
    increasing : bool, optional
        Direction; default the sign of the correlation of ``x`` and ``y``.
    **names : str
        Metadata names and units.

    Returns
    -------
    Calibration
        Monotone by construction (the Fritsch-Carlson slopes keep monotone knots monotone);
        linear beyond the outer knots, with the end slopes.
    """
    robust = _check_robust(robust)
    if not (isinstance(knots, (int, np.integer)) and 2 <= knots <= MAX_KNOTS):
        raise SelfsenseError(f"knots = {knots!r} must be an integer in 2..{MAX_KNOTS}")
    xs, ys, dropped = _clean(x, y)
    if xs.size < 2 * knots:
        raise SelfsenseError(
            f"need at least {2 * knots} finite rows for {knots} knots, got {xs.size}"
        )
    _scaling(xs)
    order = np.argsort(xs, kind="stable")
    xo, yo = xs[order], ys[order]
    if increasing is None:
        increasing = bool(np.corrcoef(xo, yo)[0, 1] >= 0) if np.ptp(yo) > 0 else True
    edges = np.linspace(0, xo.size, knots + 1).round().astype(int)
    kx, ky, kw = [], [], []
    for i0, i1 in zip(edges[:-1], edges[1:]):
        if i1 <= i0:
            continue
        kx.append(float(np.median(xo[i0:i1])))
        ky.append(float(np.median(yo[i0:i1]) if robust else np.mean(yo[i0:i1])))
        kw.append(float(i1 - i0))
    kx, ky, kw = np.array(kx), np.array(ky), np.array(kw)
    # equal medians (ties in x): merge
    ux, inv = np.unique(kx, return_inverse=True)
    if ux.size < kx.size:
        ky = np.bincount(inv, ky * kw) / np.bincount(inv, kw)
        kw = np.bincount(inv, kw)
        kx = ux
    if kx.size < 2:
        raise SelfsenseError("x has fewer than 2 distinct bin medians: cannot fit a monotone curve")
    sgn = 1.0 if increasing else -1.0
    ky = sgn * _pava(sgn * ky, kw)
    cal = Calibration("monotone", {"x": kx.tolist(), "y": ky.tolist()}, **names)
    yhat = cal(xs)
    cal.metadata = _fit_meta(xs, ys, yhat, np.ones_like(ys), dropped, robust, 0)
    cal.metadata["increasing"] = increasing
    return cal


_FORM_RE = re.compile(r"^(poly|polynomial)(\d+)?$")


def fit(x: npt.ArrayLike, y: npt.ArrayLike, form: str = "poly2", **kwargs: Any) -> Calibration:
    """Fit a calibration of the named form.

    Parameters
    ----------
    x, y : array_like
        Sensed input and truth.
    form : str, default "poly2"
        ``"polyN"`` (order N, 0-8; ``"polynomial"`` is order 2), ``"exponential"`` (or
        ``"exp"``), ``"monotone"``.
    **kwargs
        Passed to :func:`fit_polynomial`, :func:`fit_exponential` or :func:`fit_monotone`.

    Returns
    -------
    Calibration
    """
    m = _FORM_RE.match(form)
    if m:
        order = int(m.group(2)) if m.group(2) else kwargs.pop("order", 2)
        return fit_polynomial(x, y, order, **kwargs)
    if form in ("exponential", "exp"):
        return fit_exponential(x, y, **kwargs)
    if form == "monotone":
        return fit_monotone(x, y, **kwargs)
    raise SelfsenseError(
        f"unknown form {form!r}: use 'polyN' (N = 0..8), 'exponential' or 'monotone'"
    )


@dataclass
class ModelSelection:
    """Result of :func:`select_model`.

    Attributes
    ----------
    table : list of dict
        One row per form: ``form``, ``cv_rmse`` (the score: mean over folds of the held-out
        RMSE), ``cv_rmse_std``, ``cv_nrmse`` (pooled held-out RMSE over the range of the
        truth), ``cv_rmse_all`` (mean held-out RMSE over every point, whatever the score),
        ``n_params``, ``n_excluded_outliers`` (held-out points left out of the score),
        ``n_beyond_3p5_sigma`` (held-out points beyond 3.5 robust sigmas of the training fit).
    score : str
        ``"inlier_rmse"`` or ``"rmse"``.
    best_form : str
        The form with the lowest ``cv_rmse`` (ties within 1 % go to fewer parameters).
    best : Calibration
        ``best_form`` refitted on all the data.
    folds : int
        Number of folds.
    """

    table: list[dict]
    best_form: str
    best: Calibration
    folds: int
    score: str = "rmse"

    def __str__(self) -> str:
        lines = [
            f"{'form':<12} {'cv_rmse':>12} {'+-':>10} {'cv_nrmse':>9} {'all pts':>12} {'params':>6}   (score: {self.score})"
        ]
        for r in self.table:
            mark = " *" if r["form"] == self.best_form else ""
            lines.append(
                f"{r['form']:<12} {r['cv_rmse']:12.5g} {r['cv_rmse_std']:10.3g} {r['cv_nrmse']:9.4f} "
                f"{r['cv_rmse_all']:12.5g} {r['n_params']:6d}{mark}"
            )
        return "\n".join(lines)


def _kwargs_for(form: str, kwargs: dict) -> dict:
    """The subset of ``kwargs`` the fit of ``form`` accepts (e.g. ``knots`` only for monotone)."""
    import inspect

    if _FORM_RE.match(form):
        fn = fit_polynomial
    elif form in ("exponential", "exp"):
        fn = fit_exponential
    else:
        fn = fit_monotone
    params = inspect.signature(fn).parameters
    names = {"input_name", "input_unit", "output_name", "output_unit"}
    return {k: v for k, v in kwargs.items() if k in params or k in names}


def _n_params(form: str, kwargs: dict) -> int:
    m = _FORM_RE.match(form)
    if m:
        return (int(m.group(2)) if m.group(2) else 2) + 1
    if form in ("exponential", "exp"):
        return 3
    return 2 * kwargs.get("knots", 12)


def select_model(
    x: npt.ArrayLike,
    y: npt.ArrayLike,
    forms: Sequence[str] = ("poly1", "poly2", "poly3", "exponential", "monotone"),
    *,
    folds: int = 5,
    robust: str | None = "huber",
    score: str | None = None,
    **kwargs: Any,
) -> ModelSelection:
    """Compare calibration forms by blocked k-fold cross-validated RMSE.

    Parameters
    ----------
    x, y : array_like
        Sensed input and truth, in time order.
    forms : sequence of str
        Form names as for :func:`fit`.
    folds : int, default 5
        Number of contiguous blocks; each is held out once. Contiguous blocks (not a random
        split) because neighbouring samples of a recording are strongly correlated: a random
        split would score interpolation between near-duplicates.
    robust : str or None, default "huber"
        Loss of every fit.
    score : {"inlier_rmse", "rmse"}, optional
        What ranks the forms. ``"rmse"``: RMSE over every held-out point.
        ``"inlier_rmse"`` (the default with a robust loss): RMSE over the held-out points
        within 3.5 robust sigmas of the training fit (an outlier says nothing about which
        form is right, but dominates a squared error). Both are in the table.
    **kwargs
        Passed to the fits that take them (e.g. ``knots`` to the monotone fit, names and
        units to all).

    Returns
    -------
    ModelSelection
    """
    if score is None:
        score = "rmse" if _check_robust(robust) is None else "inlier_rmse"
    if score not in ("rmse", "inlier_rmse"):
        raise SelfsenseError(f"score must be 'rmse' or 'inlier_rmse', got {score!r}")
    xs, ys, _ = _clean(x, y)
    if folds < 2 or xs.size < 4 * folds:
        raise SelfsenseError(
            f"folds = {folds} needs folds >= 2 and at least {4 * folds} finite rows (got {xs.size})"
        )
    edges = np.linspace(0, xs.size, folds + 1).round().astype(int)
    span = float(np.ptp(ys)) or math.nan
    table = []
    for form in forms:
        errs, errs_all, sq, cnt, n_out = [], [], 0.0, 0, 0
        for i0, i1 in zip(edges[:-1], edges[1:]):
            test = np.zeros(xs.size, bool)
            test[i0:i1] = True
            try:
                cal = fit(xs[~test], ys[~test], form, robust=robust, **_kwargs_for(form, kwargs))
                e_all = cal(xs[test]) - ys[test]
            except SelfsenseError:
                e_all = np.full(int(test.sum()), math.inf)
                sres = math.inf
            else:
                sres = cal.metadata["residual_robust_std"]
            keep = np.abs(e_all) <= _OUTLIER_Z * sres
            n_out += int(e_all.size - keep.sum())
            e = e_all[keep] if (score == "inlier_rmse" and keep.any()) else e_all
            errs.append(float(np.sqrt(np.mean(e**2))))
            errs_all.append(float(np.sqrt(np.mean(e_all**2))))
            sq += float(np.sum(e**2))
            cnt += e.size
        table.append(
            {
                "form": form,
                "cv_rmse": float(np.mean(errs)),
                "cv_rmse_std": float(np.std(errs, ddof=1)),
                "cv_nrmse": math.sqrt(sq / cnt) / span,
                "cv_rmse_all": float(np.mean(errs_all)),
                "n_params": _n_params(form, kwargs),
                "n_excluded_outliers": n_out if score == "inlier_rmse" else 0,
                "n_beyond_3p5_sigma": n_out,
            }
        )
    best_rmse = min(r["cv_rmse"] for r in table)
    if not math.isfinite(best_rmse):
        raise SelfsenseError("every form failed to fit in cross-validation")
    near = [r for r in table if r["cv_rmse"] <= 1.01 * best_rmse]
    best = min(near, key=lambda r: (r["n_params"], r["cv_rmse"]))["form"]
    cal = fit(xs, ys, best, robust=robust, **_kwargs_for(best, kwargs))
    cal.metadata["model_selection"] = {"folds": folds, "score": score, "table": table}
    return ModelSelection(table=table, best_form=best, best=cal, folds=folds, score=score)


# ---------------------------------------------------------------------------------------
# the Calibration object

_C_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_JSON_FORMAT = "selfsense.calibration/1"


def _c_lit(v: float, ctype: str) -> str:
    if not math.isfinite(v):
        raise SelfsenseError(f"cannot export a non-finite coefficient ({v}) to C")
    s = repr(float(v))
    if "e" not in s and "." not in s:
        s += ".0"
    return s + ("f" if ctype == "float" else "")


@dataclass
class Calibration:
    """A fitted map from a sensed input (capacitance) to a physical output (displacement).

    Parameters
    ----------
    form : {"polynomial", "exponential", "monotone"}
        The map's form.
    params : dict
        Its parameters, as :class:`selfsense._core.CalibrationMap` takes them:
        ``coeffs, centre, scale`` (polynomial, increasing powers of
        ``u = (x - centre) / scale``); ``a, b, c, centre, scale`` (exponential,
        ``a + b*exp(c*u)``); ``x, y`` and optionally ``slopes`` (monotone knots).
    input_name, input_unit : str, default "capacitance", "F"
        What the input is, and its unit.
    output_name, output_unit : str, default "displacement", "m"
        What the output is, and its unit.
    metadata : dict, optional
        Fit metadata (points used and dropped, outliers, metrics, ranges, ...).

    Notes
    -----
    Calling the object evaluates in the Rust core. Inputs outside
    ``metadata["input_range"]`` are extrapolated (polynomial/exponential by their formula,
    monotone linearly); check :meth:`in_range` where that matters.
    """

    form: str
    params: dict
    input_name: str = "capacitance"
    input_unit: str = "F"
    output_name: str = "displacement"
    output_unit: str = "m"
    metadata: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.form not in FORMS:
            raise SelfsenseError(f"form must be one of {FORMS}, got {self.form!r}")
        p = dict(self.params)
        if self.form == "polynomial":
            self._map = CalibrationMap.polynomial(
                p["coeffs"], p.get("centre", 0.0), p.get("scale", 1.0)
            )
        elif self.form == "exponential":
            self._map = CalibrationMap.exponential(
                p["a"], p["b"], p["c"], p.get("centre", 0.0), p.get("scale", 1.0)
            )
        else:
            self._map = CalibrationMap.monotone(p["x"], p["y"], p.get("slopes"))
        # store the complete, normalised parameters (the monotone form gains its slopes)
        self.params = {
            k: (list(v) if isinstance(v, (list, tuple)) else float(v))
            for k, v in self._map.params.items()
        }

    def __reduce__(self):
        # the core map is rebuilt from the parameters (pickling for process pools, Dask)
        return (Calibration.from_dict, (self.to_dict(),))

    def __call__(self, x: npt.ArrayLike | float) -> Any:
        """Evaluate at ``x`` (float or array; an array keeps its shape), in the core.

        NaN in gives NaN out. A finite input whose value is beyond the float64 range (huge
        coefficients, a steep exponential) raises :class:`selfsense.SelfsenseError` naming
        ``x`` and the element, rather than returning an infinity.
        """
        return self._map(x)

    @property
    def core(self) -> CalibrationMap:
        """The core map (:class:`selfsense._core.CalibrationMap`), for the real-time pipeline."""
        return self._map

    def in_range(self, x: npt.ArrayLike) -> np.ndarray:
        """``True`` where ``x`` lies within the fitted input range (``metadata["input_range"]``)."""
        lo, hi = self.metadata.get("input_range", [-math.inf, math.inf])
        x = np.asarray(x, dtype=float)
        return (x >= lo) & (x <= hi)

    def raw_polynomial(self) -> list[float]:
        """Polynomial coefficients in powers of the raw input ``x`` (increasing).

        Expanding ``u = (x - centre) / scale`` is ill-conditioned when the input is far from
        zero compared with its range (e.g. capacitances in farads): prefer the scaled form
        for evaluation; this is for reports and comparison with other tools.
        """
        if self.form != "polynomial":
            raise SelfsenseError(
                f"raw_polynomial needs a polynomial calibration, this one is {self.form}"
            )
        c, s = self.params["centre"], self.params["scale"]
        p = np.polynomial.Polynomial(self.params["coeffs"])
        lin = np.polynomial.Polynomial([-c / s, 1.0 / s])
        return [float(v) for v in p(lin).coef]

    def raw_exponential(self) -> tuple[float, float, float]:
        """``(a, b, c)`` of ``y = a + b*exp(c*x)`` in the raw input (the firmware's form)."""
        if self.form != "exponential":
            raise SelfsenseError(
                f"raw_exponential needs an exponential calibration, this one is {self.form}"
            )
        p = self.params
        k = p["c"] / p["scale"]
        return p["a"], p["b"] * math.exp(-k * p["centre"]), k

    # ---- serialisation

    def to_dict(self) -> dict:
        """Plain-dict form (what :meth:`to_json` writes)."""
        from selfsense import __version__

        return {
            "format": _JSON_FORMAT,
            "form": self.form,
            "params": self.params,
            "input": {"name": self.input_name, "unit": self.input_unit},
            "output": {"name": self.output_name, "unit": self.output_unit},
            "metadata": self.metadata,
            "selfsense_version": __version__,
        }

    def to_json(self, path: str | None = None, *, indent: int = 2) -> str:
        """Serialise to JSON (and write it to ``path`` if given); returns the text.

        Parameters
        ----------
        path : str, optional
            File to write (UTF-8, with a final newline).
        indent : int, default 2
            JSON indentation.

        Returns
        -------
        str
            The JSON text.

        Notes
        -----
        Floats are written with ``repr`` precision, so :meth:`from_json` gives back a map
        that evaluates bit-for-bit the same; a NaN in the metadata (e.g. a metric of a
        constant truth) is written as ``null`` (strict JSON).
        """
        text = json.dumps(
            _finite_or_none(self.to_dict()), indent=indent, allow_nan=False, default=_json_default
        )
        if path is not None:
            with open(path, "w", encoding="utf-8") as fh:
                fh.write(text + "\n")
        return text

    @classmethod
    def from_dict(cls, d: dict) -> Calibration:
        """Inverse of :meth:`to_dict`."""
        if d.get("format") != _JSON_FORMAT:
            raise SelfsenseError(
                f"not a selfsense calibration (format {d.get('format')!r}, expected {_JSON_FORMAT!r})"
            )
        return cls(
            d["form"],
            d["params"],
            input_name=d["input"]["name"],
            input_unit=d["input"]["unit"],
            output_name=d["output"]["name"],
            output_unit=d["output"]["unit"],
            metadata=d.get("metadata", {}),
        )

    @classmethod
    def from_json(cls, text_or_path: str) -> Calibration:
        """Load from JSON text, or from a file if the argument is not JSON (a path)."""
        s = text_or_path.lstrip()
        if not s.startswith("{"):
            with open(text_or_path, encoding="utf-8") as fh:
                s = fh.read()
        return cls.from_dict(json.loads(s))

    # ---- firmware export

    def to_c_header(self, name: str = "selfsense_calibration", *, ctype: str = "double") -> str:
        """C header with the coefficients and a ``static inline`` evaluation function.

        Parameters
        ----------
        name : str
            A C identifier: the function is ``<ctype> name(<ctype> x)``, the constants are
            ``NAME_*`` and the header guard ``NAME_H``.
        ctype : {"double", "float"}
            Arithmetic type (``float`` for FPU-limited microcontrollers; results then differ
            from Python's by float rounding).

        Returns
        -------
        str
            The header text: C99, only ``<math.h>`` (for ``exp``), same operations in the
            same order as the core, so in ``double`` it reproduces :meth:`__call__`.
        """
        if not _C_IDENT.match(name):
            raise SelfsenseError(f"name = {name!r} is not a C identifier")
        if ctype not in ("double", "float"):
            raise SelfsenseError(f"ctype must be 'double' or 'float', got {ctype!r}")
        t = ctype
        up = name.upper()
        lit = lambda v: _c_lit(v, t)  # noqa: E731
        fexp = "exp" if t == "double" else "expf"
        meta = self.metadata.get("metrics", {})
        rng = self.metadata.get("input_range")
        lines = [
            f"/* {name}: {self.output_name} [{self.output_unit}] from {self.input_name} [{self.input_unit}].",
            f" * Generated by selfsense (form: {self.form}). Fitted on {self.metadata.get('n_points', '?')} points"
            + (
                f", R^2 = {meta['r2']:.5f}, RMSE = {meta['rmse']:.4g} {self.output_unit}"
                if "r2" in meta
                else ""
            )
            + ".",
        ]
        if rng:
            lines.append(
                f" * Fitted input range: [{rng[0]!r}, {rng[1]!r}] {self.input_unit}; outside it the map extrapolates."
            )
        lines += [" */", f"#ifndef {up}_H", f"#define {up}_H", ""]
        if self.form == "exponential":
            lines += ["#include <math.h>", ""]
        p = self.params
        if self.form == "polynomial":
            cs = p["coeffs"]
            lines += [
                f"#define {up}_ORDER {len(cs) - 1}",
                f"static const {t} {up}_CENTRE = {lit(p['centre'])};",
                f"static const {t} {up}_SCALE = {lit(p['scale'])};",
                f"/* coefficients of u^0 .. u^{len(cs) - 1}, u = (x - CENTRE) / SCALE */",
                f"static const {t} {up}_COEFFS[{len(cs)}] = {{{', '.join(lit(c) for c in cs)}}};",
                "",
                f"static inline {t} {name}({t} x)",
                "{",
                f"    const {t} u = (x - {up}_CENTRE) / {up}_SCALE;",
                f"    {t} y = {up}_COEFFS[{up}_ORDER];",
                f"    for (int k = {up}_ORDER - 1; k >= 0; --k) {{",
                f"        y = y * u + {up}_COEFFS[k];",
                "    }",
                "    return y;",
                "}",
            ]
        elif self.form == "exponential":
            lines += [
                "/* y = A + B * exp(C * (x - CENTRE) / SCALE) */",
                *(
                    f"static const {t} {up}_{k.upper()} = {lit(p[k])};"
                    for k in ("a", "b", "c", "centre", "scale")
                ),
                "",
                f"static inline {t} {name}({t} x)",
                "{",
                f"    const {t} u = (x - {up}_CENTRE) / {up}_SCALE;",
                f"    return {up}_A + {up}_B * {fexp}({up}_C * u);",
                "}",
            ]
        else:
            n = len(p["x"])
            arr = lambda key: ", ".join(lit(v) for v in p[key])  # noqa: E731
            lines += [
                f"#define {up}_KNOTS {n}",
                "/* piecewise cubic Hermite through (X[i], Y[i]) with slopes M[i]; linear outside */",
                f"static const {t} {up}_X[{n}] = {{{arr('x')}}};",
                f"static const {t} {up}_Y[{n}] = {{{arr('y')}}};",
                f"static const {t} {up}_M[{n}] = {{{arr('slopes')}}};",
                "",
                f"static inline {t} {name}({t} x)",
                "{",
                f"    const int n = {up}_KNOTS;",
                "    if (x != x) return x; /* NaN */",
                f"    if (x <= {up}_X[0]) return {up}_Y[0] + {up}_M[0] * (x - {up}_X[0]);",
                f"    if (x >= {up}_X[n - 1]) return {up}_Y[n - 1] + {up}_M[n - 1] * (x - {up}_X[n - 1]);",
                "    int lo = 0, hi = n - 1;",
                "    while (hi - lo > 1) {",
                "        const int mid = (lo + hi) / 2;",
                f"        if ({up}_X[mid] <= x) lo = mid; else hi = mid;",
                "    }",
                f"    const {t} h = {up}_X[hi] - {up}_X[lo];",
                f"    const {t} s = (x - {up}_X[lo]) / h;",
                f"    const {t} s2 = s * s;",
                f"    const {t} s3 = s2 * s;",
                f"    const {t} h00 = {lit(2.0)} * s3 - {lit(3.0)} * s2 + {lit(1.0)};",
                f"    const {t} h10 = s3 - {lit(2.0)} * s2 + s;",
                f"    const {t} h01 = {lit(-2.0)} * s3 + {lit(3.0)} * s2;",
                f"    const {t} h11 = s3 - s2;",
                f"    return h00 * {up}_Y[lo] + h10 * h * {up}_M[lo] + h01 * {up}_Y[hi] + h11 * h * {up}_M[hi];",
                "}",
            ]
        lines += ["", f"#endif /* {up}_H */", ""]
        return "\n".join(lines)

    def __repr__(self) -> str:
        m = self.metadata.get("metrics", {})
        extra = f", r2={m['r2']:.4f}" if "r2" in m else ""
        return f"Calibration(form={self.form!r}, {self.output_name} [{self.output_unit}] <- {self.input_name} [{self.input_unit}]{extra})"


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"cannot serialise {type(o).__name__}")


def _finite_or_none(o: Any) -> Any:
    if isinstance(o, dict):
        return {k: _finite_or_none(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_finite_or_none(v) for v in o]
    if isinstance(o, np.ndarray):
        return _finite_or_none(o.tolist())
    if isinstance(o, (float, np.floating)):
        return float(o) if math.isfinite(o) else None
    if isinstance(o, np.integer):
        return int(o)
    return o
