"""Pure-Python twins of the core's calibration maps (``crates/selfsense-core/src/calibrate.rs``).

Same equations, same order of floating-point operations, plain :mod:`math`: the polynomial
and monotone forms agree with the core to the last bit; the exponential form to within the
platform ``exp``'s rounding (the core uses ``libm``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from selfsense.errors import UnknownNameError

MAX_ORDER = 8
MAX_KNOTS = 32


def polynomial(x: float, coeffs: Sequence[float], centre: float = 0.0, scale: float = 1.0) -> float:
    """``sum_k coeffs[k] * u**k`` with ``u = (x - centre) / scale``, by Horner's rule."""
    if math.isnan(x):
        return math.nan  # also for a constant polynomial
    u = (x - centre) / scale
    y = coeffs[-1]
    for c in reversed(coeffs[:-1]):
        y = y * u + c
    return y


def exponential(
    x: float, a: float, b: float, c: float, centre: float = 0.0, scale: float = 1.0
) -> float:
    """``a + b * exp(c * u)`` with ``u = (x - centre) / scale``."""
    u = (x - centre) / scale
    try:
        return a + b * math.exp(c * u)
    except OverflowError:
        return a + b * math.inf


def _sign(v: float) -> float:
    return 1.0 if v > 0 else (-1.0 if v < 0 else 0.0)


def _end_slope(h0: float, h1: float, d0: float, d1: float) -> float:
    m = ((2.0 * h0 + h1) * d0 - h0 * d1) / (h0 + h1)
    if _sign(m) != _sign(d0):
        return 0.0
    if _sign(d0) != _sign(d1) and abs(m) > abs(3.0 * d0):
        return 3.0 * d0
    return m


def pchip_slopes(x: Sequence[float], y: Sequence[float]) -> list[float]:
    """Fritsch-Carlson (PCHIP) knot slopes, as SciPy's ``PchipInterpolator`` computes them."""
    n = len(x)
    h = [x[k + 1] - x[k] for k in range(n - 1)]
    d = [(y[k + 1] - y[k]) / h[k] for k in range(n - 1)]
    if n == 2:
        return [d[0], d[0]]
    m = [0.0] * n
    for k in range(1, n - 1):
        if d[k - 1] * d[k] <= 0.0:
            m[k] = 0.0
        else:
            w1 = 2.0 * h[k] + h[k - 1]
            w2 = h[k] + 2.0 * h[k - 1]
            m[k] = (w1 + w2) / (w1 / d[k - 1] + w2 / d[k])
    m[0] = _end_slope(h[0], h[1], d[0], d[1])
    m[n - 1] = _end_slope(h[n - 2], h[n - 3], d[n - 2], d[n - 3])
    return m


def hermite(x: float, xs: Sequence[float], ys: Sequence[float], ms: Sequence[float]) -> float:
    """Piecewise cubic Hermite at ``x``; linear extrapolation with the end slopes."""
    n = len(xs)
    if math.isnan(x):
        return math.nan
    if x <= xs[0]:
        return ys[0] + ms[0] * (x - xs[0])
    if x >= xs[n - 1]:
        return ys[n - 1] + ms[n - 1] * (x - xs[n - 1])
    lo, hi = 0, n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xs[mid] <= x:
            lo = mid
        else:
            hi = mid
    h = xs[hi] - xs[lo]
    t = (x - xs[lo]) / h
    t2 = t * t
    t3 = t2 * t
    h00 = 2.0 * t3 - 3.0 * t2 + 1.0
    h10 = t3 - 2.0 * t2 + t
    h01 = -2.0 * t3 + 3.0 * t2
    h11 = t3 - t2
    return h00 * ys[lo] + h10 * h * ms[lo] + h01 * ys[hi] + h11 * h * ms[hi]


def monotone(
    x: float, xs: Sequence[float], ys: Sequence[float], slopes: Sequence[float] | None = None
) -> float:
    """Monotone cubic (PCHIP slopes unless ``slopes`` is given) at ``x``."""
    ms = pchip_slopes(xs, ys) if slopes is None else slopes
    return hermite(x, xs, ys, ms)


def evaluate(kind: str, params: dict, x: float) -> float:
    """Evaluate a map given as ``(kind, params)`` (the core ``CalibrationMap.params`` layout).

    As the core's ``CalibrationMap::eval``: a finite ``x`` whose value overflows (the
    forms give +-inf or inf - inf) is NaN.
    """
    if kind == "polynomial":
        y = polynomial(x, params["coeffs"], params.get("centre", 0.0), params.get("scale", 1.0))
    elif kind == "exponential":
        y = exponential(
            x,
            params["a"],
            params["b"],
            params["c"],
            params.get("centre", 0.0),
            params.get("scale", 1.0),
        )
    elif kind == "monotone":
        y = monotone(x, params["x"], params["y"], params.get("slopes"))
    else:
        raise UnknownNameError(f"unknown calibration form {kind!r}", parameter="kind", value=kind)
    return math.nan if math.isfinite(x) and not math.isfinite(y) else y
