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

For example:

>>> from selfsense.circuit import Circuit, Supply
>>> c = Circuit.authors_board()
>>> c.rm, c.ct, c.rs, c.rp
(31100.0, 2.2e-10, 1.0, None)
>>> c.replace(rp=2e9).rp_or_inf
2000000000.0
>>> abs(Supply.authors_matlab().impedance(1e3)) > 5e4  # Cf's reactance dominates at 1 kHz
True
>>> Circuit(31.1e3, -1.0)
Traceback (most recent call last):
...
selfsense.errors.ParameterError: ct = -1 is out of range: requires 0 < ct < inf (lower bound 0, upper bound inf)
"""

from __future__ import annotations

from selfsense._core import Circuit, Supply

__all__ = ["Circuit", "Supply"]
