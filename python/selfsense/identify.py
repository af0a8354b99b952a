"""Multi-tone identification of the transducer: ``Rs``, ``Ca`` and ``Rp`` jointly.

One sensing frequency gives two real equations (the real and imaginary parts of the
transducer impedance ``Zt``), enough for ``Ca`` and one loss parameter. With ``K >= 2``
simultaneous tones (each demodulated by its own :class:`~selfsense.PhaseDetector` and
solved by the phasor chain) the three parameters of

    ``Zt(w) = Rs + 1 / (G + j w Ca)``,   ``G = 1/Rp``

are estimated jointly by weighted least squares, window by window, with their covariance.
``G`` (not ``Rp``) is the parameter so that a lossless dielectric is the ordinary point
``G = 0``. Electrode degradation shows as ``Rs`` rising, dielectric breakdown as ``G``
rising (``Rp`` collapsing). The fit runs in the Rust core (closed-form 3x3 algebra, no
allocation per window); the derivation is in ``docs/identification.md``.

SI units throughout: Hz, ohm, F, S.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

import selfsense._core as _core
from selfsense._arrays import as_array
from selfsense.circuit import Circuit, Supply
from selfsense.errors import ParameterError, ShapeError
from selfsense.solve import solve_capacitance

__all__ = [
    "HELD_G",
    "HELD_RS",
    "FitStatus",
    "ParamStatus",
    "Identification",
    "identify",
    "identify_impedance",
    "impedance_sigma",
    "transducer_impedance",
]

FitStatus = enum.IntEnum(  # type: ignore[misc]  # members named by the core at import
    "FitStatus", {n: i for i, n in enumerate(_core.fit_status_names())}
)
FitStatus.__doc__ = """Per-window outcome of the fit (``Identification.status``).

``OK`` fitted; ``NOT_FINITE`` a tone's ``Zt`` (e.g. its solve failed) or ``sigma`` is NaN
or infinite; ``BAD_SIGMA`` a ``sigma`` is not positive; ``SINGULAR`` the tones cannot
separate the parameters (e.g. ``G >> w Ca``: only ``Rs + Rp`` is visible);
``NOT_CAPACITIVE`` no positive ``Ca`` fits; ``NO_CONVERGENCE`` the iteration limit was hit.
"""

ParamStatus = enum.IntEnum(  # type: ignore[misc]  # members named by the core at import
    "ParamStatus", {n: i for i, n in enumerate(_core.param_status_names())}
)
ParamStatus.__doc__ = """Whether a window's data determine ``Rs`` or ``G``
(``Identification.rs_status``, ``Identification.g_status``); ``Ca`` is determined wherever
the window's status is ``OK``.

``OK`` determined: the standard deviation is within the resolution (``resolution`` times
the smallest ``|Zt_k|`` for ``Rs``, the smallest ``w_k Ca`` for ``G``) or at most a third
of the estimate (three standard deviations above zero: a parameter whose truth is 0 passes
by chance in about 0.13 % of noisy windows); ``UNDETERMINED`` the window's noise exceeds both (the tones cannot separate it
from the rest; estimate and standard deviation are still given); ``NEGATIVE`` the
estimate is negative (only with ``nonnegative=False``): unphysical; ``NOT_FITTED`` the
window has no fit.
"""

#: ``Identification.held`` bit: ``Rs`` sits on its bound 0.
HELD_RS = 1
#: ``Identification.held`` bit: ``G`` sits on its bound 0 (a lossless dielectric fits best).
HELD_G = 2


@dataclass(frozen=True)
class Identification:
    """Result of :func:`identify` / :func:`identify_impedance`: one fit per window.

    Attributes
    ----------
    rs : ndarray of float64, shape (n,)
        Electrode (series) resistance Rs, ohm.
    ca : ndarray of float64, shape (n,)
        Transducer capacitance Ca, F.
    g : ndarray of float64, shape (n,)
        Dielectric conductance G = 1/Rp, S (0 for a lossless dielectric).
    cov : ndarray of float64, shape (n, 3, 3)
        Covariance of ``(Rs, Ca, G)`` (ohm, F, S). From the given per-tone noise when
        ``sigma`` was given, else scaled by the residual (``s^2 = chi2 / dof``).
    chi2 : ndarray of float64, shape (n,)
        Weighted residual sum of squares; a chi-square with ``dof`` degrees of freedom
        when ``sigma`` was given and the model holds.
    dof : int
        Degrees of freedom ``2K - 3``.
    iterations : ndarray of uint32, shape (n,)
        Levenberg-Marquardt iterations used.
    held : ndarray of uint8, shape (n,)
        Active bounds (:data:`HELD_RS`, :data:`HELD_G` bits).
    rs_status, g_status : ndarray of uint8, shape (n,)
        :class:`ParamStatus` codes: whether the window's data determine ``Rs`` and ``G``
        (``Rp``). ``Ca`` keeps the window's ``status``; use ``rs_ok``/``rp_ok`` before
        reading ``rs``/``rp`` as measurements.
    status : ndarray of uint8, shape (n,)
        :class:`FitStatus` codes; estimates are NaN wherever ``status != 0``.
    f : ndarray of float64, shape (K,)
        Tone frequencies, Hz.
    """

    rs: np.ndarray
    ca: np.ndarray
    g: np.ndarray
    cov: np.ndarray
    chi2: np.ndarray
    dof: int
    iterations: np.ndarray
    held: np.ndarray
    rs_status: np.ndarray
    g_status: np.ndarray
    status: np.ndarray
    f: np.ndarray

    @property
    def rs_ok(self) -> np.ndarray:
        """Windows whose ``Rs`` the data determine (``rs_status == OK``), bool."""
        return self.rs_status == 0  # ParamStatus.OK

    @property
    def rp_ok(self) -> np.ndarray:
        """Windows whose ``G`` (so ``Rp``) the data determine (``g_status == OK``), bool."""
        return self.g_status == 0  # ParamStatus.OK

    @property
    def rp(self) -> np.ndarray:
        """Dielectric parallel resistance ``1/G``, ohm (``inf`` where ``G = 0``)."""
        with np.errstate(divide="ignore"):
            return np.where(self.g > 0, 1.0 / np.where(self.g > 0, self.g, 1.0), np.inf)

    @property
    def std_rs(self) -> np.ndarray:
        """Standard deviation of ``rs``, ohm."""
        return np.sqrt(self.cov[:, 0, 0])

    @property
    def std_ca(self) -> np.ndarray:
        """Standard deviation of ``ca``, F."""
        return np.sqrt(self.cov[:, 1, 1])

    @property
    def std_g(self) -> np.ndarray:
        """Standard deviation of ``g``, S."""
        return np.sqrt(self.cov[:, 2, 2])

    def tan_delta(self, f: float) -> np.ndarray:
        """Loss tangent ``G / (2 pi f Ca)`` at frequency ``f`` (Hz), dimensionless."""
        return self.g / (2 * math.pi * float(f) * self.ca)


def transducer_impedance(
    vnet: Any, vm: Any, circuit: Circuit, supply: Supply, f: float
) -> np.ndarray:
    """Transducer impedance ``Zt = Va / Ia`` from de-embedded phasors, by the phasor solve.

    Parameters
    ----------
    vnet, vm : array_like of complex
        Sine-generator and Rm phasors at one tone, V (broadcast against each other).
    circuit : Circuit
        Board (Rm, Ct); its ``rs`` and ``rp`` are not used.
    supply : Supply
        HV supply small-signal model.
    f : float
        Tone frequency, Hz.

    Returns
    -------
    ndarray of complex128
        ``Zt``, ohm; NaN where the solve has no solution (see its status).

    Notes
    -----
    Uses :func:`selfsense.solve_capacitance` with ``method="phasor"`` (lossless form),
    which returns ``Rs = Re Zt`` and ``Ca = -1/(w Im Zt)``; so ``Zt = Rs - j/(w Ca)``
    exactly, whatever the transducer's loss.
    """
    sol = solve_capacitance(vnet, vm, circuit, supply, float(f), method="phasor", full=True)
    w = 2 * math.pi * float(f)
    return np.asarray(sol.rs) - 1j / (w * np.asarray(sol.ca))


def impedance_sigma(
    vnet: Any, vm: Any, circuit: Circuit, supply: Supply, f: float, sigma_vnet: Any, sigma_vm: Any
) -> np.ndarray:
    """Standard deviation of ``Zt`` from the phasor noise, by the solve's derivatives.

    ``Zt(vnet, vm)`` is holomorphic in both phasors, so a circular complex error
    ``dV`` (``E|dV|^2 = sigma^2``, independent channels) gives
    ``E|dZt|^2 = |dZt/dvm|^2 sigma_vm^2 + |dZt/dvnet|^2 sigma_vnet^2``. The derivatives
    are central finite differences of :func:`transducer_impedance` (step ``1e-5 |V|``,
    relative error ~1e-10).

    Parameters
    ----------
    vnet, vm : array_like of complex
        Phasors at one tone, V.
    circuit, supply, f
        As :func:`transducer_impedance`.
    sigma_vnet, sigma_vm : array_like of float
        Standard deviations of the complex phasor errors, V (``E|dV|^2 = sigma^2``).

    Returns
    -------
    ndarray of float64
        ``sigma_Zt``, ohm.
    """
    vnet, vm = np.broadcast_arrays(np.asarray(vnet, complex), np.asarray(vm, complex))
    h_m = 1e-5 * np.abs(vm)
    h_n = 1e-5 * np.abs(vnet)
    dz_dm = (
        transducer_impedance(vnet, vm + h_m, circuit, supply, f)
        - transducer_impedance(vnet, vm - h_m, circuit, supply, f)
    ) / (2 * h_m)
    dz_dn = (
        transducer_impedance(vnet + h_n, vm, circuit, supply, f)
        - transducer_impedance(vnet - h_n, vm, circuit, supply, f)
    ) / (2 * h_n)
    return np.sqrt(
        np.abs(dz_dm) ** 2 * np.asarray(sigma_vm) ** 2
        + np.abs(dz_dn) ** 2 * np.asarray(sigma_vnet) ** 2
    )


def identify_impedance(
    f: Any,
    zt: Any,
    sigma: Any = None,
    *,
    nonnegative: bool = True,
    max_iter: int = 50,
    tol: float = 1e-10,
    resolution: float = 0.01,
) -> Identification:
    """Fit ``Rs``, ``Ca``, ``G`` to transducer impedances measured at ``K >= 2`` tones.

    Parameters
    ----------
    f : array_like of float, shape (K,)
        Tone frequencies, Hz (at least two distinct, all ``> 0``).
    zt : array_like of complex, shape (n, K) or (K,)
        ``Zt`` per window and tone, ohm.
    sigma : array_like of float, shape (n, K) or (K,), optional
        Standard deviation of each ``Zt``'s circular complex error, ohm
        (``E|dZt|^2 = sigma^2``). Weights ``2/sigma^2``; the covariance is then absolute.
        Without it the weights are ``1/|Zt|^2`` (relative errors) and the covariance is
        scaled by the residual.
    nonnegative : bool, default True
        Enforce ``Rs >= 0`` and ``G >= 0`` (bounds reported in ``held``).
    max_iter : int, default 50
        Iteration limit.
    tol : float, default 1e-10
        Relative step tolerance.
    resolution : float, default 0.01
        Below this standard deviation, relative to the parameter's scale (the smallest
        ``|Zt_k|`` for ``Rs``, the smallest ``w_k Ca`` for ``G``), ``Rs`` and ``G`` count
        as determined whatever their size (:class:`ParamStatus`); ``0 < resolution < 1``.

    Returns
    -------
    Identification
        One fit per window (``n = 1`` for 1-D ``zt``).

    Raises
    ------
    SelfsenseError
        (a ValueError) fewer than 2 distinct tones, a bad frequency or option, or shapes
        that do not match.

    Examples
    --------
    >>> import numpy as np
    >>> from selfsense.identify import identify_impedance
    >>> f = np.array([500.0, 2000.0])
    >>> zt = 1e3 + 1 / (1e-7 + 2j * np.pi * f * 470e-12)
    >>> r = identify_impedance(f, zt)
    >>> round(float(r.ca[0]) * 1e12, 6), round(float(r.rs[0]), 6), round(float(r.rp[0]))
    (470.0, 1000.0, 10000000)
    """
    fa = np.ascontiguousarray(as_array("f", f, np.float64).reshape(-1))
    z = as_array("zt", zt, np.complex128)
    if z.ndim == 1:
        z = z.reshape(1, -1)
    if z.ndim != 2:
        raise ShapeError(f"zt must be shaped (n, K) or (K,), got {z.shape}", parameter="zt")
    z = np.ascontiguousarray(z)
    s = None
    if sigma is not None:
        s = as_array("sigma", sigma, np.float64)
        if s.ndim == 1:
            s = s.reshape(1, -1)
        if s.shape not in ((1, z.shape[1]), z.shape):
            raise ShapeError(
                f"sigma must be shaped (K,) or (n, K) = {z.shape}, got {np.shape(sigma)}",
                parameter="sigma",
            )
        s = np.ascontiguousarray(s)
    out = _core.identify_impedance(
        fa, z, s, bool(nonnegative), int(max_iter), float(tol), float(resolution)
    )
    return Identification(dof=2 * fa.size - 3, f=fa, **out)


def identify(
    vnet: Any,
    vm: Any,
    circuit: Circuit,
    supply: Supply,
    f: Any,
    *,
    sigma_vnet: Any = None,
    sigma_vm: Any = None,
    nonnegative: bool = True,
    max_iter: int = 50,
    tol: float = 1e-10,
    resolution: float = 0.01,
) -> Identification:
    """Estimate ``Rs``, ``Ca``, ``Rp`` per window from multi-tone sensing phasors.

    Parameters
    ----------
    vnet, vm : array_like of complex, shape (n, K) or (K,)
        De-embedded phasors (V) of the sine generator and of the voltage across Rm, one
        column per tone (each tone demodulated by its own detector on a common phase
        reference per tone).
    circuit : Circuit
        Board (Rm, Ct); the transducer fields ``rs``/``rp`` are what is estimated.
    supply : Supply
        HV supply small-signal model.
    f : array_like of float, shape (K,)
        Tone frequencies, Hz.
    sigma_vnet, sigma_vm : float or array_like, optional
        Standard deviations of the complex phasor errors, V (``E|dV|^2 = sigma^2``; for
        white ADC noise of variance ``s^2`` per sample this is
        ``4 s^2 sum(w^2) / sum(w)^2``, see :mod:`selfsense.design`). Given both, the fit
        is weighted by the propagated ``Zt`` noise and the covariance is absolute.
    nonnegative, max_iter, tol, resolution
        As :func:`identify_impedance`.

    Returns
    -------
    Identification
        One fit per window.

    Raises
    ------
    SelfsenseError
        (a ValueError) invalid circuit, supply or frequencies.
    ValueError
        Shapes that do not match, or only one of ``sigma_vnet``/``sigma_vm``.

    Notes
    -----
    ``Zt`` of each tone comes from :func:`selfsense.solve_capacitance` (``"phasor"``) on the
    given network: after a fixture calibration (:mod:`selfsense.compensation`, one per tone
    frequency) pass the calibrated ``circuit``/``supply`` and the corrected ``vm``.
    Choose tones with an integer number of cycles per detector window so that they do not
    leak into each other's bins.
    """
    fa = as_array("f", f, np.float64).reshape(-1)
    a = as_array("vnet", vnet, np.complex128)
    b = as_array("vm", vm, np.complex128)
    a, b = np.broadcast_arrays(
        a.reshape(1, -1) if a.ndim == 1 else a, b.reshape(1, -1) if b.ndim == 1 else b
    )
    if a.ndim != 2 or a.shape[1] != fa.size:
        raise ShapeError(
            f"vnet and vm must be shaped (n, K) with K = {fa.size} tones, got {a.shape}",
            parameter="vnet",
        )
    if (sigma_vnet is None) != (sigma_vm is None):
        raise ParameterError(
            "give both sigma_vnet and sigma_vm, or neither",
            parameter="sigma_vnet" if sigma_vnet is None else "sigma_vm",
        )
    zt = np.empty(a.shape, dtype=np.complex128)
    sig = None if sigma_vm is None else np.empty(a.shape, dtype=np.float64)
    sn = None if sigma_vnet is None else np.broadcast_to(np.asarray(sigma_vnet, float), a.shape)
    sm = None if sigma_vm is None else np.broadcast_to(np.asarray(sigma_vm, float), a.shape)
    with np.errstate(invalid="ignore", divide="ignore"):
        for k, fk in enumerate(fa):
            zt[:, k] = transducer_impedance(a[:, k], b[:, k], circuit, supply, fk)
            if sig is not None and sn is not None and sm is not None:
                sig[:, k] = impedance_sigma(
                    a[:, k], b[:, k], circuit, supply, fk, sn[:, k], sm[:, k]
                )
    return identify_impedance(
        fa, zt, sig, nonnegative=nonnegative, max_iter=max_iter, tol=tol, resolution=resolution
    )
