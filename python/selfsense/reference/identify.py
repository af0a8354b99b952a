"""Pure-Python reference of the multi-tone identification (``selfsense.identify``).

The same algorithm as ``crates/selfsense-core/src/identify.rs``, written with lists and
:mod:`cmath` so it can be read against ``docs/identification.md``:

1. weights ``w_k = 2/sigma_k^2`` (given noise) or ``1/|Zt_k|^2``;
2. start from the lowest-cost of: the equation-error linearisation
   ``Zt (G' + j w C') - j w beta = 1`` (``G' = G/a``, ``C' = Ca/a``, ``beta = Rs Ca/a``,
   ``a = 1 + Rs G``; weights ``w_k |Zt_k|^2``), the lossless fit and the shunt fit;
3. projected Levenberg-Marquardt on ``S = sum w_k |Zt_k - Rs - 1/(G + j w_k Ca)|^2``
   with the bounds ``Rs >= 0``, ``G >= 0``;
4. covariance ``(J^T W J)^-1`` (times ``S/(2K-3)`` without given noise).

Returns plain tuples ``(rs, ca, g, cov, chi2, iterations, held, status)``; statuses use the
codes of :class:`selfsense.identify.FitStatus`. :func:`param_statuses` then says whether
the window determines ``Rs`` and ``G`` (:class:`selfsense.identify.ParamStatus` codes).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

__all__ = ["fit_window", "param_statuses"]

OK, NOT_FINITE, BAD_SIGMA, SINGULAR, NOT_CAPACITIVE, NO_CONVERGENCE = range(6)
HELD_RS, HELD_G = 1, 2


def _model(p: list[float], w: float) -> complex:
    return p[0] + 1 / complex(p[2], w * p[1])


def _solve_spd(a: list[list[float]], b: list[float]) -> list[float] | None:
    """Equilibrated Cholesky solve; None unless positive definite (pivot > 1e-13)."""
    n = len(b)
    d = []
    for i in range(n):
        if not (a[i][i] > 0 and math.isfinite(a[i][i])):
            return None
        d.append(math.sqrt(a[i][i]))
    low = [[0.0] * n for _ in range(n)]
    for i in range(n):
        for j in range(i + 1):
            s = a[i][j] / (d[i] * d[j]) - sum(low[i][k] * low[j][k] for k in range(j))
            if i == j:
                if not s > 1e-13:
                    return None
                low[i][i] = math.sqrt(s)
            else:
                low[i][j] = s / low[j][j]
    y = [0.0] * n
    for i in range(n):
        y[i] = (b[i] / d[i] - sum(low[i][k] * y[k] for k in range(i))) / low[i][i]
    x = [0.0] * n
    for i in reversed(range(n)):
        x[i] = (y[i] - sum(low[k][i] * x[k] for k in range(i + 1, n))) / low[i][i]
    return [x[i] / d[i] for i in range(n)]


def fit_window(
    omega: Sequence[float],
    zt: Sequence[complex],
    sigma: Sequence[float] | None = None,
    nonnegative: bool = True,
    max_iter: int = 50,
    tol: float = 1e-10,
):
    """Fit one window. ``omega`` rad/s, ``zt`` ohm, ``sigma`` ohm (optional)."""
    nan = math.nan
    fail = lambda st, it=0: (nan, nan, nan, [[nan] * 3 for _ in range(3)], nan, it, 0, st)  # noqa: E731
    k = len(omega)
    for i, z in enumerate(zt):
        if not (math.isfinite(z.real) and math.isfinite(z.imag)):
            return fail(NOT_FINITE)
        if sigma is not None:
            if not math.isfinite(sigma[i]):
                return fail(NOT_FINITE)
            if not sigma[i] > 0:
                return fail(BAD_SIGMA)
    zz = sum(abs(z) ** 2 for z in zt)
    if zz == 0:
        return fail(SINGULAR)
    w = (
        [2 / s**2 for s in sigma]
        if sigma is not None
        else [1 / max(abs(z) ** 2, 2.2250738585072014e-308) for z in zt]
    )
    zscale = math.sqrt(zz / k)
    wmax = max(omega)

    def cost(p):
        return sum(wi * abs(z - _model(p, om)) ** 2 for wi, z, om in zip(w, zt, omega, strict=True))

    def normal(p):
        n = [[0.0] * 3 for _ in range(3)]
        g = [0.0] * 3
        for wi, z, om in zip(w, zt, omega, strict=True):
            zd = 1 / complex(p[2], om * p[1])
            r = z - p[0] - zd
            j = [1 + 0j, -1j * om * zd * zd, -zd * zd]
            for a in range(3):
                for b in range(3):
                    n[a][b] += wi * (j[a].real * j[b].real + j[a].imag * j[b].imag)
                g[a] += wi * (j[a].real * r.real + j[a].imag * r.imag)
        return n, g

    # 2. start: the lowest-cost of the equation-error, lossless (G = 0) and shunt (Rs = 0) fits
    def clamp(q):
        return [max(q[0], 0.0), q[1], max(q[2], 0.0)] if nonnegative else list(q)

    starts = []
    n3 = [[0.0] * 3 for _ in range(3)]
    b3 = [0.0] * 3
    for wi, z, om in zip(w, zt, omega, strict=True):
        wz = wi * abs(z) ** 2
        for row, rhs in (([z.real, -om * z.imag, 0.0], 1.0), ([z.imag, om * z.real, -om], 0.0)):
            for a in range(3):
                for c in range(3):
                    n3[a][c] += wz * row[a] * row[c]
                b3[a] += wz * row[a] * rhs
    x = _solve_spd(n3, b3)
    if x is not None and x[1] != 0:
        rs = x[2] / x[1]
        den = 1 - rs * x[0]
        if den != 0:
            starts.append([rs, x[1] / den, x[0] / den])
    sxy = sum(wi * (-1 / om) * z.imag for wi, z, om in zip(w, zt, omega, strict=True))
    sxx = sum(wi / om**2 for wi, om in zip(w, omega, strict=True))
    starts.append([sum(wi * z.real for wi, z in zip(w, zt, strict=True)) / sum(w), sxx / sxy, 0.0])
    wy = [wi * abs(z) ** 4 for wi, z in zip(w, zt, strict=True)]
    starts.append(
        [
            0.0,
            sum(v * om * (1 / z).imag for v, z, om in zip(wy, zt, omega, strict=True))
            / sum(v * om * om for v, om in zip(wy, omega, strict=True)),
            sum(v * (1 / z).real for v, z in zip(wy, zt, strict=True)) / sum(wy),
        ]
    )
    p, best = None, math.inf
    for q in starts:
        if not (q[1] > 0 and all(math.isfinite(v) for v in q)):
            continue
        q = clamp(q)
        c = cost(q)
        if math.isfinite(c) and c < best:
            p, best = q, c
    if p is None:
        return fail(NOT_CAPACITIVE)

    # 3. projected Levenberg-Marquardt
    def step(n, g, lam):
        a = [[n[i][j] + (lam * n[i][i] if i == j else 0.0) for j in range(3)] for i in range(3)]
        fixed = [False] * 3
        for _ in range(3):
            m = [row[:] for row in a]
            r = g[:]
            for i in range(3):
                if fixed[i]:
                    for j in range(3):
                        r[j] -= a[j][i] * (-p[i])
            for i in range(3):
                if fixed[i]:
                    for j in range(3):
                        m[i][j] = m[j][i] = 0.0
                    m[i][i] = 1.0
                    r[i] = -p[i]
            d = _solve_spd(m, r)
            if d is None:
                return None
            if not nonnegative:
                return d
            again = False
            for i in (0, 2):
                if not fixed[i] and p[i] + d[i] < 0:
                    fixed[i] = again = True
            if not again:
                return d
        return None

    c0 = cost(p)
    dof = 2 * k - 3
    wzz = sum(wi * abs(z) ** 2 for wi, z in zip(w, zt, strict=True))
    lam = 1e-3
    converged = False
    it = 0
    while it < max_iter:
        it += 1
        n, g = normal(p)
        accepted = False
        for _ in range(30):
            d = step(n, g, lam)
            if d is None:
                lam *= 10
                continue
            q = [p[i] + d[i] for i in range(3)]
            if nonnegative:
                q[0], q[2] = max(q[0], 0.0), max(q[2], 0.0)
            if not q[1] > 0:
                lam *= 10
                continue
            c = cost(q)
            if c <= c0:
                small = (
                    abs(q[0] - p[0]) <= tol * (abs(p[0]) + zscale)
                    and abs(q[1] - p[1]) <= tol * p[1]
                    and abs(q[2] - p[2]) <= tol * (abs(p[2]) + wmax * p[1])
                )
                dnd = sum(
                    (q[a] - p[a]) * n[a][b] * (q[b] - p[b]) for a in range(3) for b in range(3)
                )
                small = small or (lam < 1.0 and dnd <= 1e-12 * c / dof + 1e-26 * wzz)
                p, c0 = q, c
                lam = max(lam * 0.1, 1e-15)
                accepted = True
                converged = small
                break
            lam *= 10
            if lam > 1e16:
                break
        if not accepted:
            converged = True
        if converged:
            break
    if not (p[1] > 0 and math.isfinite(p[1])):
        return fail(NOT_CAPACITIVE)
    # 4. covariance
    n, _ = normal(p)
    cols = [_solve_spd(n, [1.0 if r == c else 0.0 for r in range(3)]) for c in range(3)]
    if any(col is None for col in cols):
        return fail(SINGULAR, it)
    scale = 1.0 if sigma is not None else c0 / (2 * k - 3)
    solved = [col for col in cols if col is not None]  # every column (checked above)
    cov = [[solved[c][r] * scale for c in range(3)] for r in range(3)]
    held = 0
    if nonnegative:
        held = (HELD_RS if p[0] == 0 else 0) | (HELD_G if p[2] == 0 else 0)
    if not converged:
        return fail(NO_CONVERGENCE, it)
    return p[0], p[1], p[2], cov, c0, it, held, OK


P_OK, P_UNDETERMINED, P_NEGATIVE, P_NOT_FITTED = range(4)


def param_statuses(
    fit, omega: Sequence[float], zt: Sequence[complex], resolution: float = 0.01
) -> tuple[int, int]:
    """``(rs_status, g_status)`` of a :func:`fit_window` result.

    A parameter is determined (``P_OK``) when its standard deviation is within
    ``resolution`` of its scale (the smallest ``|Zt_k|`` for ``Rs``, the smallest
    ``w_k Ca`` for ``G``) or at most a third of the estimate; a negative estimate is
    ``P_NEGATIVE``; otherwise ``P_UNDETERMINED``. A window without a fit is
    ``P_NOT_FITTED`` for both.
    """
    rs, ca, g, cov, *_, status = fit
    if status != OK:
        return P_NOT_FITTED, P_NOT_FITTED

    def one(v: float, var: float, scale: float) -> int:
        sd = math.sqrt(var)
        if v < 0:
            return P_NEGATIVE
        return P_OK if sd <= resolution * scale or 3 * sd <= v else P_UNDETERMINED

    zmin = min(abs(z) for z in zt)
    return one(rs, cov[0][0], zmin), one(g, cov[2][2], min(omega) * ca)
