"""From two recordings to a calibration you can trust, and back: :func:`calibrate_recordings`
(align, pair, trim instrument excursions, score every form held-out, a verdict on the
recording), :func:`evaluate` (a saved map on another recording), :func:`rezero` (one offset,
optionally a gain, refitted on another day), and the unit checks the estimate side uses
(:func:`check_unit`, :func:`out_of_range`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from selfsense.calibration.model import CAPACITANCE_UNITS, Calibration
from selfsense.calibration.scores import metrics
from selfsense.calibration.selection import DEFAULT_FORMS, ModelSelection, select_model
from selfsense.errors import ParameterError

__all__ = [
    "CalibrationRun",
    "apply_to_estimates",
    "Rezero",
    "Verdict",
    "bulk_mask",
    "calibrate_recordings",
    "check_unit",
    "evaluate",
    "noise_ratio",
    "out_of_range",
    "rezero",
]


# ---------------------------------------------------------------------------------------
# units (the estimate side)


def check_unit(calibration: Calibration, ca_unit: str = "F") -> Calibration:
    """The calibration to apply to a capacitance in ``ca_unit``: itself, converted, or refused.

    Parameters
    ----------
    calibration : Calibration
        The map.
    ca_unit : str, default "F"
        The unit of the capacitance it will be given (the pipeline's ``ca`` is in F).

    Returns
    -------
    Calibration
        ``calibration`` if the units match, else a copy converted to ``ca_unit``.

    Raises
    ------
    ParameterError
        When the map's input unit is arbitrary (a board's DFT output) or ``ca_unit`` is not
        a capacitance unit: no conversion exists; the message names both units.
    """
    if calibration.input_unit == ca_unit:
        return calibration
    if calibration.is_arbitrary_unit or ca_unit not in CAPACITANCE_UNITS:
        raise ParameterError(
            f"calibration: its input unit is {calibration.input_unit!r} and the capacitance is in "
            f"{ca_unit!r}: no conversion exists between an arbitrary unit (a board's DFT output) "
            "and a capacitance; refit the map on the input it will be given (F or pF), or state "
            "the input's unit",
            parameter="calibration",
            value=calibration.input_unit,
        )
    return calibration.for_input_unit(ca_unit)


def out_of_range(calibration: Calibration, ca: npt.ArrayLike) -> np.ndarray:
    """``True`` where ``ca`` (in the map's input unit) lies outside its fitted input range.

    Parameters
    ----------
    calibration : Calibration
        The map (``metadata["input_range"]``; a map without one has no point outside).
    ca : array_like
        Inputs; NaN counts as outside.

    Returns
    -------
    ndarray of bool
    """
    x = np.asarray(ca, dtype=float)
    return ~calibration.in_range(x)


# ---------------------------------------------------------------------------------------
# the recording's verdict


def noise_ratio(v: npt.ArrayLike) -> tuple[float, float, float]:
    """Range of a stream against its sample-to-sample noise.

    Parameters
    ----------
    v : array_like
        The samples, in time order (non-finite ignored).

    Returns
    -------
    span, noise, ratio : float
        ``span`` the 1-99 % range, ``noise`` the robust standard deviation of the
        first differences over sqrt(2) (white noise's sigma; slow motion hardly moves it),
        ``ratio = span / noise`` (``inf`` for a noiseless stream).
    """
    x = np.asarray(v, dtype=float)
    x = x[np.isfinite(x)]
    if x.size < 3:
        return math.nan, math.nan, math.nan
    lo, hi = np.percentile(x, [1.0, 99.0])
    d = np.diff(x)
    noise = 1.4826 * float(np.median(np.abs(d - np.median(d)))) / math.sqrt(2.0)
    span = float(hi - lo)
    return span, noise, (span / noise if noise > 0 else math.inf)


@dataclass
class Verdict:
    """Whether a recording can calibrate, and why not.

    Attributes
    ----------
    ok : bool
        ``True`` when every check passed.
    reasons : list of str
        One per failed check (motion or capacitance range against noise, held-out R²).
    motion_ratio, input_ratio : float
        1-99 % range over noise of the truth and of the sensed input.
    r2_heldout : float
        Of the chosen form.
    """

    ok: bool
    reasons: list[str]
    motion_ratio: float
    input_ratio: float
    r2_heldout: float


def bulk_mask(v: npt.ArrayLike, *, q: float = 0.5, widen: float = 1.0) -> np.ndarray:
    """``True`` for samples within the bulk of a stream (an instrument excursion lies far beyond).

    Parameters
    ----------
    v : array_like
        The samples.
    q : float, default 0.5
        The bulk is the ``q`` to ``100 - q`` percentile range...
    widen : float, default 1
        ...widened by this many times its width on each side.

    Returns
    -------
    ndarray of bool
    """
    x = np.asarray(v, dtype=float)
    lo, hi = np.percentile(x[np.isfinite(x)], [q, 100.0 - q])
    w = hi - lo
    return (x >= lo - widen * w) & (x <= hi + widen * w)


@dataclass
class CalibrationRun:
    """Result of :func:`calibrate_recordings`.

    Attributes
    ----------
    calibration : Calibration
        The map (its metadata holds ``scores`` and ``alignment``).
    alignment : Alignment
        The alignment used.
    selection : ModelSelection
        The held-out comparison of the forms.
    t, x, y : ndarray
        The paired points used (reference times, input, truth), time order.
    heldout : ndarray
        The chosen form's held-out prediction of each point.
    scores : dict
        ``r2``, ``nrmse``, ``rmse`` (in-sample), ``r2_heldout``, ``nrmse_heldout``,
        ``rmse_heldout``, ``form``, ``why``, ``lag_s``, ``sign``, ``alignment_method``,
        ``alignment_confidence``, ``points``, ``trimmed``, ``warnings``, ``verdict``, ...
    verdict : Verdict
        Whether the recording can calibrate.
    warnings : list of str
        Everything the user should know.
    """

    calibration: Calibration
    alignment: Any
    selection: ModelSelection
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heldout: np.ndarray
    scores: dict
    verdict: Verdict
    warnings: list[str] = field(default_factory=list)


def calibrate_recordings(
    capacitance: Any,
    displacement: Any,
    *,
    form: str = "auto",
    forms: Sequence[str] = DEFAULT_FORMS,
    max_lag: float | None = None,
    window: tuple[float, float] | None = None,
    refine: bool = True,
    force: bool = False,
    trim: bool = True,
    min_r2: float = 0.9,
    min_ratio: float = 10.0,
    folds: int = 5,
    robust: str | None = "huber",
    input_name: str = "capacitance",
    input_unit: str = "arbitrary",
    output_name: str = "displacement",
    output_unit: str = "m",
) -> CalibrationRun:
    """Align two recordings, score every form held-out, fit, and judge the recording.

    Parameters
    ----------
    capacitance, displacement : Recording or (t, x)
        The sensed input (board clock) and the truth (its own clock, SI).
    form : str, default "auto"
        ``"auto"``: the form chosen by :func:`select_model` among ``forms``; else that form
        (still scored held-out).
    forms : sequence of str
        The forms compared.
    max_lag, window : optional
        The lag search (see :func:`selfsense.align.align`).
    refine : bool, default True
        Refine the lag by :func:`selfsense.align.refine_lag` (order 4).
    force : bool, default False
        Accept an ambiguous alignment (flagged, with a warning) instead of raising.
    trim : bool, default True
        Leave out paired points beyond the bulk of either stream (:func:`bulk_mask`:
        instrument excursions, start-up transients), counted in ``scores["trimmed"]``.
    min_r2 : float, default 0.9
        Held-out R² below which the verdict fails.
    min_ratio : float, default 10
        Range over noise (:func:`noise_ratio`) below which the verdict fails (motionless).
    folds : int, default 5
        Cross-validation blocks.
    robust : str or None, default "huber"
        Loss of every fit.
    input_name, input_unit, output_name, output_unit : str
        Carried by the calibration (``input_unit``: ``"F"``, ``"pF"`` or ``"arbitrary"``).

    Returns
    -------
    CalibrationRun

    Raises
    ------
    AlignmentError
        When the alignment is ambiguous and ``force`` is not set.
    """
    from selfsense.align import align, pair, refine_lag

    warnings: list[str] = []
    al = align(
        capacitance,
        displacement,
        max_lag=max_lag,
        window=window,
        on_ambiguous="flag" if force else "raise",
    )
    warnings += list(al.warnings)
    if refine and not al.ambiguous:
        # a 4th-order fit scores the lag (the curvature of the real relations needs more than
        # the paper's 2nd order; the lag is one number fitted on all points)
        al = refine_lag(capacitance, displacement, al, order=4)
    pr = pair(capacitance, displacement, al, apply_sign=True)
    keep = np.ones(pr.x.size, bool)
    if trim and pr.x.size > 20:
        keep = bulk_mask(pr.x) & bulk_mask(pr.y)
    n_trim = int((~keep).sum())
    if n_trim:
        warnings.append(
            f"{n_trim} paired points far outside the bulk of the input or the truth left out "
            "(instrument excursions or start-up transients)"
        )
    t, x, y = pr.t[keep], pr.x[keep], pr.y[keep]
    names: dict[str, Any] = {
        "input_name": input_name,
        "input_unit": input_unit,
        "output_name": output_name,
        "output_unit": output_unit,
    }
    sel = select_model(
        x, y, list(forms) if form == "auto" else [form], folds=folds, robust=robust, **names
    )
    cal = sel.best
    est = cal.predict(x)
    m = metrics(y, est)
    row = sel.row()
    # the verdict
    a = capacitance if hasattr(capacitance, "x") else None
    b = displacement if hasattr(displacement, "x") else None
    cx = a.x if a is not None else np.asarray(capacitance[1], float)
    dy = b.x if b is not None else np.asarray(displacement[1], float)
    _, _, r_in = noise_ratio(cx)
    _, _, r_mo = noise_ratio(dy)
    reasons = []
    if not r_mo >= min_ratio:
        reasons.append(
            f"too little motion: the displacement's range is {r_mo:.3g} times its noise (< {min_ratio:g})"
        )
    if not r_in >= min_ratio:
        reasons.append(
            f"too little capacitance change: the input's range is {r_in:.3g} times its noise (< {min_ratio:g})"
        )
    if not row["r2_heldout"] >= min_r2:
        reasons.append(
            f"held-out R² {row['r2_heldout']:.3f} < {min_r2:g} for the chosen form {sel.best_form} "
            "(the map does not predict points it was not fitted on)"
        )
    if al.ambiguous:
        reasons.append(f"ambiguous alignment: {al.reason}")
    verdict = Verdict(
        ok=not reasons,
        reasons=reasons,
        motion_ratio=r_mo,
        input_ratio=r_in,
        r2_heldout=row["r2_heldout"],
    )
    if force and reasons:
        warnings += [f"forced: {r}" for r in reasons]
    scores = {
        "form": cal.form if form == "auto" else form,
        "form_name": sel.best_form,
        "why": sel.why,
        "r2": m["r2"],
        "nrmse": m["nrmse"],
        "rmse": m["rmse"],
        "r2_heldout": row["r2_heldout"],
        "nrmse_heldout": row["nrmse_heldout"],
        "rmse_heldout": cal.metadata["heldout"]["rmse"],
        "folds": folds,
        "lag_s": al.lag,
        "sign": al.sign,
        "correlation_lag_s": al.correlation_lag,
        "onset_lag_s": al.onset_lag,
        "onset_agreement_s": al.onset_agreement,
        "alignment_method": al.method,
        "alignment_confidence": al.confidence,
        "correlation": al.correlation,
        "peak_ratio": al.peak_ratio,
        "points": int(x.size),
        "dropped_unpaired": int(pr.n_dropped),
        "trimmed": n_trim,
        "input_unit": input_unit,
        "input_range": cal.metadata["input_range"],
        "motion_ratio": r_mo,
        "input_ratio": r_in,
        "verdict": "ok" if verdict.ok else ("forced" if force else "refused"),
        "reasons": reasons,
        "warnings": warnings,
        "forms": sel.table,
    }
    cal.metadata["scores"] = {k: v for k, v in scores.items() if k != "forms"}
    cal.metadata["alignment"] = al.to_dict()
    cal.metadata["forced"] = bool(force and reasons)
    return CalibrationRun(
        calibration=cal,
        alignment=al,
        selection=sel,
        t=t,
        x=x,
        y=y,
        heldout=sel.heldout,
        scores=scores,
        verdict=verdict,
        warnings=warnings,
    )


# ---------------------------------------------------------------------------------------
# another day


def evaluate(calibration: Calibration, x: npt.ArrayLike, y: npt.ArrayLike) -> dict:
    """Score a saved map on a recording it was not fitted on (held-out by construction).

    Parameters
    ----------
    calibration : Calibration
        The map.
    x, y : array_like
        Input (in the map's input unit) and truth, paired, in time order.

    Returns
    -------
    dict
        :func:`~selfsense.calibration.metrics` of ``calibration.predict(x)`` against ``y``,
        plus ``out_of_range`` (inputs outside the fitted range) and ``offset`` (the mean
        error, output units: what a re-zero would remove).
    """
    xs = np.asarray(x, float)
    ys = np.asarray(y, float)
    est = calibration.predict(xs)
    m = metrics(ys, est)
    m["out_of_range"] = int(out_of_range(calibration, xs).sum())
    m["offset"] = float(np.nanmean(ys - est))
    return m


@dataclass
class Rezero:
    """Result of :func:`rezero`.

    Attributes
    ----------
    calibration : Calibration
        The map followed by ``offset + gain * y``.
    offset, gain : float
        Fitted on the whole new recording.
    before, after : dict
        :func:`evaluate` of the map as it was and as re-zeroed (in-sample for the one or
        two numbers refitted).
    after_heldout : dict
        The re-zero fitted on all but each of ``folds`` blocks and scored on it: ``r2``,
        ``nrmse``, ``rmse``.
    """

    calibration: Calibration
    offset: float
    gain: float
    before: dict
    after: dict
    after_heldout: dict


def rezero(
    calibration: Calibration,
    x: npt.ArrayLike,
    y: npt.ArrayLike,
    *,
    gain: bool = False,
    folds: int = 5,
) -> Rezero:
    """Refit one offset (and optionally a gain) of a saved map on another day's recording.

    Parameters
    ----------
    calibration : Calibration
        The map.
    x, y : array_like
        Input (map's unit) and truth, paired, in time order.
    gain : bool, default False
        Refit ``y = offset + gain * map(x)`` instead of ``y = offset + map(x)``.
    folds : int, default 5
        Blocks of the held-out score of the re-zero.

    Returns
    -------
    Rezero
    """
    xs = np.asarray(x, float)
    ys = np.asarray(y, float)
    ok = np.isfinite(xs) & np.isfinite(ys)
    xs, ys = xs[ok], ys[ok]
    if xs.size < 2 * folds:
        raise ParameterError(
            f"y: need at least {2 * folds} paired points to re-zero, got {xs.size}", parameter="y"
        )
    est = calibration.predict(xs)

    def solve(e, t):
        if gain:
            a = np.c_[np.ones_like(e), e]
            (o, g), *_ = np.linalg.lstsq(a, t, rcond=None)
            return float(o), float(g)
        return float(np.mean(t - e)), 1.0

    off, g = solve(est, ys)
    new = calibration.with_output(off, g)
    edges = np.linspace(0, xs.size, folds + 1).round().astype(int)
    pred = np.empty_like(ys)
    for i0, i1 in zip(edges[:-1], edges[1:], strict=True):
        tr = np.ones(xs.size, bool)
        tr[i0:i1] = False
        o_, g_ = solve(est[tr], ys[tr])
        pred[i0:i1] = o_ + g_ * est[i0:i1]
    mh = metrics(ys, pred)
    return Rezero(
        calibration=new,
        offset=off,
        gain=g,
        before=evaluate(calibration, xs, ys),
        after=evaluate(new, xs, ys),
        after_heldout={"r2": mh["r2"], "nrmse": mh["nrmse"], "rmse": mh["rmse"]},
    )


def apply_to_estimates(calibration: Calibration, columns: dict, ca_unit: str = "F") -> str | None:
    """What ``selfsense estimate`` does with a calibration after the pipeline ran.

    Checks the unit (:func:`check_unit`), flags every window whose Ca lies outside the
    fitted range (adds a boolean column ``x_out_of_range``) and, for the hysteresis form
    (which the point-by-point core evaluates as its mid-line), re-evaluates ``x`` on the
    series with :meth:`Calibration.predict`.

    Parameters
    ----------
    calibration : Calibration
        The map given to the pipeline.
    columns : dict
        The estimate's columns (``ca`` in ``ca_unit``, ``x``); changed in place.
    ca_unit : str, default "F"
        The unit of ``columns["ca"]``.

    Returns
    -------
    str or None
        A warning naming the count of windows out of range, or ``None``.
    """
    cal = check_unit(calibration, ca_unit)
    ca = np.asarray(columns["ca"], float)
    flag = out_of_range(cal, ca)
    columns["x_out_of_range"] = flag
    if cal.form == "hysteresis" and "x" in columns:
        columns["x"] = cal.predict(ca)
    n = int(flag.sum())
    if not n:
        return None
    lo, hi = cal.metadata.get("input_range", [math.nan, math.nan])
    return (
        f"{n} of {flag.size} windows have Ca outside the calibration's fitted range "
        f"[{lo:.6g}, {hi:.6g}] {ca_unit}: their displacement is extrapolated"
    )
