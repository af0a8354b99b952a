"""Choosing a calibration form by held-out error: blocked cross-validation on the same
held-out points for every form, every point counted, and a one-standard-error rule
(:func:`select_model`, :class:`ModelSelection`, :func:`heldout_predictions`)."""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from selfsense.calibration.fitting import (
    _FORM_RE,
    _check_robust,
    _clean,
    fit,
    fit_exponential,
    fit_hysteresis,
    fit_monotone,
    fit_polynomial,
)
from selfsense.calibration.model import Calibration, check_input_unit
from selfsense.calibration.scores import metrics
from selfsense.errors import ParameterError, SelfsenseError

__all__ = ["DEFAULT_FORMS", "ModelSelection", "heldout_predictions", "select_model"]

#: The forms :func:`select_model` compares by default.
DEFAULT_FORMS = ("poly1", "poly2", "poly3", "exponential", "monotone", "hysteresis")


@dataclass
class ModelSelection:
    """Result of :func:`select_model`.

    Attributes
    ----------
    table : list of dict
        One row per form: ``form``, ``cv_rmse`` (mean over folds of the held-out RMSE,
        every held-out point counted), ``cv_rmse_se`` (its standard error over the folds),
        ``r2_heldout`` and ``nrmse_heldout`` (of the pooled held-out predictions: every point
        predicted by a fit that did not see it), ``n_params``, ``failed_folds``.
    best_form : str
        The chosen form.
    why : str
        Why it was chosen (lowest held-out error, or the simplest within one standard
        error of it).
    best : Calibration
        ``best_form`` refitted on all the data; its metadata holds the table.
    heldout : ndarray
        The chosen form's held-out predictions, one per point (time order).
    folds : int
        Number of folds.
    """

    table: list[dict]
    best_form: str
    why: str
    best: Calibration
    heldout: np.ndarray
    folds: int

    def row(self, form: str | None = None) -> dict:
        """The table row of ``form`` (default the chosen one)."""
        f = self.best_form if form is None else form
        return next(r for r in self.table if r["form"] == f)

    def __str__(self) -> str:
        lines = [
            f"{'form':<12} {'cv_rmse':>12} {'+-se':>10} {'r2_heldout':>10} {'nrmse_ho':>9} {'params':>6}"
        ]
        for r in self.table:
            mark = " *" if r["form"] == self.best_form else ""
            lines.append(
                f"{r['form']:<12} {r['cv_rmse']:12.5g} {r['cv_rmse_se']:10.3g} {r['r2_heldout']:10.4f} "
                f"{r['nrmse_heldout']:9.4f} {r['n_params']:6d}{mark}"
            )
        lines.append(f"chosen: {self.best_form} ({self.why})")
        return "\n".join(lines)


def _kwargs_for(form: str, kwargs: dict) -> dict:
    """The subset of ``kwargs`` the fit of ``form`` accepts (e.g. ``knots`` only for monotone)."""
    fn: Callable[..., Calibration]
    if _FORM_RE.match(form):
        fn = fit_polynomial
    elif form in ("exponential", "exp"):
        fn = fit_exponential
    elif form == "hysteresis":
        fn = fit_hysteresis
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
    if form == "hysteresis":
        return kwargs.get("order", 4) + kwargs.get("gap_order", 2) + 3
    return int(kwargs.get("knots", 12))


def _folds(n: int, folds: int, gap: int) -> list[tuple[np.ndarray, np.ndarray]]:
    edges = np.linspace(0, n, folds + 1).round().astype(int)
    out = []
    for i0, i1 in zip(edges[:-1], edges[1:], strict=True):
        test = np.zeros(n, bool)
        test[i0:i1] = True
        train = np.ones(n, bool)
        train[max(i0 - gap, 0) : min(i1 + gap, n)] = False
        out.append((train, test))
    return out


def heldout_predictions(
    x: npt.ArrayLike,
    y: npt.ArrayLike,
    form: str,
    *,
    folds: int = 5,
    gap: float = 0.01,
    robust: str | None = "huber",
    **kwargs: Any,
) -> tuple[np.ndarray, list[float]]:
    """Blocked cross-validated predictions of one form: every point predicted once, by a fit
    that did not see its block.

    Parameters
    ----------
    x, y : array_like
        Sensed input and truth, finite, in time order.
    form : str
        As for :func:`fit`.
    folds : int, default 5
        Contiguous blocks, each held out once.
    gap : float, default 0.01
        Fraction of the points on each side of a held-out block left out of its training
        set too (neighbouring samples are correlated: no leak across the boundary).
    robust : str or None, default "huber"
        Loss of every fit.
    **kwargs
        Passed to the fit.

    Returns
    -------
    predictions : ndarray
        One per point (NaN where a fold's fit failed).
    fold_rmse : list of float
        The held-out RMSE of each fold (``inf`` for a failed fold).
    """
    xs = np.asarray(x, float).ravel()
    ys = np.asarray(y, float).ravel()
    check_input_unit(xs, kwargs.get("input_unit", "F"))
    pred = np.full(xs.size, np.nan)
    errs = []
    for train, test in _folds(xs.size, folds, int(round(gap * xs.size))):
        try:
            cal = fit(xs[train], ys[train], form, robust=robust, **_kwargs_for(form, kwargs))
            # the whole input series: a form with a state (hysteresis) sees the past inputs
            # of the held-out block, as it would at run time; the truth never enters
            p = cal.predict(xs)[test]
        except SelfsenseError:
            errs.append(math.inf)
            continue
        pred[test] = p
        errs.append(float(np.sqrt(np.mean((p - ys[test]) ** 2))))
    return pred, errs


def select_model(
    x: npt.ArrayLike,
    y: npt.ArrayLike,
    forms: Sequence[str] = DEFAULT_FORMS,
    *,
    folds: int = 5,
    gap: float = 0.01,
    robust: str | None = "huber",
    score: str = "rmse",
    **kwargs: Any,
) -> ModelSelection:
    """Compare calibration forms by blocked cross-validated error on the same held-out points.

    Parameters
    ----------
    x, y : array_like
        Sensed input and truth, in time order.
    forms : sequence of str
        Form names as for :func:`fit`; default :data:`DEFAULT_FORMS`.
    folds : int, default 5
        Number of contiguous blocks; each is held out once. Contiguous blocks (not a random
        split) because neighbouring samples of a recording are strongly correlated: a random
        split would score interpolation between near-duplicates.
    gap : float, default 0.01
        Fraction of points on each side of a held-out block also kept out of its training.
    robust : str or None, default "huber"
        Loss of every fit (it changes the fits, never which points are scored).
    score : {"rmse"}, default "rmse"
        What ranks the forms: the held-out RMSE over every point, the same points for every
        form (an inlier-only score is refused: it scores each form on its own subset).
    **kwargs
        Passed to the fits that take them (e.g. ``knots`` to the monotone fit, names and
        units to all).

    Returns
    -------
    ModelSelection

    Notes
    -----
    One-standard-error rule: the chosen form is the one with the fewest parameters whose
    ``cv_rmse`` is within one standard error (over the folds) of the lowest ``cv_rmse``:
    a more complex form must beat a simpler one by more than the fold-to-fold scatter.
    """
    _check_robust(robust)
    if score != "rmse":
        raise ParameterError(
            f"score = {score!r}: only 'rmse' (every held-out point, the same points for every "
            "form) is supported",
            parameter="score",
            value=score,
        )
    xs, ys, _ = _clean(x, y)
    check_input_unit(xs, kwargs.get("input_unit", "F"))
    if not (isinstance(folds, (int, np.integer)) and folds >= 2) or xs.size < 4 * folds:
        raise ParameterError(
            f"folds = {folds} needs folds >= 2 and at least {4 * folds} finite rows (got {xs.size})",
            parameter="folds",
            value=folds,
        )
    if not forms:
        raise ParameterError("forms: give at least one form", parameter="forms")
    span = float(np.ptp(ys))
    table: list[dict[str, Any]] = []
    preds: dict[str, np.ndarray] = {}
    for form in forms:
        pred, errs = heldout_predictions(
            xs, ys, form, folds=folds, gap=gap, robust=robust, **kwargs
        )
        failed = int(sum(not math.isfinite(e) for e in errs))
        ok = np.isfinite(pred)
        if failed == 0 and ok.sum() >= 2:
            m = metrics(ys, pred)
            r2, nr = m["r2"], m["nrmse"]
            mean, se = float(np.mean(errs)), float(np.std(errs, ddof=1) / math.sqrt(len(errs)))
        else:
            r2 = nr = mean = se = math.inf
            r2 = -math.inf
        preds[form] = pred
        table.append(
            {
                "form": form,
                "cv_rmse": mean,
                "cv_rmse_se": se,
                "r2_heldout": r2,
                "nrmse_heldout": nr if span > 0 else math.nan,
                "n_params": _n_params(form, kwargs),
                "failed_folds": failed,
            }
        )
    finite = [r for r in table if math.isfinite(r["cv_rmse"])]
    if not finite:
        raise SelfsenseError("every form failed to fit in cross-validation")
    lowest = min(finite, key=lambda r: r["cv_rmse"])
    limit = lowest["cv_rmse"] + lowest["cv_rmse_se"]
    near = [r for r in finite if r["cv_rmse"] <= limit]
    chosen = min(near, key=lambda r: (r["n_params"], r["cv_rmse"]))
    best = chosen["form"]
    if best == lowest["form"]:
        why = f"lowest held-out RMSE ({lowest['cv_rmse']:.4g})"
    else:
        why = (
            f"fewest parameters within one standard error of the lowest held-out RMSE "
            f"({lowest['form']}: {lowest['cv_rmse']:.4g} +- {lowest['cv_rmse_se']:.2g})"
        )
    cal = fit(xs, ys, best, robust=robust, **_kwargs_for(best, kwargs))
    cal.metadata["model_selection"] = {
        "folds": folds,
        "gap": gap,
        "score": "held-out RMSE, every point, same folds for every form; one-standard-error rule",
        "chosen": best,
        "why": why,
        "table": table,
    }
    cal.metadata["heldout"] = {
        "r2": chosen["r2_heldout"],
        "nrmse": chosen["nrmse_heldout"],
        "rmse": float(np.sqrt(np.mean((preds[best] - ys) ** 2))),
    }
    return ModelSelection(
        table=table, best_form=best, why=why, best=cal, heldout=preds[best], folds=folds
    )
