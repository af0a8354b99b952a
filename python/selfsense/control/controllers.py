"""Controllers and small filters of the control loop (kernels in the Rust core).

:class:`Pid`, :class:`LowPass1` and :class:`Biquad` run in :mod:`selfsense._core`;
:class:`PidFlags` names the status bits a :class:`Pid` step reports. Units are SI: the
PID's ``dt`` and ``tf`` in seconds, ``ki`` in 1/s, ``kd`` in s; filter corners in Hz.
"""

from __future__ import annotations

import enum

from selfsense._core import Biquad, LowPass1, Pid

__all__ = ["Biquad", "LowPass1", "Pid", "PidFlags"]


class PidFlags(enum.IntFlag):
    """Status bits of a :class:`Pid` step (``Pid.flags``, the ``flags`` array of ``Pid.run``)."""

    #: The unlimited output exceeded ``out_min``/``out_max`` and was clamped.
    SATURATED = 1
    #: The output change was limited by the slew rate.
    SLEW_LIMITED = 2
    #: The integral term was clamped to ``int_min``/``int_max``.
    INTEGRAL_CLAMPED = 4
    #: A non-finite input (or a step whose arithmetic overflowed): the last output was
    #: held and the state left unchanged.
    NAN_HOLD = 8
    #: The controller is in manual mode.
    MANUAL = 16
