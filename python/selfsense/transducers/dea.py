"""Circular dielectric elastomer actuator (seed Fig. 2a-b, Appendix A2).

Capacitance (seed eq. A2-23): an incompressible disc electrode stretched radially by
``lambda_r`` (relative to the prestretched state in which the electrodes were painted)
thins by ``lambda_r²``, so ``C = C0 lambda_r⁴`` with ``C0 = eps0 eps_r pi r0² / t0``.

Electromechanics: the active disc is an equibiaxially stretched Gent membrane
(neo-Hookean as ``gent_limit -> inf``) held by the prestress as an equibiaxial dead load,
the standard reduced model of a prestretched circular DEA (Suo, *Acta Mech. Solida Sin.*
2010; Koh et al. 2011). With stretch ``lam`` from the undeformed film (thickness ``H``,
``lam = prestretch * lambda_r``), the nominal stresses balance::

    s_el(lam) - s_pre - s_load = eps V² lam³ / H²,
    s_el(lam) = mu (lam - lam^-5) / (1 - (2 lam² + lam^-4 - 3) / Jm)

where the right side is the Maxwell stress ``eps (V/t)²`` with ``t = H / lam²`` turned into
a nominal in-plane stress, ``s_pre = s_el(prestretch)`` and ``s_load`` an optional extra
radial pull (``load`` in N, spread over the undeformed perimeter and thickness). The stable
branch ``lam(V)`` is followed up the voltage. A neo-Hookean membrane with this prestretch
loses stability (pull-in) at ≈ 5.8 kV; with the Gent stiffening of the defaults the curve
stays monotone, flattening near 7 kV, well above the seed's 0-4.4 kV. Where a drop exists
the model follows the running maximum of V²(lam), i.e. it snaps through to the stiffened
branch as a real membrane would (if it survives).

The ring-mounted membrane's passive annulus, which stiffens a real actuator, is not
modelled: the dead-load model is an upper bound on the strain for a given modulus; the
shear modulus is the knob to fit measured ``lambda_r(V)``.

Force: the electrostatic force the electrode exerts across its perimeter,
``F = eps V² 2 pi r / t``, which equals ``(V²/2) dC/dr`` at constant volume (the co-energy
derivative, checked in the tests). Dynamics: optional first-order viscoelastic lag
``viscous_time`` of the stretch behind its equilibrium (VHB is strongly viscoelastic).
"""

from __future__ import annotations

import bisect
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

__all__ = ["CircularDea", "CircularDeaParams", "DeaState"]

_GRID_N = 20001


@dataclass(frozen=True)
class CircularDeaParams:
    """Parameters of a circular DEA (SI units); defaults: the seed's VHB 4910 actuator.

    Parameters
    ----------
    relative_permittivity : float
        Of the elastomer (VHB 4910 ≈ 4.7).
    prestretch : float
        Equibiaxial prestretch before the electrodes are applied (seed: 2.2).
    electrode_diameter : float
        Electrode diameter in the prestretched state (m): 20 mm.
    thickness : float
        Undeformed film thickness (m): VHB 4910, 1 mm (0.207 mm after prestretch).
    shear_modulus : float
        Gent shear modulus (Pa); 45 kPa, an assumed value of the order used for VHB 4910
        in the literature: the knob to fit measured stretch.
    gent_limit : float
        Gent stiffening parameter ``Jm`` (assumed 120).
    viscous_time : float
        First-order viscoelastic lag of the stretch (s); 0 = quasi-static.
    max_step : float
        Longest internal step (s).
    """

    relative_permittivity: float = 4.7
    prestretch: float = 2.2
    electrode_diameter: float = 20e-3
    thickness: float = 1e-3
    shear_modulus: float = 45e3
    gent_limit: float = 120.0
    viscous_time: float = 0.0
    max_step: float = 1e-3

    def __post_init__(self) -> None:
        validate_params(self, allow_zero=("viscous_time",))
        if self.prestretch < 1.0:
            raise ParameterError(
                "CircularDeaParams.prestretch must be >= 1",
                parameter="prestretch",
                value=self.prestretch,
            )
        if 2 * self.prestretch**2 + self.prestretch**-4 - 3 >= self.gent_limit:
            raise ParameterError(
                "CircularDeaParams.gent_limit is below the prestretch's first invariant",
                parameter="gent_limit",
                value=self.gent_limit,
            )


class DeaState(NamedTuple):
    """Dynamic state of a DEA.

    Parameters
    ----------
    stretch : float
        Radial stretch from the undeformed film (dimensionless).
    """

    stretch: float


class _Branch(NamedTuple):
    lam: np.ndarray  # stretch grid
    env: np.ndarray  # running maximum of V²(lam): the stable path under rising voltage
    env_list: list[float]
    lam_list: list[float]
    pull_in: float  # V at the first loss of stability (inf if none)


class CircularDea(Transducer):
    """Circular DEA on an equibiaxial Gent membrane.

    Parameters
    ----------
    params : CircularDeaParams, optional
        Defaults: the seed's VHB 4910 actuator (prestretch 2.2, 20 mm electrodes).

    Notes
    -----
    ``load`` is an optional extra radial pull (N) on the active disc; 0 for the seed.
    ``displacement`` is the radial displacement of the electrode's edge (m).

    Examples
    --------
    >>> from selfsense.transducers import CircularDea
    >>> dea = CircularDea()
    >>> round(dea.c0 * 1e12, 1)   # pF
    63.3
    """

    load_kind = "force"

    def __init__(self, params: CircularDeaParams | None = None) -> None:
        self.p = params if params is not None else CircularDeaParams()
        p = self.p
        self.max_step = float(p.max_step)
        self._eps = EPSILON_0 * p.relative_permittivity
        self.r0 = 0.5 * p.electrode_diameter
        self.t0 = p.thickness / p.prestretch**2
        #: Capacitance in the prestretched state with no voltage (F).
        self.c0 = self._eps * math.pi * self.r0**2 / self.t0
        self._r_undeformed = self.r0 / p.prestretch
        self._s_pre = float(self.nominal_stress(p.prestretch))
        self._branches: dict[float, _Branch] = {}

    # mechanics -------------------------------------------------------------------
    def nominal_stress(self, stretch: Any) -> np.ndarray:
        """Equibiaxial Gent nominal stress (Pa) at ``stretch`` from the undeformed film."""
        lam = np.asarray(stretch, dtype=float)
        p = self.p
        i1 = 2.0 * lam**2 + lam**-4 - 3.0
        return p.shear_modulus * (lam - lam**-5) / (1.0 - i1 / p.gent_limit)

    def _s_load(self, load: float) -> float:
        return load / (2.0 * math.pi * self._r_undeformed * self.p.thickness)

    def _v2_of(self, lam: np.ndarray, load: float) -> np.ndarray:
        h = self.p.thickness
        return (
            h
            * h
            * (self.nominal_stress(lam) - self._s_pre - self._s_load(load))
            / (self._eps * lam**3)
        )

    def _branch(self, load: float) -> _Branch:
        key = float(load)
        br = self._branches.get(key)
        if br is not None:
            return br
        if self._s_pre + self._s_load(key) <= 0:
            raise ParameterError(
                "load must not cancel the prestress (membrane would go slack)",
                parameter="load",
                value=key,
            )
        p = self.p
        lam_lim = math.sqrt(0.5 * (p.gent_limit + 3.0))
        for _ in range(5):  # Gent limit: 2 lam² + lam^-4 - 3 = Jm
            lam_lim = math.sqrt(0.5 * (p.gent_limit + 3.0 - lam_lim**-4))
        # rest stretch at V = 0: s_el(lam) = s_pre + s_load (bisection)
        lo, hi = 1.0 + 1e-12, lam_lim * (1 - 1e-9)
        target = self._s_pre + self._s_load(key)
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if float(self.nominal_stress(mid)) < target:
                lo = mid
            else:
                hi = mid
        lam_rest = 0.5 * (lo + hi)
        # denser grid near the rest stretch, where the seed's voltages act
        u = np.linspace(0.0, 1.0, _GRID_N)
        lam = lam_rest + (lam_lim * (1 - 1e-6) - lam_rest) * u**2
        v2 = np.maximum(self._v2_of(lam, key), 0.0)
        v2[0] = 0.0
        env = np.maximum.accumulate(v2)
        dv = np.diff(v2)
        first_drop = np.argmax(dv < 0) if np.any(dv < 0) else -1
        pull_in = math.sqrt(v2[first_drop]) if first_drop >= 0 else math.inf
        br = _Branch(lam, env, env.tolist(), lam.tolist(), pull_in)
        if len(self._branches) > 64:
            self._branches.clear()
        self._branches[key] = br
        return br

    def pull_in_voltage(self, load: float = 0.0) -> float:
        """Voltage (V) at which the stable branch ends (electromechanical instability)."""
        return self._branch(load).pull_in

    def _stretch_eq(self, v2: np.ndarray, load: float) -> np.ndarray:
        br = self._branch(load)
        idx = np.searchsorted(br.env, v2, side="left")
        idx = np.clip(idx, 1, br.lam.size - 1)
        e0, e1 = br.env[idx - 1], br.env[idx]
        with np.errstate(divide="ignore", invalid="ignore"):
            frac = np.where(e1 > e0, (v2 - e0) / (e1 - e0), 1.0)
        lam = br.lam[idx - 1] + np.clip(frac, 0.0, 1.0) * (br.lam[idx] - br.lam[idx - 1])
        # two Newton steps on the exact balance (only where the branch is rising)
        for _ in range(2):
            d = 1e-7 * lam
            g = self._v2_of(lam, load) - v2
            dg = (self._v2_of(lam + d, load) - self._v2_of(lam - d, load)) / (2 * d)
            ok = dg > 0
            lam = np.where(ok, lam - np.where(ok, g / np.where(ok, dg, 1.0), 0.0), lam)
        return np.where(v2 <= 0, br.lam[0], lam)

    def radial_stretch(self, v: Any, load: Any = 0.0) -> np.ndarray:
        """Quasi-static radial stretch ``lambda_r`` relative to the prestretched state."""
        va = _as_float_array("v", v)
        la = _as_float_array("load", load)
        v2, la = np.broadcast_arrays(va * va, la)
        out = np.empty(v2.shape)
        for lv in np.unique(la):
            m = la == lv
            out[m] = self._stretch_eq(v2[m], float(lv))
        return out / self.p.prestretch

    def capacitance_from_stretch(self, radial_stretch: Any) -> np.ndarray:
        """``C = C0 lambda_r⁴`` (F) (seed eq. A2-23)."""
        lr = _as_float_array("radial_stretch", radial_stretch)
        return self.c0 * lr**4

    def quasi_static(self, v: Any, load: Any = 0.0) -> QuasiStatic:
        """Quasi-static DEA response at voltage ``v`` (V) and extra radial pull ``load`` (N).

        Returns
        -------
        QuasiStatic
            ``capacitance`` ``C0 lambda_r⁴`` (F); ``displacement`` of the electrode edge
            ``r0 (lambda_r - 1)`` (m); ``force``: electrostatic force across the electrode
            perimeter ``eps V² 2 pi r / t`` (N).
        """
        va = np.asarray(_as_float_array("v", v))
        lr = self.radial_stretch(va, load)
        r = self.r0 * lr
        t = self.t0 / lr**2
        f = self._eps * np.broadcast_to(va, lr.shape) ** 2 * 2.0 * math.pi * r / t
        return QuasiStatic(self.c0 * lr**4, r - self.r0, f)

    # dynamics ----------------------------------------------------------------------
    def initial_state(self, v: float = 0.0, load: float = 0.0) -> DeaState:
        """Rest state at a held voltage ``v`` (V)."""
        return DeaState(float(self.radial_stretch(v, load)) * self.p.prestretch)

    def _advance(
        self, state: DeaState, v_mean: float, v2_mean: float, load: float, h: float
    ) -> DeaState:
        br = self._branch(load)
        i = bisect.bisect_left(br.env_list, v2_mean)
        if i <= 0:
            lam_eq = br.lam_list[0]
        elif i >= len(br.env_list):
            lam_eq = br.lam_list[-1]
        else:
            e0, e1 = br.env_list[i - 1], br.env_list[i]
            f = (v2_mean - e0) / (e1 - e0) if e1 > e0 else 1.0
            lam_eq = br.lam_list[i - 1] + f * (br.lam_list[i] - br.lam_list[i - 1])
        tau = self.p.viscous_time
        lam = state.stretch
        lam = lam_eq + (lam - lam_eq) * math.exp(-h / tau) if tau > 0 else lam_eq
        return DeaState(lam)

    def state_force(self, state: DeaState, v: float) -> float:
        """Electrostatic force (N) across the electrode perimeter in ``state`` at ``v`` (V)."""
        lr = state.stretch / self.p.prestretch
        return self._eps * float(v) ** 2 * 2.0 * math.pi * self.r0 * lr / (self.t0 / lr**2)

    def _observe(self, state: DeaState) -> tuple[float, float]:
        lr = state.stretch / self.p.prestretch
        return self.c0 * lr**4, self.r0 * (lr - 1.0)
