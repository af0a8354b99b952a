"""Parallel-plate stretchable capacitive sensor (seed Fig. 2c-d, Appendix A3).

A dielectric sheet of unstretched length ``l0``, width ``w0`` and thickness ``t0`` between
stretchable electrodes, stretched uniaxially along its length. Incompressibility with equal
lateral contraction (``lambda_x = lambda_z = lambda_y^-1/2``) gives ``C = C0 lambda_y``
with ``C0 = eps0 eps_r l0 w0 / t0`` (seed eq. A3-28). The seed's sensor is 1 × 4 cm,
500 µm EcoFlex 00-30 (eps_r ≈ 2.8), prestretched to 6.5 cm: ``C0`` ≈ 19.8 pF unstretched,
≈ 32.2 pF at the prestretch.

The sensor is driven mechanically, not by high voltage (the sensing sine is far too weak to
deform it): ``load`` is the **imposed extension in metres** beyond the prestretched length
(``load_kind == "displacement"``), ``displacement`` echoes it, and ``force`` is the pull
needed, from an incompressible neo-Hookean sheet, ``F = mu w0 t0 (lambda - lambda^-2)``
(the knitted-fabric electrodes' stiffness is ignored). The capacitance follows the stretch
without lag (seed Fig. S5).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from selfsense.errors import ParameterError
from selfsense.transducers.base import (
    EPSILON_0,
    QuasiStatic,
    Response,
    Transducer,
    _as_float_array,
    validate_params,
)

__all__ = ["StretchSensor", "StretchSensorParams", "StretchState"]


@dataclass(frozen=True)
class StretchSensorParams:
    """Parameters of a parallel-plate stretch sensor (SI units); defaults: the seed's.

    Parameters
    ----------
    length : float
        Unstretched electrode length (m): 4 cm.
    width : float
        Unstretched electrode width (m): 1 cm.
    thickness : float
        Unstretched dielectric thickness (m): 500 µm.
    relative_permittivity : float
        Of the dielectric (EcoFlex 00-30 ≈ 2.8).
    prestretched_length : float
        Mounted (zero-extension) length (m): 6.5 cm.
    shear_modulus : float
        Neo-Hookean shear modulus (Pa): EcoFlex 00-30, ≈ 23 kPa (E ≈ 69 kPa).
    max_step : float
        Longest internal step (s) (the sensor has no dynamics of its own).
    """

    length: float = 40e-3
    width: float = 10e-3
    thickness: float = 500e-6
    relative_permittivity: float = 2.8
    prestretched_length: float = 65e-3
    shear_modulus: float = 23e3
    max_step: float = 1e-3


class StretchState(NamedTuple):
    """State of the stretch sensor.

    Parameters
    ----------
    extension : float
        The last imposed extension, m.
    """

    extension: float


class StretchSensor(Transducer):
    """Parallel-plate stretch sensor, ``C = C0 lambda_y``.

    Parameters
    ----------
    params : StretchSensorParams, optional
        Defaults: the seed's EcoFlex 00-30 sensor.

    Examples
    --------
    >>> from selfsense.transducers import StretchSensor
    >>> s = StretchSensor()
    >>> round(float(s.capacitance(0.0, 0.0)) * 1e12, 2)   # pF at the 6.5 cm prestretch
    32.23
    """

    load_kind = "displacement"

    def __init__(self, params: StretchSensorParams | None = None) -> None:
        self.p = params if params is not None else StretchSensorParams()
        validate_params(self.p)
        p = self.p
        self.max_step = float(p.max_step)
        #: Unstretched capacitance (F).
        self.c0 = EPSILON_0 * p.relative_permittivity * p.length * p.width / p.thickness

    def stretch(self, extension: Any) -> np.ndarray:
        """``lambda_y`` (from the unstretched length) at an extension (m) beyond the prestretch."""
        e = _as_float_array("load", extension)
        lam = (self.p.prestretched_length + e) / self.p.length
        if np.any(lam <= 0):
            raise ParameterError(
                "load (extension) must keep the sensor's length positive",
                parameter="load",
                index=int(np.flatnonzero(lam <= 0)[0]),
            )
        return lam

    def quasi_static(self, v: Any = 0.0, load: Any = 0.0) -> QuasiStatic:
        """Capacitance, extension and pull at imposed extension ``load`` (m); ``v`` unused.

        Returns
        -------
        QuasiStatic
            ``capacitance`` ``C0 lambda_y`` (F); ``displacement`` the extension (m);
            ``force`` the neo-Hookean pull (N).
        """
        va = _as_float_array("v", v)
        lam = self.stretch(load)
        lam = np.broadcast_to(lam, np.broadcast_shapes(va.shape, lam.shape)).astype(float)
        p = self.p
        f = p.shear_modulus * p.width * p.thickness * (lam - lam**-2)
        e = lam * p.length - p.prestretched_length
        return QuasiStatic(self.c0 * lam, e, f)

    def initial_state(self, v: float = 0.0, load: float = 0.0) -> StretchState:
        """State at a held extension ``load`` (m)."""
        self.stretch(load)
        return StretchState(float(load))

    def step(
        self, state: StretchState, v: Any, load: Any, dt: float
    ) -> tuple[StretchState, Any, Any]:
        """Advance over a block: the sensor is static, so each sample maps exactly.

        Same signature and return values as :meth:`Transducer.step`; ``v`` is unused and
        ``load`` is the extension (m) at the end of each sample period.
        """
        dt = float(dt)
        if not (np.isfinite(dt) and dt > 0.0):
            raise ParameterError(
                f"dt must be positive and finite, got {dt!r}", parameter="dt", value=dt
            )
        va = _as_float_array("v", v)
        la = _as_float_array("load", load)
        shape = np.broadcast_shapes(va.shape, la.shape)
        la = np.broadcast_to(la, shape)
        if la.size == 0:
            return state, np.empty(0), np.empty(0)
        c = self.c0 * self.stretch(la)
        last = float(la.ravel()[-1])
        if la.ndim == 0:
            return StretchState(last), float(c), float(la)
        return StretchState(last), c.astype(float), la.astype(float)

    def simulate(self, t: Any, v: Any = 0.0, load: Any = 0.0, state: Any = None) -> Response:
        """Static map at every sample time (no dynamics; see :meth:`Transducer.simulate`)."""
        ta = _as_float_array("t", t).ravel()
        if np.any(np.diff(ta) <= 0):
            raise ParameterError(
                "t must be strictly increasing",
                parameter="t",
                index=int(np.flatnonzero(np.diff(ta) <= 0)[0]) + 1,
            )
        va = np.broadcast_to(_as_float_array("v", v), ta.shape).astype(float)
        la = np.broadcast_to(_as_float_array("load", load), ta.shape).astype(float)
        return Response(ta, va, la, self.c0 * self.stretch(la), la.copy())

    def _advance(
        self, state: StretchState, v_mean: float, v2_mean: float, load: float, h: float
    ) -> StretchState:
        return StretchState(load)

    def state_force(self, state: StretchState, v: float = 0.0) -> float:
        """Neo-Hookean pull (N) at the state's extension; ``v`` unused."""
        return float(self.quasi_static(0.0, state.extension).force)

    def _observe(self, state: StretchState) -> tuple[float, float]:
        lam = (self.p.prestretched_length + state.extension) / self.p.length
        return self.c0 * lam, state.extension
