"""Transducer models: capacitance, displacement and force against voltage, load and time.

All models share the :class:`Transducer` interface (see :mod:`selfsense.transducers.base`):

* quasi-static, vectorised: ``model.quasi_static(v, load)`` → ``QuasiStatic(capacitance,
  displacement, force)``, and the shortcuts ``capacitance``, ``displacement``, ``force``;
* dynamic, block-wise: ``state = model.initial_state(v0, load0)`` then
  ``state, C, x = model.step(state, v_block, load_block, dt)`` (mechanics decimated to
  ``max_step`` and interpolated back to every sample), or ``model.simulate(t, v, load)``.

SI units: V, F, m, N, s. ``load`` is a force in newtons (``weight(kg)`` converts) except
for the stretch sensor, whose ``load`` is the imposed extension in metres.

Models (defaults are the seed paper's devices):

* :class:`CircularDea`: VHB 4910 circular DEA, ``C = C0 lambda_r⁴``, Gent membrane.
* :class:`StretchSensor`: EcoFlex parallel-plate stretch sensor, ``C = C0 lambda_y``.
* :class:`PeanoHasel`: 8-pouch Peano-HASEL, Kellaris et al. zipping model with dynamics.
* :class:`FoldedHasel`: 11-pouch folded (expanding) HASEL.
* :class:`HaselArm`: two Peano-HASELs lifting 20 g on a lever (the control plant).
"""

from selfsense.transducers.arm import HaselArm, HaselArmParams
from selfsense.transducers.base import (
    EPSILON_0,
    STANDARD_GRAVITY,
    QuasiStatic,
    Response,
    Transducer,
    weight,
)
from selfsense.transducers.dea import CircularDea, CircularDeaParams, DeaState
from selfsense.transducers.folded import FoldedHasel, FoldedHaselParams
from selfsense.transducers.hasel import HaselState, PeanoHasel, PeanoHaselParams
from selfsense.transducers.stretch import StretchSensor, StretchSensorParams, StretchState

__all__ = [
    "EPSILON_0",
    "STANDARD_GRAVITY",
    "CircularDea",
    "CircularDeaParams",
    "DeaState",
    "FoldedHasel",
    "FoldedHaselParams",
    "HaselArm",
    "HaselArmParams",
    "HaselState",
    "PeanoHasel",
    "PeanoHaselParams",
    "QuasiStatic",
    "Response",
    "StretchSensor",
    "StretchSensorParams",
    "StretchState",
    "Transducer",
    "weight",
]
