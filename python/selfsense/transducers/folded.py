"""Folded (stacked, expanding) HASEL: the Peano zipping model turned on its side.

Seed Appendix A4 / Fig. 3b, after Mitchell et al. (*Adv. Intell. Syst.* 2019): 11 square
pouches (30 × 30 mm, two 20 µm polyester films, 0.76 mL of FR3 each), electrodes over the
middle of each pouch, folded into a stack that *expands* under voltage, here lifting a
150 g weight.

Model (same family as :mod:`selfsense.transducers.hasel`): the electrodes zip from the
centre line outwards, a length ``x`` on each side, pushing the liquid into two side lenses
per pouch (circular arcs of half angle ``alpha``, film length ``l = L/2 - x`` per face,
constant cross-section ``A = V / (2 w)``). A lens between two arcs is
``tau = l (1 - cos alpha) / alpha`` thick; the stack height grows with ``tau`` (the bulges
of neighbouring pouches bear on each other) and the output is ``N (tau - tau0)``. The
force follows from the same energy balance, ``F = (V²/2) dC/dalpha / (d out / d alpha)``
along the constant-volume path, with ``C_zip = N * 2 * eps0 eps_f w_e x / (2 t)``; it is
the blocking force at the unzipped state, falls as the lenses round up and drops to zero
as the fronts reach the electrode's edges (for the seed's fill, before the lenses become
circles): smoothly with the default self-consistent capacitance (the open strip ahead of
the front is then as thin as the zipped film), abruptly with ``unzipped_in_force=False``. ``load`` is the compressive weight on the stack (N).

The 2-D idealisation ignores the square pouch's edges, the fold radius and the adhesive
between pouches; it predicts a larger stroke than the seed's actuator shows (about 1 mm
range in seed Fig. 4, inferred from its RMSE and per-cent errors): treat it as an upper
bound and scale with ``electrode_length`` if you fit it to measurements.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from selfsense.errors import ParameterError
from selfsense.transducers.hasel import _alpha_for_area_factor, _ZippingHasel, check_pouch_params

__all__ = ["FoldedHasel", "FoldedHaselParams"]


@dataclass(frozen=True)
class FoldedHaselParams:
    """Parameters of a folded (stacked) HASEL (SI units); defaults: the seed's actuator.

    Parameters
    ----------
    n_pouches : int
        Pouches in the stack (seed: 11).
    pouch_length : float
        Pouch length across the electrode strip (m): 30 mm.
    pouch_width : float
        Pouch width along the electrode strip (m): 30 mm.
    electrode_length : float
        Total length of the central electrode strip (m): assumed half the pouch, 15 mm.
    electrode_width : float
        Electrode width (m): pouch width less two 1 mm margins, 28 mm.
    film_thickness : float
        Thickness of one film (m): 20 µm polyester (Multi-Plastics L0WS).
    film_permittivity : float
        Relative permittivity of the film (polyester ≈ 3.2).
    liquid_permittivity : float
        Relative permittivity of the liquid (FR3 ≈ 3.1).
    liquid_volume : float
        Liquid per pouch (m³): 0.76 mL.
    damping_activation : float
        Output damping while expanding (N·s/m).
    damping_relaxation : float
        Output damping while relaxing (N·s/m).
    hydraulic_lag : float
        Lag between zipping and displacement (s); 0 disables.
    retention_gain : float
        Charge retention gain (0 disables).
    retention_time : float
        Time constant of the retained voltage (s).
    parasitic_capacitance : float
        Fixed parallel capacitance (F).
    include_unzipped : bool
        Add the open electroded gaps' series capacitance to the sensed capacitance.
    unzipped_in_force : bool
        Use that whole capacitance in the energy balance too (self-consistent).
    max_step : float
        Longest internal mechanical step (s).
    """

    n_pouches: int = 11
    pouch_length: float = 30e-3
    pouch_width: float = 30e-3
    electrode_length: float = 15e-3
    electrode_width: float = 28e-3
    film_thickness: float = 20e-6
    film_permittivity: float = 3.2
    liquid_permittivity: float = 3.1
    liquid_volume: float = 0.76e-6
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
        area = 0.5 * self.liquid_volume / self.pouch_width
        if area >= (0.5 * self.pouch_length) ** 2 / math.pi:
            raise ParameterError(
                "FoldedHaselParams.liquid_volume does not fit in two circular side lenses",
                parameter="liquid_volume",
                value=self.liquid_volume,
            )


class FoldedHasel(_ZippingHasel):
    """Folded (stacked, expanding) HASEL actuator.

    Parameters
    ----------
    params : FoldedHaselParams, optional
        Defaults to the seed's 11-pouch stack.

    Notes
    -----
    ``load`` is the compressive weight on the stack (N; 150 g in seed Fig. 3:
    ``weight(0.15)``); ``displacement`` is the stack's expansion (m).
    """

    load_kind = "force"

    def __init__(self, params: FoldedHaselParams | None = None) -> None:
        self.p = params if params is not None else FoldedHaselParams()
        p = self.p
        self._n = p.n_pouches
        self._lenses = 2
        self._ell0 = 0.5 * p.pouch_length
        self._ue = 0.5 * p.electrode_length
        self._area = 0.5 * p.liquid_volume / p.pouch_width
        a0 = float(_alpha_for_area_factor(self._area / self._ell0**2))
        self._tau0 = self._ell0 * (1.0 - math.cos(a0)) / a0  # unzipped lens thickness (m)
        self._setup()

    def _output(self, ell: Any, dell: Any, alpha: Any, xp: Any) -> tuple[Any, Any]:
        c = xp.cos(alpha)
        q = (1.0 - c) / alpha
        dq = (alpha * xp.sin(alpha) - (1.0 - c)) / (alpha * alpha)
        tau = ell * q
        return self._n * (tau - self._tau0), self._n * (dell * q + ell * dq)
