"""Fitting the calibration forms: robust (IRLS) polynomial, exponential, monotone (knots
spanning the data, isotonic least squares, PCHIP) and hysteresis (direction-aware) fits,
and :func:`fit`, which dispatches on a form name."""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np
import numpy.typing as npt

from selfsense._core import (
    CALIBRATION_MAX_KNOTS,
    CALIBRATION_MAX_ORDER,
    SelfsenseError,
)
from selfsense.calibration.model import Calibration
from selfsense.calibration.scores import metrics

MAX_ORDER = CALIBRATION_MAX_ORDER
MAX_KNOTS = CALIBRATION_MAX_KNOTS
_ROBUST = (None, "huber", "soft_l1", "bisquare")
_OUTLIER_Z = 3.5  # residuals beyond this many robust sigmas are counted as outliers

__all__ = [
    "MAX_KNOTS",
    "MAX_ORDER",
    "fit",
    "fit_exponential",
    "fit_hysteresis",
    "fit_monotone",
    "fit_polynomial",
]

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
    for it in range(1, max_iter + 1):  # noqa: B007 (the count is returned)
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
    for v, wi in zip(y.tolist(), w.tolist(), strict=True):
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
    """Fit a monotone curve through knots that span the data: isotonic least squares, PCHIP.

    Parameters
    ----------
    x, y : array_like
        Sensed input and truth.
    knots : int, default 12
        Number of knots (2 to 32): the end knots at the smallest and the largest ``x`` (no
        point is extrapolated), the others at quantiles of ``x``.
    robust : {"huber", "soft_l1", "bisquare", None}, default "huber"
        Loss, by iteratively reweighted least squares as for :func:`fit_polynomial`: the
        knot values are the (weighted) least-squares fit of the piecewise-linear curve through
        the knots, projected onto the monotone ones (pool adjacent violators).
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
    if increasing is None:
        increasing = bool(np.corrcoef(xs, ys)[0, 1] >= 0) if np.ptp(ys) > 0 else True
    q = np.unique(np.quantile(xs, np.linspace(0.0, 1.0, knots)))
    # knots closer than 0.5 % of the range to the previous one (clustered inputs, e.g. held
    # levels) merge; the end knots stay at the extremes
    lo_, hi_ = float(q[0]), float(q[-1])
    keep_k = [lo_]
    for v in q[1:-1]:
        if v - keep_k[-1] >= 5e-3 * (hi_ - lo_) and hi_ - v >= 5e-3 * (hi_ - lo_):
            keep_k.append(float(v))
    keep_k.append(hi_)
    kx = np.unique(np.asarray(keep_k))
    if kx.size < 2:
        raise SelfsenseError("x has fewer than 2 distinct quantiles: cannot fit a monotone curve")
    # hat-function basis of the piecewise-linear interpolant through the knots
    j = np.clip(np.searchsorted(kx, xs, side="right") - 1, 0, kx.size - 2)
    fr = (xs - kx[j]) / (kx[j + 1] - kx[j])
    rows = np.arange(xs.size)
    basis = np.zeros((xs.size, kx.size))
    basis[rows, j] = 1.0 - fr
    basis[rows, j + 1] = fr
    # a small second-difference penalty keeps knots with little data on the line through
    # their neighbours
    nd = max(kx.size - 2, 0)
    pen = np.zeros((nd, kx.size))
    hk = np.diff(kx) / (kx[-1] - kx[0])
    for i in range(nd):  # change of slope at knot i + 1 (unequal spacing)
        pen[i, i : i + 3] = [1.0 / hk[i], -(1.0 / hk[i] + 1.0 / hk[i + 1]), 1.0 / hk[i + 1]]
    pen *= float(np.mean(hk)) if hk.size else 1.0
    sgn = 1.0 if increasing else -1.0

    ptp = pen.T @ pen

    def solve(w):
        # normal equations (kx.size unknowns): the basis has two non-zeros per row
        bw = basis * w[:, None]
        # the penalty stays below the data of the least-weighted knot (a down-weighted
        # cluster keeps its own value)
        lam = 1e-6 * max(float(np.min(bw.sum(axis=0))), 1e-12 * float(np.sum(w)))
        ky = np.linalg.solve(bw.T @ basis + lam * ptp + 1e-12 * np.eye(kx.size), bw.T @ ys)
        kw = np.maximum(basis.T @ w, 1e-12)
        ky = sgn * _pava(sgn * ky, kw)
        return ky, basis @ ky

    ky, _, w, it = _irls(solve, ys, robust)
    cal = Calibration(
        "monotone",
        {"x": kx.tolist(), "y": ky.tolist()},
        metadata={"input_range": [float(xs.min()), float(xs.max())]},
        **names,
    )
    yhat = cal(xs)
    cal.metadata = _fit_meta(xs, ys, yhat, w, dropped, robust, it)
    cal.metadata["increasing"] = increasing
    return cal


def fit_hysteresis(
    x: npt.ArrayLike,
    y: npt.ArrayLike,
    *,
    order: int = 4,
    gap_order: int = 2,
    radius: float | None = None,
    robust: str | None = "huber",
    **names: str,
) -> Calibration:
    """Fit a direction-aware (hysteresis) map: a rising and a falling branch.

    ``y = P(u) + s * D(u)``: ``P`` (order ``order``) is the mid-line, ``D`` (order
    ``gap_order``) half the gap between the branches, and ``s = (x - z) / radius`` with
    ``z`` the play operator's state (:func:`~selfsense.calibration.model.play`): +1 while
    the input rises, -1 while it falls, in between on a reversal. Causal: the state needs
    only past inputs, so it runs on a stream.

    Parameters
    ----------
    x, y : array_like
        Sensed input and truth, in time order (the direction comes from the order).
    order, gap_order : int, default 4, 2
        Orders of ``P`` and ``D``.
    radius : float, optional
        The play, input units; default the best of a grid (0.5 % to 30 % of the input's
        range) by the weighted residual.
    robust : {"huber", "soft_l1", "bisquare", None}, default "huber"
        Loss (see :func:`fit_polynomial`).
    **names : str
        Metadata names and units.

    Returns
    -------
    Calibration
        Form ``"hysteresis"``; :meth:`Calibration.predict` evaluates it on a series.
    """
    from selfsense.calibration.model import play

    robust = _check_robust(robust)
    for nm, o in (("order", order), ("gap_order", gap_order)):
        if not (isinstance(o, (int, np.integer)) and 0 <= o <= MAX_ORDER):
            raise SelfsenseError(f"{nm} = {o!r} must be an integer in 0..{MAX_ORDER}")
    xs, ys, dropped = _clean(x, y)
    if xs.size < 4 * (order + gap_order + 2):
        raise SelfsenseError(
            f"need at least {4 * (order + gap_order + 2)} finite rows, got {xs.size}"
        )
    centre, scale = _scaling(xs)
    u = (xs - centre) / scale
    vp = np.vander(u, order + 1, increasing=True)
    vd = np.vander(u, gap_order + 1, increasing=True)

    def design(r):
        s = (xs - play(xs, r)) / r
        return np.hstack([vp, vd * s[:, None]])

    def lsq(a, w):
        sw = np.sqrt(w)
        p, *_ = np.linalg.lstsq(a * sw[:, None], ys * sw, rcond=None)
        return p, a @ p

    span = 2.0 * scale
    if radius is None:
        best = (math.inf, 0.0)
        for f in (0.005, 0.01, 0.02, 0.04, 0.07, 0.1, 0.15, 0.2, 0.3):
            a = design(f * span)
            _, yh = lsq(a, np.ones_like(ys))
            sse = float(np.sum((ys - yh) ** 2))
            if sse < best[0]:
                best = (sse, f * span)
        radius = best[1]
    elif not (radius > 0 and math.isfinite(radius)):
        raise SelfsenseError(f"radius = {radius} must be finite and > 0 (input units)")
    a = design(float(radius))
    p, yhat, w, it = _irls(lambda w_: lsq(a, w_), ys, robust)
    meta = _fit_meta(xs, ys, yhat, w, dropped, robust, it)
    meta["radius_fraction_of_range"] = float(radius) / span
    params = {
        "coeffs": [float(v) for v in p[: order + 1]],
        "centre": centre,
        "scale": scale,
        "dcoeffs": [float(v) for v in p[order + 1 :]],
        "radius": float(radius),
    }
    return Calibration("hysteresis", params, metadata=meta, **names)


_FORM_RE = re.compile(r"^(poly|polynomial)(\d+)?$")


def fit(x: npt.ArrayLike, y: npt.ArrayLike, form: str = "poly2", **kwargs: Any) -> Calibration:
    """Fit a calibration of the named form.

    Parameters
    ----------
    x, y : array_like
        Sensed input and truth.
    form : str, default "poly2"
        ``"polyN"`` (order N, 0-8; ``"polynomial"`` is order 2), ``"exponential"`` (or
        ``"exp"``), ``"monotone"``, ``"hysteresis"`` (direction-aware).
    **kwargs
        Passed to :func:`fit_polynomial`, :func:`fit_exponential`, :func:`fit_monotone` or
        :func:`fit_hysteresis`.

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
    if form == "hysteresis":
        return fit_hysteresis(x, y, **kwargs)
    raise SelfsenseError(
        f"unknown form {form!r}: use 'polyN' (N = 0..8), 'exponential', 'monotone' or 'hysteresis'"
    )
