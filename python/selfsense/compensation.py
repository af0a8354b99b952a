"""Fixture calibration: fit the board's parasitics from known reference capacitors.

Like an LCR meter's open/short/load compensation: measure a few known capacitors (the
seed's authors used 96-1259 pF), fit what the nominal model gets wrong, and correct later
readings with it. The unknowns, by nonlinear least squares (``scipy.optimize.least_squares``;
this is offline):

``ct``
    effective transient-suppression capacitance (Ct plus board and Zener capacitance), F;
``cf``, ``rps``
    the supply's effective output filter capacitance and series resistance (the
    constants vary by orders of magnitude across the authors' firmware versions), F, ohm;
``gain``, ``phase``
    the residual complex gain of the Vm channel relative to the Vnet channel after the
    nominal de-embedding (INA gain tolerance, filter component tolerance), V/V and rad.

Optionally some parameters (by default ``gain`` and ``phase``) are fitted per HV level
and interpolated linearly in between, the others shared: this compensates the
HV-dependent gain error the authors measured (the reading falling 8.5-28 % as the EMCO C80
output rose). A :class:`FixtureCalibration` serialises to JSON and corrects readings
(:meth:`FixtureCalibration.solve`).

:func:`fit_bilinear` is the model-free alternative, exactly an LCR meter's compensation:
for fixed linear parasitics of any topology the impedance the nominal solve reports, ``Zm``,
and the true transducer impedance are related by a bilinear (Moebius) map
``Zt = (a Zm + b) / (c Zm + 1)`` (``docs/identification.md`` section 6), whose three complex
coefficients follow by linear least squares from three or more known references. It
corrects what the physical model cannot represent (e.g. a stray capacitance across the
transducer) but says nothing about which parasitic is wrong. SI units throughout.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from selfsense.circuit import Circuit, Supply
from selfsense.errors import ParameterError, ShapeError, UnknownNameError
from selfsense.identify import transducer_impedance
from selfsense.solve import forward, solve_capacitance

__all__ = ["PARAMETERS", "BilinearCalibration", "FixtureCalibration", "fit_bilinear", "fit_fixture"]

#: Fittable parameters, in storage order.
PARAMETERS = ("ct", "cf", "rps", "gain", "phase")
_LOG = {"ct", "cf", "rps", "gain"}  # positive: fitted as logarithms


def _to_x(name: str, v: float) -> float:
    return math.log(v) if name in _LOG else float(v)


def _from_x(name: str, x: Any) -> Any:
    return np.exp(x) if name in _LOG else x


def _to_json(obj: Any, fmt: str) -> str:
    """JSON text of a calibration dataclass: ``format`` then its fields in order."""
    d = {"format": fmt, **{f.name: getattr(obj, f.name) for f in fields(obj)}}
    return json.dumps(d, indent=2, allow_nan=True)


def _from_json(cls: Any, text: str, fmt: str, kind: str) -> Any:
    """The ``cls`` instance :func:`_to_json` wrote as ``text`` (its format must be ``fmt``)."""
    d = json.loads(text)
    if d.get("format") != fmt:
        raise ParameterError(
            f"not a selfsense {kind} calibration (format = {d.get('format')!r})",
            parameter="text",
            value=d.get("format"),
        )
    return cls(**{f.name: d[f.name] for f in fields(cls)})


@dataclass
class FixtureCalibration:
    """Fitted parasitics of a board, optionally per HV level, with their use.

    Attributes
    ----------
    rm : float
        Measuring resistor, ohm (known, not fitted).
    rpp : float
        Supply parallel resistance, ohm (held at its nominal value).
    f : float
        Sensing frequency of the calibration, Hz.
    shared : dict of str to float
        Parameters common to all HV levels (SI units; ``phase`` in rad).
    hv : list of float
        HV levels of the per-level parameters (empty without HV dependence), in the
        caller's unit (kV, or the converter's control volts).
    per_level : dict of str to list of float
        Per-level parameters, one value per ``hv`` entry.
    rms_residual : float
        RMS relative residual of the fit (``|model - measured| / |measured|`` of ``vm/vnet``).
    std : dict of str to float or list
        Standard errors of the fitted parameters (from the Jacobian and the residual).
    """

    rm: float
    rpp: float
    f: float
    shared: dict = field(default_factory=dict)
    hv: list = field(default_factory=list)
    per_level: dict = field(default_factory=dict)
    rms_residual: float = math.nan
    std: dict = field(default_factory=dict)

    # ------------------------------------------------------------------ evaluation

    def parameters(self, hv: float | None = None) -> dict:
        """All five parameters at HV level ``hv`` (linear interpolation between the
        calibrated levels, held constant beyond them; ``hv`` is required when any
        parameter depends on it)."""
        out = dict(self.shared)
        if self.per_level:
            if hv is None:
                raise ParameterError(
                    "this calibration depends on the HV level: pass hv=", parameter="hv"
                )
            for name, vals in self.per_level.items():
                xs = [_to_x(name, v) for v in vals]
                out[name] = float(_from_x(name, np.interp(float(hv), self.hv, xs)))
        return out

    def circuit(self, hv: float | None = None, rs: float = 0.0) -> Circuit:
        """The board with the fitted effective Ct at HV level ``hv`` and electrode
        resistance ``rs`` (ohm)."""
        return Circuit(rm=self.rm, ct=self.parameters(hv)["ct"], rs=rs)

    def supply(self, hv: float | None = None) -> Supply:
        """The supply with the fitted effective Cf and Rps at HV level ``hv``."""
        p = self.parameters(hv)
        return Supply(rps=p["rps"], rpp=self.rpp, cf=p["cf"])

    def chain_gain(self, hv: float | None = None) -> complex:
        """Residual complex gain of the Vm channel at HV level ``hv``, ``gain * exp(j phase)``."""
        p = self.parameters(hv)
        return p["gain"] * complex(math.cos(p["phase"]), math.sin(p["phase"]))

    def correct_vm(self, vm: Any, hv: float | None = None) -> Any:
        """Remove the residual chain gain at HV level ``hv`` from de-embedded ``vm`` phasors (V)."""
        return np.asarray(vm) / self.chain_gain(hv)

    def solve(self, vnet: Any, vm: Any, hv: float | None = None, method: str = "phasor") -> Any:
        """Corrected capacitance (F) of readings taken at HV level ``hv``.

        Parameters
        ----------
        vnet, vm : complex or array_like of complex
            De-embedded phasors (nominal chain), V.
        hv : float, optional
            HV level of the readings (required for an HV-dependent calibration).
        method : str
            Solver (see :func:`selfsense.solve_capacitance`).
        """
        return solve_capacitance(
            vnet, self.correct_vm(vm, hv), self.circuit(hv), self.supply(hv), self.f, method=method
        )

    # ------------------------------------------------------------------ serialisation

    def to_json(self) -> str:
        """JSON text of the calibration (all values SI, ``phase`` in rad)."""
        return _to_json(self, "selfsense.FixtureCalibration/1")

    @classmethod
    def from_json(cls, text: str) -> FixtureCalibration:
        """Inverse of :meth:`to_json`."""
        return _from_json(cls, text, "selfsense.FixtureCalibration/1", "fixture")

    def save(self, path: str | Path) -> None:
        """Write :meth:`to_json` to ``path``."""
        Path(path).write_text(self.to_json())

    @classmethod
    def load(cls, path: str | Path) -> FixtureCalibration:
        """Read a calibration written by :meth:`save`."""
        return cls.from_json(Path(path).read_text())


def fit_fixture(
    c_ref: Any,
    vnet: Any,
    vm: Any,
    circuit: Circuit,
    supply: Supply,
    f: float,
    *,
    hv: Any = None,
    fit: tuple = PARAMETERS,
    per_level: tuple = ("gain", "phase"),
    rs_ref: float = 0.0,
) -> FixtureCalibration:
    """Fit the fixture's parasitics from readings of known reference capacitors.

    Model of reading ``i``: ``vm_i / vnet_i = K(hv_i) * H(c_ref_i; ct, cf, rps)`` with
    ``H`` the exact network's ``Vm/Vnet`` (:func:`selfsense.forward`, Rm and Rpp known) and
    ``K = gain * exp(j phase)`` the residual chain error. Least squares on the relative
    complex residuals (real and imaginary parts), positive parameters as logarithms.

    Parameters
    ----------
    c_ref : array_like of float, shape (n,)
        Reference capacitances, F (e.g. 96-1259 pF); lossless, with series resistance
        ``rs_ref``.
    vnet, vm : array_like of complex, shape (n,)
        Their readings: de-embedded (nominal chain) phasors, V.
    circuit : Circuit
        Nominal board (``rm`` is taken as known; ``ct`` is the starting value).
    supply : Supply
        Nominal supply (``rpp`` is held; ``cf``, ``rps`` are starting values).
    f : float
        Sensing frequency, Hz.
    hv : array_like of float, shape (n,), optional
        HV level of each reading (any unit); readings at equal levels share per-level
        parameters.
    fit : tuple of str
        Parameters to fit (others held at nominal: ``gain = 1``, ``phase = 0``).
    per_level : tuple of str
        With ``hv``: which fitted parameters are per HV level (the rest are shared).
    rs_ref : float
        Series resistance of the references, ohm.

    Returns
    -------
    FixtureCalibration

    Raises
    ------
    ValueError
        Unknown parameter names, mismatched lengths, or fewer real equations than unknowns.
    """
    from scipy.optimize import least_squares  # offline dependency

    c = np.asarray(c_ref, dtype=np.float64).reshape(-1)
    h_meas = np.asarray(vm, dtype=np.complex128).reshape(-1) / np.asarray(
        vnet, dtype=np.complex128
    ).reshape(-1)
    if h_meas.shape != c.shape:
        raise ShapeError(
            f"c_ref, vnet and vm must have the same length, got {c.size} and {h_meas.size}",
            parameter="vm",
        )
    for name in tuple(fit) + tuple(per_level):
        if name not in PARAMETERS:
            raise UnknownNameError(
                f"unknown parameter {name!r}: choose from {PARAMETERS}",
                parameter="fit" if name in fit else "per_level",
                value=name,
            )
    nominal = {
        "ct": circuit.ct,
        "cf": supply.cf,
        "rps": max(supply.rps, 1e-3),
        "gain": 1.0,
        "phase": 0.0,
    }
    if hv is None:
        levels = np.zeros(0)
        idx = np.zeros(c.size, dtype=int)
        per: tuple[str, ...] = ()
    else:
        hv_arr = np.asarray(hv, dtype=np.float64).reshape(-1)
        if hv_arr.shape != c.shape:
            raise ShapeError(
                f"hv must have one level per reading ({c.size}), got {hv_arr.size}", parameter="hv"
            )
        levels, idx = np.unique(hv_arr, return_inverse=True)
        per = tuple(p for p in fit if p in per_level)
    shared = tuple(p for p in fit if p not in per)
    nl = max(len(levels), 1)
    n_unknown = len(shared) + nl * len(per)
    if 2 * c.size < n_unknown:
        raise ShapeError(
            f"{c.size} readings give {2 * c.size} real equations for {n_unknown} unknowns: "
            "measure more reference capacitors",
            parameter="c_ref",
        )

    def unpack(x):
        vals = {k: np.full(c.size, nominal[k], dtype=np.float64) for k in PARAMETERS}
        for j, name in enumerate(shared):
            vals[name] = np.full(c.size, _from_x(name, x[j]))
        off = len(shared)
        for j, name in enumerate(per):
            lv = _from_x(name, x[off + j * nl : off + (j + 1) * nl])
            vals[name] = lv[idx]
        return vals

    def model(x):
        v = unpack(x)
        out = np.empty(c.size, dtype=np.complex128)
        for i in range(c.size):
            circ = Circuit(rm=circuit.rm, ct=float(v["ct"][i]), rs=rs_ref)
            sup = Supply(rps=float(v["rps"][i]), rpp=supply.rpp, cf=float(v["cf"][i]))
            out[i] = complex(forward(c[i], circ, sup, f, 1.0).vm)
        k = v["gain"] * np.exp(1j * v["phase"])
        return k * out

    def residual(x):
        r = (model(x) - h_meas) / np.abs(h_meas)
        return np.concatenate([r.real, r.imag])

    x0 = [_to_x(n, nominal[n]) for n in shared] + [
        _to_x(n, nominal[n]) for n in per for _ in range(nl)
    ]
    sol = least_squares(
        residual,
        np.asarray(x0, dtype=np.float64),
        method="lm",
        xtol=1e-15,
        ftol=1e-15,
        gtol=1e-15,
        max_nfev=20000,
    )
    x = sol.x
    dof = max(2 * c.size - n_unknown, 1)
    s2 = float(np.sum(sol.fun**2)) / dof
    try:
        cov_x = np.linalg.inv(sol.jac.T @ sol.jac) * s2
        sx = np.sqrt(np.abs(np.diag(cov_x)))
    except np.linalg.LinAlgError:
        sx = np.full(x.size, math.inf)
    cal = FixtureCalibration(
        rm=circuit.rm,
        rpp=supply.rpp,
        f=float(f),
        rms_residual=float(np.sqrt(np.mean(sol.fun**2) * 2)),
    )
    for name in PARAMETERS:
        if name not in fit:
            cal.shared[name] = float(nominal[name]) if name != "rps" else float(supply.rps)
    for j, name in enumerate(shared):
        val = float(_from_x(name, x[j]))
        cal.shared[name] = val
        cal.std[name] = float(sx[j] * (val if name in _LOG else 1.0))
    off = len(shared)
    if per:
        cal.hv = [float(v) for v in levels]
        for j, name in enumerate(per):
            xs = x[off + j * nl : off + (j + 1) * nl]
            vals = [float(_from_x(name, v)) for v in xs]
            cal.per_level[name] = vals
            cal.std[name] = [
                float(sx[off + j * nl + i] * (vals[i] if name in _LOG else 1.0)) for i in range(nl)
            ]
    return cal


@dataclass
class BilinearCalibration:
    """Model-free compensation ``Zt = (a Zm + b) / (c Zm + 1)`` of the nominal solve's ``Zm``.

    Attributes
    ----------
    circuit : dict
        The nominal circuit's fields (``rm``, ``ct``), used to compute ``Zm``.
    supply : dict
        The nominal supply's fields (``rps``, ``rpp``, ``cf``).
    f : float
        Sensing frequency, Hz.
    hv : list of float
        HV levels (empty without HV dependence).
    coef : list of list of float
        Per level (one entry without HV dependence): ``[a.re, a.im, b.re, b.im, c.re, c.im]``
        (``a`` dimensionless, ``b`` ohm, ``c`` 1/ohm).
    rms_residual : float
        RMS relative residual ``|Zt_fit - Zt_ref| / |Zt_ref|`` of the references.
    """

    circuit: dict
    supply: dict
    f: float
    hv: list = field(default_factory=list)
    coef: list = field(default_factory=list)
    rms_residual: float = math.nan

    def coefficients(self, hv: float | None = None) -> tuple[complex, complex, complex]:
        """``(a, b, c)`` at HV level ``hv`` (linear interpolation between levels)."""
        if self.hv:
            if hv is None:
                raise ParameterError(
                    "this calibration depends on the HV level: pass hv=", parameter="hv"
                )
            v = [
                float(np.interp(float(hv), self.hv, [row[i] for row in self.coef]))
                for i in range(6)
            ]
        else:
            v = self.coef[0]
        return complex(v[0], v[1]), complex(v[2], v[3]), complex(v[4], v[5])

    def correct_impedance(self, zm: Any, hv: float | None = None) -> Any:
        """True transducer impedance (ohm) behind nominal-solve impedances ``zm`` at HV level ``hv``."""
        a, b, c = self.coefficients(hv)
        zm = np.asarray(zm, dtype=np.complex128)
        return (a * zm + b) / (c * zm + 1)

    def solve(self, vnet: Any, vm: Any, hv: float | None = None) -> Any:
        """Corrected capacitance (F) of de-embedded readings ``vnet``, ``vm`` (V) at HV level ``hv``
        (lossless reading: ``Ca = -1/(w Im Zt)``)."""
        zm = transducer_impedance(vnet, vm, Circuit(**self.circuit), Supply(**self.supply), self.f)
        zt = self.correct_impedance(zm, hv)
        return -1.0 / (2 * math.pi * self.f * zt.imag)

    def to_json(self) -> str:
        """JSON text of the calibration."""
        return _to_json(self, "selfsense.BilinearCalibration/1")

    @classmethod
    def from_json(cls, text: str) -> BilinearCalibration:
        """Inverse of :meth:`to_json`."""
        return _from_json(cls, text, "selfsense.BilinearCalibration/1", "bilinear")


def fit_bilinear(
    c_ref: Any,
    vnet: Any,
    vm: Any,
    circuit: Circuit,
    supply: Supply,
    f: float,
    *,
    hv: Any = None,
    rs_ref: float = 0.0,
) -> BilinearCalibration:
    """Fit the bilinear compensation from readings of known references (three or more per level).

    ``Zm`` is the nominal solve's transducer impedance of each reading; the references'
    true impedance is ``Zt = rs_ref - j/(w c_ref)``. The model ``Zt (c Zm + 1) = a Zm + b``
    is linear in ``(a, b, c)``: solved by complex least squares (columns equilibrated),
    per HV level when ``hv`` is given.

    Parameters
    ----------
    c_ref : array_like of float
        Reference capacitances, F.
    vnet, vm : array_like of complex
        Their readings (de-embedded with the nominal chain), V.
    circuit, supply : Circuit, Supply
        Nominal network.
    f : float
        Sensing frequency, Hz.
    hv : array_like of float, optional
        HV level of each reading.
    rs_ref : float
        Series resistance of the references, ohm.

    Returns
    -------
    BilinearCalibration

    Raises
    ------
    ValueError
        Fewer than three readings at a level, or mismatched lengths.
    """
    c = np.asarray(c_ref, dtype=np.float64).reshape(-1)
    a_v = np.asarray(vnet, dtype=np.complex128).reshape(-1)
    b_v = np.asarray(vm, dtype=np.complex128).reshape(-1)
    if not (a_v.size == b_v.size == c.size):
        raise ShapeError(
            f"c_ref, vnet and vm must have the same length, got {c.size}, {a_v.size}, {b_v.size}",
            parameter="vnet" if a_v.size != c.size else "vm",
        )
    zm = transducer_impedance(a_v, b_v, circuit, supply, f)
    zt = rs_ref - 1j / (2 * math.pi * f * c)
    if hv is None:
        groups = [np.arange(c.size)]
        levels: list = []
    else:
        h = np.asarray(hv, dtype=np.float64).reshape(-1)
        if h.size != c.size:
            raise ShapeError(
                f"hv must have one level per reading ({c.size}), got {h.size}", parameter="hv"
            )
        lv = np.unique(h)
        groups = [np.flatnonzero(h == v) for v in lv]
        levels = [float(v) for v in lv]
    coef = []
    res = []
    for g in groups:
        if g.size < 3:
            raise ShapeError(
                f"{g.size} readings at a level: the bilinear compensation needs at least 3",
                parameter="c_ref",
            )
        m = np.stack([zm[g], np.ones(g.size), -zm[g] * zt[g]], axis=1)
        w = 1 / np.abs(zt[g])  # relative residuals
        m = m * w[:, None]
        scale = np.linalg.norm(m, axis=0)
        x, *_ = np.linalg.lstsq(m / scale, zt[g] * w, rcond=None)
        x = x / scale
        coef.append([x[0].real, x[0].imag, x[1].real, x[1].imag, x[2].real, x[2].imag])
        fit = (x[0] * zm[g] + x[1]) / (x[2] * zm[g] + 1)
        res.append(np.abs(fit - zt[g]) / np.abs(zt[g]))
    return BilinearCalibration(
        circuit={"rm": circuit.rm, "ct": circuit.ct},
        supply={"rps": supply.rps, "rpp": supply.rpp, "cf": supply.cf},
        f=float(f),
        hv=levels,
        coef=[[float(v) for v in row] for row in coef],
        rms_residual=float(np.sqrt(np.mean(np.concatenate(res) ** 2))),
    )
