"""Calibration: fit displacement (or strain, or force) as a function of capacitance.

A HASEL's capacitance-to-displacement relation has no closed form (zipping electrodes,
liquid dielectric, instabilities), so the seed paper fits one per actuator design: a
second-order polynomial in MATLAB, and ``d = a + b*exp(c*C)`` in the authors' firmware.
This module fits those forms, a monotone and a direction-aware (hysteresis) one, robustly,
and scores them held-out:

* :func:`fit_polynomial` (any order up to 8, 2 by default), :func:`fit_exponential`,
  :func:`fit_monotone` (knots spanning the data, isotonic least squares, a PCHIP curve),
  :func:`fit_hysteresis` (rising and falling branches through a play operator), and
  :func:`fit` which dispatches on a form name (``"poly2"``, ``"exponential"``, ...).
* Robust losses by iteratively reweighted least squares (``robust="huber"`` by default,
  ``"soft_l1"``, ``"bisquare"`` or ``None``); rows with a NaN or an infinity are dropped and
  counted.
* :func:`select_model`: blocked k-fold cross-validation on the same held-out points for
  every form, all points counted, with a one-standard-error rule.
* :func:`calibrate_recordings`: two recordings to a map with held-out scores, alignment
  details, warnings and a verdict; :func:`evaluate` and :func:`rezero` for another day;
  :func:`check_unit`, :func:`out_of_range` for the estimate side.
* Metrics: :func:`r_squared`, :func:`rmse`, :func:`nrmse`, :func:`percent_error`,
  :func:`phase_lag`, all in :func:`metrics`.
* :class:`Calibration`: evaluates in the Rust core (:class:`selfsense._core.CalibrationMap`),
  round-trips through JSON and exports a C header for firmware.

Modules: :mod:`~selfsense.calibration.scores` (the metrics),
:mod:`~selfsense.calibration.fitting` (the fits), :mod:`~selfsense.calibration.selection`
(model selection), :mod:`~selfsense.calibration.model` (the :class:`Calibration` map and its
export), :mod:`~selfsense.calibration.recordings` (recordings to a map, another day, units);
every public name is re-exported here.

Definitions (``y`` the truth, ``yhat`` the estimate, ``n`` points):

* ``RMSE = sqrt(mean((yhat - y)**2))`` in output units;
* ``NRMSE = RMSE / (max(y) - min(y))`` (normalised by the range of the truth, as the
  paper's Fig. 3g-h);
* ``percent error = 100 * NRMSE`` (the paper's "% error" beside an RMSE in mm is consistent
  with this reading: 0.04 mm at 2.92 % means a range of about 1.4 mm);
* ``R^2 = 1 - sum((y - yhat)**2) / sum((y - mean(y))**2)``.

Inputs are SI where they have a unit (farads, metres); a board's raw DFT output is fine
too, stated as ``input_unit="arbitrary"``: the map carries its unit, a capacitance unit
converts (:meth:`Calibration.for_input_unit`) and an arbitrary one is refused where a
capacitance is expected (:func:`check_unit`).
"""

from selfsense.calibration.fitting import MAX_KNOTS as MAX_KNOTS
from selfsense.calibration.fitting import MAX_ORDER as MAX_ORDER
from selfsense.calibration.fitting import (
    fit,
    fit_exponential,
    fit_hysteresis,
    fit_monotone,
    fit_polynomial,
)
from selfsense.calibration.model import CAPACITANCE_UNITS as CAPACITANCE_UNITS
from selfsense.calibration.model import FORMS as FORMS
from selfsense.calibration.model import Calibration, play
from selfsense.calibration.recordings import (
    CalibrationRun,
    Rezero,
    Verdict,
    apply_to_estimates,
    bulk_mask,
    calibrate_recordings,
    check_unit,
    evaluate,
    noise_ratio,
    out_of_range,
    rezero,
)
from selfsense.calibration.scores import (
    PhaseLag,
    metrics,
    nrmse,
    percent_error,
    phase_lag,
    r_squared,
    rmse,
)
from selfsense.calibration.selection import DEFAULT_FORMS as DEFAULT_FORMS
from selfsense.calibration.selection import ModelSelection, heldout_predictions, select_model

__all__ = [
    "Calibration",
    "CalibrationRun",
    "ModelSelection",
    "PhaseLag",
    "Rezero",
    "Verdict",
    "apply_to_estimates",
    "bulk_mask",
    "calibrate_recordings",
    "check_unit",
    "evaluate",
    "fit",
    "fit_exponential",
    "fit_hysteresis",
    "fit_monotone",
    "fit_polynomial",
    "metrics",
    "noise_ratio",
    "nrmse",
    "out_of_range",
    "heldout_predictions",
    "percent_error",
    "phase_lag",
    "play",
    "r_squared",
    "rezero",
    "rmse",
    "select_model",
]
