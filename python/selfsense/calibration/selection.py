"""Choosing a calibration form: blocked k-fold cross-validated RMSE of several forms
(:func:`select_model`, :class:`ModelSelection`)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from selfsense._core import (
    SelfsenseError,
)
from selfsense.calibration.fitting import (
    _FORM_RE,
    _OUTLIER_Z,
    _check_robust,
    _clean,
    fit,
    fit_exponential,
    fit_monotone,
    fit_polynomial,
)
from selfsense.calibration.model import Calibration

__all__ = ["ModelSelection", "select_model"]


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

    fn: Callable[..., Calibration]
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
    table: list[dict[str, Any]] = []
    for form in forms:
        errs, errs_all, sq, cnt, n_out = [], [], 0.0, 0, 0
        for i0, i1 in zip(edges[:-1], edges[1:], strict=True):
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
