"""The fitted calibration map, :class:`Calibration`: evaluated in the Rust core
(:class:`selfsense._core.CalibrationMap`), round-tripped through JSON, exported as a C
header for firmware."""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from selfsense._core import (
    CalibrationMap,
    SelfsenseError,
)

FORMS = ("polynomial", "exponential", "monotone", "hysteresis")

#: Capacitance units a calibration's input can be in, with their value in farads; any other
#: unit (``"arbitrary"``, ``"a.u."``, counts) is arbitrary: it cannot be converted.
CAPACITANCE_UNITS = {"F": 1.0, "nF": 1e-9, "pF": 1e-12, "fF": 1e-15}
_ARBITRARY = ("arbitrary", "a.u.", "au", "counts", "")

__all__ = ["CAPACITANCE_UNITS", "FORMS", "Calibration", "check_input_unit", "play"]


def check_input_unit(x: npt.ArrayLike, unit: str) -> None:
    """Refuse inputs that cannot be in ``unit``: a capacitance unit with values above 1 F.

    Parameters
    ----------
    x : array_like
        The inputs (or their range).
    unit : str
        Their stated unit.

    Raises
    ------
    ParameterError
        Naming ``input_unit``, the range, and the fix (``input_unit='arbitrary'`` for a
        board's DFT output).
    """
    if unit not in CAPACITANCE_UNITS:
        return
    v = np.asarray(x, dtype=float)
    v = v[np.isfinite(v)]
    if v.size and float(np.max(np.abs(v))) * CAPACITANCE_UNITS[unit] > 1.0:
        from selfsense.errors import ParameterError

        raise ParameterError(
            f"input_unit = {unit!r}, but the input range [{float(v.min()):.6g}, {float(v.max()):.6g}] "
            f"is above 1 F: not a capacitance in {unit} (a board's DFT output?); give "
            "input_unit='arbitrary' (or 'pF')",
            parameter="input_unit",
            value=unit,
        )


def play(x: npt.ArrayLike, radius: float, z0: float | None = None) -> np.ndarray:
    """The play (backlash) operator: ``z[i] = clip(z[i-1], x[i] - radius, x[i] + radius)``.

    Parameters
    ----------
    x : array_like
        The input series, in time order (NaN samples hold the state).
    radius : float
        Half-width of the play, input units (> 0).
    z0 : float, optional
        Initial state; default the first finite input (no history).

    Returns
    -------
    ndarray
        The state; ``(x - z) / radius`` is +1 after a rise longer than the play, -1 after a
        fall, in between on a reversal: the direction the hysteresis form uses.
    """
    xs = np.asarray(x, dtype=float).ravel()
    if not (radius > 0 and math.isfinite(radius)):
        raise SelfsenseError(f"radius = {radius} must be finite and > 0 (input units)")
    z = np.empty_like(xs)
    fin = np.flatnonzero(np.isfinite(xs))
    cur = float(xs[fin[0]]) if z0 is None and fin.size else float(z0 or 0.0)
    for i, v in enumerate(xs.tolist()):
        if v == v:  # not NaN
            if cur < v - radius:
                cur = v - radius
            elif cur > v + radius:
                cur = v + radius
        z[i] = cur
    return z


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
    form : {"polynomial", "exponential", "monotone", "hysteresis"}
        The map's form.
    params : dict
        Its parameters, as :class:`selfsense._core.CalibrationMap` takes them:
        ``coeffs, centre, scale`` (polynomial, increasing powers of
        ``u = (x - centre) / scale``); ``a, b, c, centre, scale`` (exponential,
        ``a + b*exp(c*u)``); ``x, y`` and optionally ``slopes`` (monotone knots).
        Hysteresis: ``coeffs, centre, scale`` (the mid-line ``P(u)``), ``dcoeffs`` (the
        half-gap ``D(u)`` between the rising and the falling branch) and ``radius`` (the play,
        input units): ``y = P(u) + s * D(u)`` with ``s = (x - play(x, radius)) / radius``.
    input_name, input_unit : str, default "capacitance", "F"
        What the input is, and its unit: ``"F"``, ``"pF"`` (``"nF"``, ``"fF"``) for a
        capacitance, anything else (``"arbitrary"`` for a board's DFT output) is arbitrary
        and cannot be converted (:meth:`for_input_unit`).
    output_name, output_unit : str, default "displacement", "m"
        What the output is, and its unit.
    metadata : dict, optional
        Fit metadata (points used and dropped, outliers, metrics, ranges, ...).

    Notes
    -----
    Calling the object evaluates in the Rust core, point by point. Inputs outside
    ``metadata["input_range"]`` are extrapolated (polynomial/exponential by their formula,
    monotone linearly); check :meth:`in_range` where that matters. The hysteresis form needs
    the input's history: :meth:`predict` evaluates it on a series; called point by point (and
    in the core pipeline) it gives its mid-line ``P(u)``.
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
        rng = self.metadata.get("input_range") if isinstance(self.metadata, dict) else None
        if rng and all(v is not None for v in rng):
            check_input_unit(rng, self.input_unit)
        extra: dict[str, Any] = {}
        if self.form == "hysteresis":
            if not (p.get("radius", 0) > 0 and math.isfinite(p["radius"])):
                raise SelfsenseError(
                    f"hysteresis radius = {p.get('radius')} must be finite and > 0"
                )
            extra = {"dcoeffs": [float(v) for v in p["dcoeffs"]], "radius": float(p["radius"])}
            self._dmap = CalibrationMap.polynomial(
                extra["dcoeffs"], p.get("centre", 0.0), p.get("scale", 1.0)
            )
        if self.form in ("polynomial", "hysteresis"):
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
        self.params.update(extra)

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

    def predict(self, x: npt.ArrayLike) -> np.ndarray:
        """Evaluate on a series in time order (the hysteresis form uses its history).

        Parameters
        ----------
        x : array_like
            The input series, in time order, in :attr:`input_unit`.

        Returns
        -------
        ndarray
            The output; for every form but ``"hysteresis"`` the same as calling the object.
        """
        xs = np.asarray(x, dtype=float).ravel()
        y = np.asarray(self._map(xs), dtype=float)
        if self.form == "hysteresis":
            r = self.params["radius"]
            s = (xs - play(xs, r)) / r
            y = y + s * np.asarray(self._dmap(xs), dtype=float)
        return y

    @property
    def is_arbitrary_unit(self) -> bool:
        """``True`` when the input unit is not a capacitance unit (a board's DFT counts)."""
        return self.input_unit not in CAPACITANCE_UNITS

    def for_input_unit(self, unit: str) -> Calibration:
        """The same map taking its input in another capacitance unit (``"F"``, ``"pF"``, ...).

        Parameters
        ----------
        unit : str
            A key of :data:`CAPACITANCE_UNITS`.

        Returns
        -------
        Calibration
            ``self`` if the unit is already ``unit``, else a converted copy (input range and
            knots rescaled; outputs unchanged).

        Raises
        ------
        ParameterError
            When either unit is arbitrary (``"arbitrary"``, ``"a.u."``): a map fitted on a
            board's DFT output cannot take a capacitance, and the reverse.
        """
        from selfsense.errors import ParameterError

        if unit == self.input_unit:
            return self
        if unit not in CAPACITANCE_UNITS or self.is_arbitrary_unit:
            raise ParameterError(
                f"calibration input unit {self.input_unit!r} cannot take an input in {unit!r}: "
                "refit the calibration on the capacitance the pipeline gives (F or pF)",
                parameter="input_unit",
                value=self.input_unit,
            )
        k = CAPACITANCE_UNITS[self.input_unit] / CAPACITANCE_UNITS[unit]
        p = dict(self.params)
        if self.form == "monotone":
            p["x"] = [v * k for v in p["x"]]
            p["slopes"] = [v / k for v in p["slopes"]]
        else:
            p["centre"], p["scale"] = p["centre"] * k, p["scale"] * k
            if self.form == "hysteresis":
                p["radius"] = p["radius"] * k
        meta = json.loads(json.dumps(_finite_or_none(self.metadata), default=_json_default))
        if meta.get("input_range"):
            meta["input_range"] = [v * k if v is not None else v for v in meta["input_range"]]
        return Calibration(
            self.form,
            p,
            input_name=self.input_name,
            input_unit=unit,
            output_name=self.output_name,
            output_unit=self.output_unit,
            metadata=meta,
        )

    def with_output(self, offset: float = 0.0, gain: float = 1.0) -> Calibration:
        """The map followed by ``offset + gain * y`` (a re-zero, see ``calibration.rezero``).

        Parameters
        ----------
        offset : float, default 0
            Added to the output, output units.
        gain : float, default 1
            Multiplies the output first.

        Returns
        -------
        Calibration
            A copy; its metadata records the offset and gain applied (``"rezero"``).
        """
        p = dict(self.params)
        if self.form in ("polynomial", "hysteresis"):
            p["coeffs"] = [gain * v for v in p["coeffs"]]
            p["coeffs"][0] += offset
            if self.form == "hysteresis":
                p["dcoeffs"] = [gain * v for v in p["dcoeffs"]]
        elif self.form == "exponential":
            p["a"], p["b"] = offset + gain * p["a"], gain * p["b"]
        else:
            p["y"] = [offset + gain * v for v in p["y"]]
            p["slopes"] = [gain * v for v in p["slopes"]]
        meta = json.loads(json.dumps(_finite_or_none(self.metadata), default=_json_default))
        prev = meta.get("rezero", {"offset": 0.0, "gain": 1.0})
        meta["rezero"] = {"offset": offset + gain * prev["offset"], "gain": gain * prev["gain"]}
        return Calibration(
            self.form,
            p,
            input_name=self.input_name,
            input_unit=self.input_unit,
            output_name=self.output_name,
            output_unit=self.output_unit,
            metadata=meta,
        )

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
        from selfsense._core import __version__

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
            File to write (UTF-8, with a final newline), atomically: an existing file is
            replaced only by the complete new one.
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
            from selfsense._files import write_text

            write_text(path, text + "\n")  # atomic: the complete map or the old file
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
        if self.form == "hysteresis":
            raise SelfsenseError(
                "form: a hysteresis calibration needs the input's history (the play state); "
                "the C export takes point maps (polynomial, exponential, monotone)"
            )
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
