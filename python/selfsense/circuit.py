"""The sensing network's parameters: the board and transducer (:class:`Circuit`) and the
HV supply's small-signal model (:class:`Supply`).

::

     sine gen --Rm--+(j)---- transducer: Rs -- (Ca || Rp) ----+(o)-- HV supply output
       Vnet     Vm  |                                         |
                    Ct                                        +-- Rpp -- gnd
                    |                                         +-- Rps -- Cf -- (HV source)
                   gnd

All values are SI: ohms, farads. Validation happens once, in the Rust core; an invalid
field raises :class:`selfsense.SelfsenseError` (a :class:`ValueError`) naming the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import selfsense._core as _core

__all__ = ["Circuit", "Supply"]


@dataclass(frozen=True)
class Circuit:
    """The measuring board and the transducer's electrical model.

    Parameters
    ----------
    rm : float
        Measuring resistor Rm, ohm (``0 < rm < inf``).
    ct : float
        Transient-suppression capacitor Ct from the junction to ground, F
        (``0 < ct < inf``).
    rs : float, default 0.0
        Transducer electrode (series) resistance Rs, ohm (``0 <= rs < inf``). Used by the
        ``"a1"`` and ``"a1_printed"`` solves (eq. A1-18), by ``"phasor"`` with
        ``estimate="rp"``, and by the forward model.
    rp : float or None, default None
        Dielectric parallel resistance Rp, ohm (``0 < rp <= inf``); ``None`` or ``inf`` is a
        lossless dielectric. Used by the forward model only (the solves estimate it).

    Raises
    ------
    SelfsenseError
        (a ValueError) naming the first field that is NaN, infinite where it must be
        finite, or out of its range.

    Examples
    --------
    >>> from selfsense import Circuit
    >>> Circuit.authors_board().rm
    31100.0
    """

    rm: float
    ct: float
    rs: float = 0.0
    rp: float | None = None

    def __post_init__(self) -> None:
        for name in ("rm", "ct", "rs"):
            object.__setattr__(self, name, _as_float(name, getattr(self, name)))
        if self.rp is not None:
            object.__setattr__(self, "rp", _as_float("rp", self.rp))
        _core.validate_circuit(self.rm, self.ct, self.rs, self.rp_or_inf)

    @property
    def rp_or_inf(self) -> float:
        """Rp, ohm, with ``inf`` for a lossless dielectric."""
        return math.inf if self.rp is None else self.rp

    @classmethod
    def authors_board(cls, rs: float = 1.0, rp: float | None = None) -> Circuit:
        """The seed paper's self-sensing board: Rm = 31.1 kohm, Ct = 220 pF, Rs = 1 ohm.

        Parameters
        ----------
        rs : float, default 1.0
            Electrode resistance, ohm (the authors' code uses 1 ohm).
        rp : float or None
            Dielectric parallel resistance, ohm; ``None`` is lossless.
        """
        return cls(rm=31.1e3, ct=220e-12, rs=rs, rp=rp)


@dataclass(frozen=True)
class Supply:
    """The HV supply as the sensing signal sees it: ``Rpp || (Rps + 1/(j w Cf))`` to ground.

    Parameters
    ----------
    rps : float
        Series resistance in front of the output filter capacitor, ohm (``0 <= rps < inf``).
    rpp : float
        Parallel (bleeder / feedback divider) resistance, ohm (``0 < rpp <= inf``).
    cf : float
        Output ripple-filter capacitor, F (``0 < cf < inf``).

    Raises
    ------
    SelfsenseError
        (a ValueError) naming the first bad field.

    Notes
    -----
    The presets are estimates, not datasheet values: the authors' own firmware versions
    differ by orders of magnitude in these constants (design notes section 1). Fit them
    from reference capacitors before trusting absolute capacitances.
    """

    rps: float
    rpp: float
    cf: float

    def __post_init__(self) -> None:
        for name in ("rps", "rpp", "cf"):
            object.__setattr__(self, name, _as_float(name, getattr(self, name)))
        _core.validate_supply(self.rps, self.rpp, self.cf)

    @classmethod
    def authors_firmware(cls) -> Supply:
        """The values in the authors' firmware: Rps = 70.7 ohm, Rpp = 6.4 Gohm, Cf = 3000 pF."""
        return cls(rps=70.7, rpp=6.4e9, cf=3000e-12)

    @classmethod
    def trek_50_12(cls) -> Supply:
        """ESTIMATE for the Trek 50/12 amplifier (Rps = 1 kohm, Rpp = 1 Gohm, Cf = 10 nF).

        Not published by the manufacturer: an order-of-magnitude guess for a 50 kV
        laboratory amplifier's output stage, to be replaced by a fitted value.
        """
        return cls(rps=1e3, rpp=1e9, cf=10e-9)

    @classmethod
    def emco_c80(cls) -> Supply:
        """ESTIMATE for the EMCO C80 DC-DC converter (Rps = 70.7 ohm, Rpp = 6.4 Gohm, Cf = 3000 pF).

        The authors ran the C80 with their firmware constants (:meth:`authors_firmware`);
        the converter's real output network is not published. Fit before trusting.
        """
        return cls(rps=70.7, rpp=6.4e9, cf=3000e-12)


def _as_float(name: str, v: object) -> float:
    try:
        return float(v)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a real number, got {type(v).__name__}") from None
