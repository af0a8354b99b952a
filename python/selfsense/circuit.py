"""The sensing network's parameters: the board and transducer (:class:`Circuit`) and the
HV supply's small-signal model (:class:`Supply`).

::

     sine gen --Rm--+(j)---- transducer: Rs -- (Ca || Rp) ----+(o)-- HV supply output
       Vnet     Vm  |                                         |
                    Ct                                        +-- Rpp -- gnd
                    |                                         +-- Rps -- Cf -- (HV source)
                   gnd

Both are the Rust core's types (``selfsense._core``), validated there; they are parts of a
:class:`selfsense.Board`, the one description of a set-up. All values are SI: ohms,
farads. An invalid field raises :class:`selfsense.errors.ParameterError` naming the field.
"""

from __future__ import annotations

from selfsense._core import Circuit, Supply

__all__ = ["Circuit", "Supply"]
