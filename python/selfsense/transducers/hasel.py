"""Peano-HASEL actuator: the quasi-static zipping model of Kellaris et al. with dynamics.

Geometry (Kellaris, Gopaluni Venkata, Smith, Mitchell, Keplinger, *Sci. Robot.* 3,
eaar3276, 2018, quasi-static model): each pouch is a strip of inextensible film of length
``L`` (along the actuation axis) and width ``w``, sealed at both ends, with an electrode on
both faces over a length ``Le`` from one seal. Zipping closes the electrodes from the seal
over a length ``x``; the rest of the film, of length ``l = L - x`` per face, bounds the
liquid, whose cross-section (plane strain) is a lens between two circular arcs of half
angle ``alpha`` and radius ``R = l / (2 alpha)``::

    lens area    A = l² g(alpha),   g = (alpha - sin alpha cos alpha) / (2 alpha²)
    pouch length h = x + l sin(alpha) / alpha

The liquid is incompressible and the film inextensible, so ``A = V_liquid / w_pouch`` is
constant: ``alpha`` alone fixes the state (``alpha0`` unzipped, up to ``pi/2``, a circle, or
until the zipping front reaches the electrode's end). The zipped part is a parallel-plate
capacitor through the two films, ``C_zip = eps0 eps_f w_e x / (2 t)`` per pouch.

Force (energy method). At constant voltage the load does work ``F dh`` against the
co-energy ``W* = C V² / 2``; with no other stored energy (inextensible film,
incompressible liquid: the pressure is a Lagrange multiplier) ``F = (V²/2) dC/dx / (-dh/dx)``
along the constant-volume path. Working this out with ``dalpha/dl = -2 g / (l g')``::

    -dh/dx = 1 - sin(a)/a + 2 g s'/g' = (1 - cos a) / cos a,   s = sin(a)/a

so ``F = eps0 eps_f w_e V² / (4 t) * cos(alpha) / (1 - cos(alpha))`` per pouch (pouches in
series carry the same force). This is the force formula usually quoted for HASELs, **confirmed**, with
``t`` the thickness of *one* film (the dielectric between the electrodes is ``2 t``),
``eps_f`` the film's permittivity and ``w_e`` the electrode width. It diverges as
``alpha -> 0``; the finite blocking force is its value at ``alpha0`` (zero strain: the
pouch cannot lengthen beyond the unzipped lens), and it falls to zero at ``alpha = pi/2``
(the circular cross-section, "full zipping" for the seed's fill) or drops to zero when the
front passes the electrode's end (dC/dx = 0 beyond it). The tests check the closed form
against finite differences of ``C V²/2`` along a path found by independent root-finding.

Sensed capacitance. The seed measures the whole capacitance, which also includes the
electroded part of the lens not yet zipped: films in series with a liquid gap
``d(u) = 2 R (cos(alpha - u/R) - cos alpha)`` at arc distance ``u`` from the front,
``C_open = eps0 w_e ∫ du / (2t/eps_f + d(u)/eps_l)``. It is the whole capacitance when
unzipped (≈ 9.6 pF per seed pouch) and 1-6 % of it once zipping has started, so it is
kept (``include_unzipped``). By default the energy balance uses the same whole
capacitance (``unzipped_in_force``): zipping a length ``dx`` then also removes the
far end of the open strip, so the force is ≈ 2 % below Kellaris's closed form mid-stroke
(≈ 6-8 % for the folded HASEL) and falls smoothly to zero when the front reaches the
electrode's end. ``unzipped_in_force=False`` reproduces the closed form exactly.

Dynamics (phenomenological, documented in ``docs/transducers.md``): an overdamped
force balance at the actuator's output, ``b dy/dt = F_es(alpha, V_eff) - F_load`` with a
larger damping ``b`` while relaxing (viscous return flow) than while activating
(electrostatic zipping), and a hydraulic lag ``tau_h`` between the zipping (which sets the
capacitance at once) and the displacement at the load, a first-order lag of phase
``atan(2 pi f tau_h)`` that grows with drive frequency (seed Fig. 3i: the capacitance leads
the measured displacement above 1 Hz). Optional charge retention: a retained voltage
``v_r`` follows ``kappa v`` with time constant ``tau_r`` and the electrostatics see
``V_eff = v - v_r`` (seed Fig. 5: full relaxation near 1 kV, slight reactivation at 0 kV).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from selfsense.errors import ParameterError
from selfsense.transducers.base import (
    EPSILON_0,
    QuasiStatic,
    Transducer,
    _as_float_array,
    validate_params,
)

__all__ = ["HaselState", "PeanoHasel", "PeanoHaselParams"]

_HALF_PI = 0.5 * math.pi
_GL_X, _GL_W = np.polynomial.legendre.leggauss(32)
_TABLE_N = 8193


# ---------------------------------------------------------------------------- geometry
def lens_area_factor(alpha: Any, xp: Any = np) -> Any:
    """``g(alpha) = A / l²`` of a lens between two circular arcs of film length ``l``."""
    return (alpha - xp.sin(alpha) * xp.cos(alpha)) / (2.0 * alpha * alpha)


def lens_area_factor_derivative(alpha: Any, xp: Any = np) -> Any:
    """``dg/dalpha = cos(alpha) (sin(alpha) - alpha cos(alpha)) / alpha³``."""
    c = xp.cos(alpha)
    return c * (xp.sin(alpha) - alpha * c) / alpha**3


def _alpha_for_area_factor(target: float | np.ndarray) -> np.ndarray:
    """Solve ``g(alpha) = target`` on (0, pi/2] (g increases monotonically)."""
    target = np.asarray(target, dtype=float)
    lo = np.full(target.shape, 1e-9)
    hi = np.full(target.shape, _HALF_PI)
    for _ in range(64):
        mid = 0.5 * (lo + hi)
        below = lens_area_factor(mid) < target
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    return 0.5 * (lo + hi)


def open_gap_integral(
    alpha: Any, ell: Any, u_max: Any, film_term: float, eps_liquid: float
) -> np.ndarray:
    """``∫_0^u_max du / (film_term + d(u)/eps_liquid)`` over the open electroded film (m).

    ``d(u) = 2 R (cos(alpha - u/R) - cos alpha)``, ``R = ell / (2 alpha)``. The substitution
    ``u = u_c (exp(eta) - 1)`` with ``u_c = film_term eps_liquid / (2 sin alpha)`` makes the
    integrand smooth near the zipping front, where ``d(u) ≈ 2 u sin alpha``; 32-point
    Gauss-Legendre in ``eta`` then agrees with adaptive quadrature to < 1e-8 (tested).
    """
    alpha, ell, u_max = np.broadcast_arrays(
        *(np.asarray(a, dtype=float) for a in (alpha, ell, u_max))
    )
    u_max = np.maximum(u_max, 0.0)
    r = ell / (2.0 * alpha)
    uc = film_term * eps_liquid / (2.0 * np.sin(alpha))
    eta_max = np.log1p(u_max / uc)
    eta = 0.5 * eta_max[..., None] * (_GL_X + 1.0)
    u = uc[..., None] * np.expm1(eta)
    gap = (
        2.0
        * r[..., None]
        * (np.cos(alpha[..., None] - u / r[..., None]) - np.cos(alpha)[..., None])
    )
    integrand = uc[..., None] * np.exp(eta) / (film_term + np.maximum(gap, 0.0) / eps_liquid)
    return 0.5 * eta_max * np.sum(integrand * _GL_W, axis=-1)


# ---------------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class PeanoHaselParams:
    """Parameters of a Peano-HASEL actuator (SI units); defaults: the seed's actuator.

    Parameters
    ----------
    n_pouches : int
        Pouches in series (seed: 8).
    pouch_length : float
        Film length of a pouch along the actuation axis (m); seed 16 mm.
    pouch_width : float
        Pouch width across the actuation axis (m), for the liquid's cross-section; 51 mm.
    electrode_length : float
        Electroded length from the zipping seal (m): half the pouch less the 1 mm seal
        margin, 7 mm.
    electrode_width : float
        Electrode width (m): full width less two 1 mm margins, 49 mm.
    film_thickness : float
        Thickness of one film (m): 12 µm Mylar 850H; the electrodes are 2 films apart.
    film_permittivity : float
        Relative permittivity of the film (Mylar/PET ≈ 3.2).
    liquid_permittivity : float
        Relative permittivity of the liquid (Envirotemp FR3 ≈ 3.1).
    liquid_volume : float
        Liquid per pouch (m³): 1.85 mL.
    damping_activation : float
        Output damping while contracting (N·s/m).
    damping_relaxation : float
        Output damping while relaxing (N·s/m): viscous return flow, larger.
    hydraulic_lag : float
        Lag between zipping (capacitance) and displacement (s); 0 disables.
    retention_gain : float
        Charge retention: retained voltage tends to ``retention_gain * v``; 0 disables.
    retention_time : float
        Time constant of the retained voltage (s).
    parasitic_capacitance : float
        Fixed capacitance in parallel (leads, fringing) (F); 0 by default.
    include_unzipped : bool
        Add the open electroded gap's series capacitance to the sensed capacitance.
    unzipped_in_force : bool
        Use that whole capacitance in the energy balance too (self-consistent; ≈ 2 % less
        force mid-stroke, and the force then vanishes smoothly at the electrode's end).
        ``False`` (or ``include_unzipped=False``) gives Kellaris's closed form exactly.
    max_step : float
        Longest internal mechanical step (s).
    """

    n_pouches: int = 8
    pouch_length: float = 16e-3
    pouch_width: float = 51e-3
    electrode_length: float = 7e-3
    electrode_width: float = 49e-3
    film_thickness: float = 12e-6
    film_permittivity: float = 3.2
    liquid_permittivity: float = 3.1
    liquid_volume: float = 1.85e-6
    damping_activation: float = 3.0
    damping_relaxation: float = 20.0
    hydraulic_lag: float = 0.015
    retention_gain: float = 0.0
    retention_time: float = 60.0
    parasitic_capacitance: float = 0.0
    include_unzipped: bool = True
    unzipped_in_force: bool = True
    max_step: float = 2e-4

    def __post_init__(self) -> None:
        check_pouch_params(self)
        area = self.liquid_volume / self.pouch_width
        if area >= self.pouch_length**2 / math.pi:
            raise ParameterError(
                "PeanoHaselParams.liquid_volume does not fit: a pouch holds at most "
                f"{self.pouch_length**2 / math.pi * self.pouch_width:.4g} m³ (circular cross-section)",
                parameter="liquid_volume",
                value=self.liquid_volume,
            )


def check_pouch_params(p: Any) -> None:
    """The checks every HASEL pouch parameter set shares (fields validated, the electrode
    shorter than the pouch, retention gain below 1); errors name the class and field."""
    name = type(p).__name__
    validate_params(p, allow_zero=("hydraulic_lag", "retention_gain", "parasitic_capacitance"))
    if p.electrode_length >= p.pouch_length:
        raise ParameterError(
            f"{name}.electrode_length must be shorter than pouch_length",
            parameter="electrode_length",
            value=p.electrode_length,
        )
    if p.retention_gain >= 1.0:
        raise ParameterError(
            f"{name}.retention_gain must be < 1", parameter="retention_gain", value=p.retention_gain
        )


class HaselState(NamedTuple):
    """Dynamic state of a HASEL model.

    Attributes
    ----------
    alpha : float
        Half angle of the lens arcs (rad); fixes zipping and capacitance.
    displacement : float
        Displacement at the load (m), lagging the zipping by ``hydraulic_lag``.
    v_retained : float
        Retained (space-charge) voltage (V).
    """

    alpha: float
    displacement: float
    v_retained: float


# ---------------------------------------------------------------------------- common engine
class _ZippingHasel(Transducer):
    """Shared engine of the zipping HASEL models: state = lens half angle alpha.

    Subclasses set ``_n`` (pouches), ``_lenses`` (lenses per pouch), ``_ell0`` (film length
    of one lens when unzipped), ``_ue`` (electrode length per lens from the zipping origin),
    ``_area`` (lens cross-section) and implement ``_output(ell, dell, alpha, xp)`` returning
    (total output displacement, its derivative in alpha).
    """

    p: Any
    _n: int
    _lenses: int
    _ell0: float
    _ue: float
    _area: float

    def _setup(self) -> None:
        p = self.p
        self.max_step = float(p.max_step)
        self._film_term = 2.0 * p.film_thickness / p.film_permittivity
        # zipped capacitance per unit zipped length, whole actuator (F/m)
        self._kc = (
            self._n
            * self._lenses
            * EPSILON_0
            * p.film_permittivity
            * p.electrode_width
            / (2.0 * p.film_thickness)
        )
        self.alpha0 = float(_alpha_for_area_factor(self._area / self._ell0**2))
        ell_circle = math.sqrt(self._area / lens_area_factor(_HALF_PI, math))
        if self._ell0 - ell_circle <= self._ue:
            self.alpha_max = _HALF_PI
            self.limit = "circular cross-section"
        else:
            self.alpha_max = float(
                _alpha_for_area_factor(self._area / (self._ell0 - self._ue) ** 2)
            )
            self.limit = "electrode end"
        # tables on a uniform alpha grid (scalar stepping loop; self-consistent force)
        self._full = False
        a = np.linspace(self.alpha0, self.alpha_max, _TABLE_N)
        ell, x, out, dout, phi = self._geometry(a)
        c = self._sensed(a)
        if p.include_unzipped and p.unzipped_in_force:
            # energy method on the whole (sensed) capacitance: phi = (1/2) dC/dalpha / dout
            phi = 0.5 * np.gradient(c - p.parasitic_capacitance, a, edge_order=2) / dout
            phi[-1] = 0.0  # at alpha_max: pi/2, or the open strip has vanished (dC/dx -> 0)
            phi = np.maximum(phi, 0.0)
            self._full = True
        self._tab_alpha = a
        self._tab_phi_arr = phi
        self._tab_da = (self.alpha_max - self.alpha0) / (_TABLE_N - 1)
        self._tab_out = out.tolist()
        self._tab_dout = dout.tolist()
        self._tab_phi = phi.tolist()
        self._tab_c = c.tolist()

    # geometry on alpha (numpy or math) ---------------------------------------
    _full = False

    def _geometry(self, alpha: Any, xp: Any = np) -> tuple[Any, Any, Any, Any, Any]:
        """(film length l, zipped length x, output, d output/d alpha, force factor phi).

        ``phi = F / V²`` is the closed form of the zipped capacitance alone, or, with
        ``unzipped_in_force``, interpolated from the table of the whole capacitance's
        energy-method force.
        """
        g = lens_area_factor(alpha, xp)
        dg = lens_area_factor_derivative(alpha, xp)
        ell = xp.sqrt(self._area / g)
        dell = -ell * dg / (2.0 * g)
        x = self._ell0 - ell
        out, dout = self._output(ell, dell, alpha, xp)
        out = np.maximum(out, 0.0)  # rounding at alpha0
        if self._full:
            phi = np.interp(alpha, self._tab_alpha, self._tab_phi_arr)
        else:
            # phi = F / V² = (1/2) dC/dalpha / (d out / d alpha), with dC = kc dx = -kc dell
            with np.errstate(divide="ignore", invalid="ignore"):
                phi = 0.5 * self._kc * (-dell) / dout
        return ell, x, out, dout, phi

    def _output(
        self, ell: Any, dell: Any, alpha: Any, xp: Any
    ) -> tuple[Any, Any]:  # pragma: no cover
        raise NotImplementedError

    def _sensed(self, alpha: np.ndarray) -> np.ndarray:
        """Sensed capacitance (F) of the whole actuator at lens angle alpha."""
        p = self.p
        ell, x, *_ = self._geometry(alpha)
        c = self._kc * x
        if p.include_unzipped:
            per_lens = (
                EPSILON_0
                * p.electrode_width
                * open_gap_integral(
                    alpha, ell, self._ue - x, self._film_term, p.liquid_permittivity
                )
            )
            c = c + self._n * self._lenses * per_lens
        return c + p.parasitic_capacitance

    # public geometry -----------------------------------------------------------
    def zipped_length(self, alpha: Any) -> np.ndarray:
        """Zipped length per lens (m) at lens half angle ``alpha`` (rad)."""
        return self._geometry(np.asarray(alpha, dtype=float))[1]

    def displacement_at(self, alpha: Any) -> np.ndarray:
        """Output displacement (m) at lens half angle ``alpha`` (rad)."""
        return self._geometry(np.asarray(alpha, dtype=float))[2]

    def capacitance_at(self, alpha: Any) -> np.ndarray:
        """Sensed capacitance (F) at lens half angle ``alpha`` (rad)."""
        return self._sensed(np.clip(np.asarray(alpha, dtype=float), self.alpha0, self.alpha_max))

    def force_factor(self, alpha: Any) -> np.ndarray:
        """Electrostatic force per volt squared, ``F / V²`` (N/V²), at ``alpha`` (rad)."""
        return self._geometry(np.asarray(alpha, dtype=float))[4]

    @property
    def stroke(self) -> float:
        """Largest displacement (m): at ``alpha_max`` (full zipping)."""
        return float(self._geometry(self.alpha_max)[2])

    def alpha_for_displacement(self, displacement: Any) -> np.ndarray:
        """Invert the geometry: lens half angle (rad) for an output displacement (m)."""
        d = _as_float_array("displacement", displacement)
        if np.any(d < 0) or np.any(d > self.stroke * (1 + 1e-12)):
            raise ParameterError(
                f"displacement must lie in [0, {self.stroke:.6g}] m",
                parameter="displacement",
                index=int(np.flatnonzero((d < 0) | (d > self.stroke * (1 + 1e-12)))[0]),
            )
        lo = np.full(d.shape, self.alpha0)
        hi = np.full(d.shape, self.alpha_max)
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            below = self._geometry(mid)[2] < d
            lo = np.where(below, mid, lo)
            hi = np.where(below, hi, mid)
        return 0.5 * (lo + hi)

    # quasi-static ----------------------------------------------------------------
    def _alpha_eq(self, v2: np.ndarray, load: np.ndarray) -> np.ndarray:
        """Equilibrium lens angle for squared effective voltage and load (vectorised)."""
        lo = np.full(v2.shape, self.alpha0)
        hi = np.full(v2.shape, self.alpha_max)
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            strong = self._geometry(mid)[4] * v2 > load
            lo = np.where(strong, mid, lo)
            hi = np.where(strong, hi, mid)
        a = 0.5 * (lo + hi)
        a = np.where(v2 * self._geometry(np.full(v2.shape, self.alpha0))[4] <= load, self.alpha0, a)
        return np.where((load <= 0) & (v2 > 0), self.alpha_max, a)

    def _inputs(self, v: Any, load: Any, v_retained: Any = 0.0) -> tuple[np.ndarray, np.ndarray]:
        va = _as_float_array("v", v)
        la = _as_float_array("load", load)
        if np.any(la < 0):
            raise ParameterError(
                "load must be non-negative (N): HASEL loads oppose the stroke",
                parameter="load",
                index=int(np.flatnonzero(la < 0)[0]),
            )
        veff = va - _as_float_array("v_retained", v_retained)
        v2, la = np.broadcast_arrays(veff * veff, la)
        return v2.astype(float), la.astype(float)

    def equilibrium_alpha(self, v: Any, load: Any = 0.0, v_retained: Any = 0.0) -> np.ndarray:
        """Quasi-static lens half angle (rad) at voltage ``v`` (V) and ``load`` (N)."""
        v2, la = self._inputs(v, load, v_retained)
        return self._alpha_eq(v2, la)

    def quasi_static(self, v: Any, load: Any = 0.0, v_retained: Any = 0.0) -> QuasiStatic:
        """Quasi-static state at voltage ``v`` (V) under ``load`` (N).

        Parameters
        ----------
        v : array_like
            Applied voltage (V).
        load : array_like
            Load opposing the stroke (N), ≥ 0.
        v_retained : array_like
            Retained voltage (V) from charge retention; default 0 (a fresh actuator).

        Returns
        -------
        QuasiStatic
            ``capacitance`` (F); ``displacement`` (m, from the unzipped, fully extended
            state); ``force`` (N): the electrostatic force the actuator develops in that
            state, which equals ``load`` inside the stroke, the blocking force when the
            load is too large to lift (zero strain), and 0 with no load at full zipping.
        """
        v2, la = self._inputs(v, load, v_retained)
        a = self._alpha_eq(v2, la)
        _, _, out, _, phi = self._geometry(a)
        f = np.minimum(la, np.nan_to_num(phi) * v2)
        return QuasiStatic(self._sensed(a), out, f)

    def blocking_force(self, v: Any) -> np.ndarray:
        """Force (N) at zero strain (unzipped lens) at voltage ``v`` (V)."""
        va = _as_float_array("v", v)
        return float(self._geometry(self.alpha0)[4]) * va * va

    def force_stroke(self, v: Any, displacement: Any) -> np.ndarray:
        """Isometric force-stroke curve: electrostatic force (N) at a held displacement (m).

        Equals :meth:`blocking_force` at zero displacement and 0 at the full stroke.
        """
        va = _as_float_array("v", v)
        a = self.alpha_for_displacement(displacement)
        phi = self._geometry(a)[4]
        phi = np.where(a >= self.alpha_max * (1 - 1e-12), 0.0, phi)
        return np.nan_to_num(phi) * va * va

    def voltage_for_displacement(self, displacement: Any, load: Any = 0.0) -> np.ndarray:
        """Voltage (V, ≥ 0) that holds ``displacement`` (m) quasi-statically under ``load`` (N).

        Closed form once the geometry is inverted: ``V = sqrt(load / phi(alpha))``. At zero
        displacement it returns the activation (blocking) voltage.
        """
        la = _as_float_array("load", load)
        a = self.alpha_for_displacement(displacement)
        phi = self._geometry(a)[4]
        return np.sqrt(la / phi)

    # dynamics ----------------------------------------------------------------------
    def initial_state(
        self, v: float = 0.0, load: float = 0.0, v_retained: float | None = None
    ) -> HaselState:
        """Rest state under a held ``v`` (V) and ``load`` (N).

        ``v_retained`` defaults to its steady state ``retention_gain * v``.
        """
        vr = self.p.retention_gain * float(v) if v_retained is None else float(v_retained)
        a = float(self.equilibrium_alpha(v, load, vr))
        return HaselState(a, float(self._geometry(a)[2]), vr)

    def _lookup(self, alpha: float) -> tuple[float, float, float, float]:
        """(output, d output/d alpha, phi, d phi/d alpha) from the tables (scalar)."""
        s = (alpha - self.alpha0) / self._tab_da
        i = int(s)
        if i >= _TABLE_N - 1:
            i = _TABLE_N - 2
        elif i < 0:
            i = 0
        f = s - i
        to, td, tp = self._tab_out, self._tab_dout, self._tab_phi
        out = to[i] + f * (to[i + 1] - to[i])
        dout = td[i] + f * (td[i + 1] - td[i])
        dphi = (tp[i + 1] - tp[i]) / self._tab_da
        phi = tp[i] + f * (tp[i + 1] - tp[i])
        return out, dout, phi, dphi

    def _load_at(self, load: float, out: float) -> tuple[float, float]:
        """External force on the actuator (N) and its derivative in output (N/m)."""
        return load, 0.0

    def _advance(
        self, state: HaselState, v_mean: float, v2_mean: float, load: float, h: float
    ) -> HaselState:
        p = self.p
        a, y, vr = state
        veff2 = v2_mean - 2.0 * vr * v_mean + vr * vr
        if veff2 < 0.0:
            veff2 = 0.0
        out, dout, phi, dphi = self._lookup(a)
        f_load, df_load = self._load_at(load, out)
        net = phi * veff2 - f_load
        b = p.damping_activation if net > 0.0 else p.damping_relaxation
        rate = net / (b * dout)
        # linearised implicit Euler (the actuator stiffness can be large near alpha0)
        jac = (dphi * veff2 - df_load * dout) / (b * dout)
        a_new = a + h * rate / (1.0 - h * jac) if jac < 0.0 else a + h * rate
        if a_new < self.alpha0:
            a_new = self.alpha0
        elif a_new > self.alpha_max:
            a_new = self.alpha_max
        out_new = self._lookup(a_new)[0]
        tau = p.hydraulic_lag
        y_new = out_new + (y - out_new) * math.exp(-h / tau) if tau > 0.0 else out_new
        if p.retention_gain > 0.0:
            vr = vr + (p.retention_gain * v_mean - vr) * (1.0 - math.exp(-h / p.retention_time))
        return HaselState(a_new, y_new, vr)

    def _c_lookup(self, alpha: float) -> float:
        s = (alpha - self.alpha0) / self._tab_da
        i = min(max(int(s), 0), _TABLE_N - 2)
        f = s - i
        tc = self._tab_c
        return tc[i] + f * (tc[i + 1] - tc[i])

    def _observe(self, state: HaselState) -> tuple[float, float]:
        return self._c_lookup(state.alpha), state.displacement

    def state_force(self, state: HaselState, v: float) -> float:
        """Electrostatic force (N) the actuator develops in ``state`` at voltage ``v`` (V)."""
        veff = float(v) - state.v_retained
        return self._lookup(state.alpha)[2] * veff * veff


class PeanoHasel(_ZippingHasel):
    """Peano-HASEL actuator (linear contraction), seed Fig. 3a / Appendix A4.

    Parameters
    ----------
    params : PeanoHaselParams, optional
        Defaults to the seed's 8-pouch actuator.

    Notes
    -----
    ``load`` is the tensile load on the actuator in newtons (200 g in seed Fig. 3:
    ``weight(0.2)``); ``displacement`` is the contraction from the unzipped state. See the
    module docstring for the model and its force formula.

    Examples
    --------
    >>> from selfsense.transducers import PeanoHasel, weight
    >>> act = PeanoHasel()
    >>> qs = act.quasi_static(6000.0, weight(0.2))
    >>> 5e-3 < float(qs.displacement) < 15e-3
    True
    """

    load_kind = "force"

    def __init__(self, params: PeanoHaselParams | None = None) -> None:
        self.p = params if params is not None else PeanoHaselParams()
        p = self.p
        self._n = p.n_pouches
        self._lenses = 1
        self._ell0 = p.pouch_length
        self._ue = p.electrode_length
        self._area = p.liquid_volume / p.pouch_width
        a0 = float(_alpha_for_area_factor(self._area / self._ell0**2))
        self._h0 = self._ell0 * math.sin(a0) / a0  # unzipped pouch length (m)
        self._setup()

    def _output(self, ell: Any, dell: Any, alpha: Any, xp: Any) -> tuple[Any, Any]:
        s = xp.sin(alpha) / alpha
        ds = (alpha * xp.cos(alpha) - xp.sin(alpha)) / (alpha * alpha)
        h = (self._ell0 - ell) + ell * s
        dh = dell * (s - 1.0) + ell * ds
        return self._n * (self._h0 - h), -self._n * dh

    def kellaris_force(self, v: Any, alpha: Any) -> np.ndarray:
        """Closed-form force (N): ``eps0 eps_f w_e V² / (4 t) * cos a / (1 - cos a)``."""
        p = self.p
        va = _as_float_array("v", v)
        c = np.cos(_as_float_array("alpha", alpha))
        return (
            EPSILON_0
            * p.film_permittivity
            * p.electrode_width
            * va
            * va
            / (4.0 * p.film_thickness)
            * c
            / (1.0 - c)
        )

    def _alpha_eq(self, v2: np.ndarray, load: np.ndarray) -> np.ndarray:
        if self._full:
            return super()._alpha_eq(v2, load)
        # closed form: cos(alpha) = k / (1 + k), k = 4 t F / (eps0 eps_f w_e V²)
        p = self.p
        pref = EPSILON_0 * p.film_permittivity * p.electrode_width / (4.0 * p.film_thickness) * v2
        with np.errstate(divide="ignore", invalid="ignore"):
            k = np.where(pref > 0, load / np.where(pref > 0, pref, 1.0), np.inf)
            a = np.where(np.isinf(k), self.alpha0, np.arccos(np.clip(k / (1.0 + k), -1.0, 1.0)))
        a = np.where((load <= 0) & (v2 > 0), self.alpha_max, a)
        return np.clip(a, self.alpha0, self.alpha_max)
